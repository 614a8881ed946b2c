"""The Gymnasium registration and `make_env`."""

from __future__ import annotations

import subprocess
import sys

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from torchrl.envs import GymEnv

import hexrl
from hexrl.envs import EPISODE_STEPS
from tests.conftest import random_actions, step_through


@pytest.mark.parametrize("controller", ["open_loop", "closed_loop"])
def test_registered_env_passes_gymnasiums_checker(controller):
    env = gymnasium.make("hexrl/Hexapod-v0", controller=controller)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert set(info) == {"contact", "descriptor", "distance", "diverged"}


def test_gym_env_is_the_same_task_as_hexapod_env_with_one_env(make_hexapod):
    action = random_actions(1, EPISODE_STEPS, seed=3)
    reference = step_through(make_hexapod(controller="closed_loop", num_envs=1, seed=5), action)
    env = gymnasium.make("hexrl/Hexapod-v0", controller="closed_loop")
    obs, _ = env.reset(seed=5)
    rewards = []
    for t in range(EPISODE_STEPS):
        obs, reward, terminated, truncated, info = env.step(action[0, t].numpy())
        rewards.append(reward)
    assert truncated and not terminated
    np.testing.assert_array_equal(obs, reference["observation"][0, -1].numpy())
    np.testing.assert_array_equal(np.float32(rewards), reference["reward"][0, :, 0].numpy())
    assert info["distance"] == pytest.approx(float(reference["distance"][0, -1, 0]), abs=0)
    np.testing.assert_array_equal(info["descriptor"], reference["descriptor"][0, -1].numpy())


def test_gym_env_refuses_bad_actions():
    env = gymnasium.make("hexrl/Hexapod-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must have shape \[18\], got \[3\]"):
        env.step(np.zeros(3, np.float32))
    with pytest.raises(ValueError, match="action must be finite floats"):
        env.step(np.full(18, np.nan, np.float32))


def test_make_env_builds_the_hexapod_and_any_gymnasium_env():
    env = hexrl.make_env("hexapod", controller="open_loop", num_envs=2, num_threads=1)
    assert isinstance(env, hexrl.HexapodEnv) and env.batch_size == (2,)
    cheetah = hexrl.make_env("gym:HalfCheetah-v5")
    assert isinstance(cheetah, GymEnv)
    td = cheetah.rollout(5)
    assert td["next", "observation"].shape == (5, 17)
    hexapod = hexrl.make_env("gym:hexrl/Hexapod-v0", controller="open_loop")
    td = hexapod.rollout(EPISODE_STEPS + 1, break_when_any_done=True)
    assert td.shape == (EPISODE_STEPS,) and td["next", "truncated"][-1].item()
    assert torch.equal(td["next", "observation"][:3, 0], torch.tensor([0.015, 0.03, 0.045]))


@pytest.mark.parametrize("name", ["hexapd", "gym:", "HalfCheetah-v5", 3])
def test_make_env_refuses_unknown_names(name):
    with pytest.raises(
        ValueError, match=r"name must be one of \['ant', 'hexapod', 'gym:<gymnasium id>'\]"
    ):
        hexrl.make_env(name)


def test_a_fresh_process_finds_the_env_through_the_module_prefix():
    code = (
        "import gymnasium, sys; env = gymnasium.make('hexrl:hexrl/Hexapod-v0');"
        "obs, _ = env.reset(seed=0); sys.exit(0 if obs.shape == (18,) else 1)"
    )
    assert subprocess.run([sys.executable, "-c", code], capture_output=True).returncode == 0


def test_the_env_draws_with_the_renderer_it_is_handed_and_imports_none():
    from hexrl.envs import HexapodGymEnv

    with pytest.raises(ValueError, match=r"render_mode='rgb_array' needs a renderer, got "):
        HexapodGymEnv(render_mode="rgb_array")

    class Flat:
        """A renderer that paints every pixel with the torso's height in centimetres."""

        def __init__(self, robot, width, height):
            self.robot, self.shape = robot, (height, width, 3)
            self.closed = False

        def frame(self, qpos):
            return np.full(self.shape, int(qpos[2] * 100), dtype=np.uint8)

        def close(self):
            self.closed = True

    env = HexapodGymEnv(render_mode="rgb_array", renderer=Flat, width=8, height=6)
    env.reset(seed=0)
    image = env.render()
    assert image.shape == (6, 8, 3) and env._scene.robot.name == "hexapod"
    assert (image == int(env.task.backend.qpos[0, 2] * 100)).all()
    env.close()
    assert env._scene.closed
    # gymnasium.make passes hexrl's own (hexrl.render.gym.make).
    made = gymnasium.make("hexrl/Hexapod-v0", render_mode="rgb_array", width=8, height=6)
    assert made.unwrapped._renderer.__name__ == "Scene"
    made.close()
