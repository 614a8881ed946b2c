"""AntEnv: Gymnasium's Ant through the task contract and the same backends as the hexapod."""

from __future__ import annotations

import functools
from pathlib import Path

import gymnasium
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from tensordict import TensorDict
from torchrl.envs import TransformedEnv, check_env_specs
from torchrl.envs.transforms import RewardSum

import hexrl
from hexrl.envs import AntEnv, ant_xml_path, clock, is_task_env, random_gaits
from hexrl.envs.contract import descriptor_bounds, descriptor_dim, require_task_env


@pytest.fixture
def make_ant(make_robot):
    return functools.partial(make_robot, "ant")


@pytest.mark.parametrize("controller", ["open_loop", "closed_loop"])
@pytest.mark.parametrize("num_envs", [1, 5])
def test_check_env_specs_passes_and_sizes_come_from_the_model(make_ant, controller, num_envs):
    env = make_ant(controller=controller, num_envs=num_envs, seed=0)
    check_env_specs(env)
    assert isinstance(env, AntEnv) and env.batch_size == (num_envs,)
    assert env.action_spec.shape == (num_envs, 8)
    assert env.observation_spec["observation"].shape[-1] == (1 if controller == "open_loop" else 8)
    assert descriptor_dim(env) == 4 and env.episode_steps == env.frames_per_episode == 250
    low, high = descriptor_bounds(env)
    assert low.tolist() == [0.0] * 4 and high.tolist() == [1.0] * 4


def test_the_model_is_read_from_the_installed_gymnasium_package():
    path = ant_xml_path()
    assert path.is_file() and Path(gymnasium.__file__).parent in path.parents


def test_an_episode_is_250_steps_the_return_is_the_distance_and_feet_touch_the_ground(make_ant):
    env = make_ant(controller="closed_loop", num_envs=3)
    nxt = env.rollout(250, break_when_any_done=False)["next"]
    assert nxt["truncated"][:, -1].all() and not nxt["done"][:, :-1].any()
    torch.testing.assert_close(nxt["reward"].sum(1), nxt["distance"][:, -1], rtol=0, atol=1e-5)
    descriptor = nxt["descriptor"][:, -1]
    torch.testing.assert_close(descriptor, nxt["contact"].float().mean(1), rtol=0, atol=1e-6)
    assert ((descriptor >= 0) & (descriptor <= 1)).all()
    # No torque: the Ant drops from 0.75 m, lands on its four feet within 0.5 s and stands.
    still = make_ant(controller="open_loop", num_envs=1).run_open_loop(torch.zeros(1, 250, 8))
    assert (still["descriptor"] == still["descriptor"][0, 0]).all()
    assert 0.95 < still["descriptor"][0, 0] < 1 and abs(still["distance"].item()) < 1e-9


def test_the_fast_path_is_bitwise_stepping_and_the_clock_ticks_at_50_ms(make_ant):
    action = random_gaits(3, seed=4, robot="ant")  # [3, 250, 8]
    fast = make_ant(controller="open_loop", num_envs=3).run_open_loop(action)
    env = make_ant(controller="open_loop", num_envs=3)
    td = env.reset()
    assert torch.equal(env.fixed_observations(), clock(torch.arange(250), 50))
    for t in range(250):
        td = env.step(td.set("action", action[:, t]))["next"]
    assert torch.equal(fast["distance"], td["distance"][:, 0])
    assert torch.equal(fast["descriptor"], td["descriptor"])


def test_the_gymnasium_ant_passes_gymnasiums_checker_and_matches_the_batched_env(make_ant):
    gym_env = gymnasium.make("hexrl/Ant-v0", controller="closed_loop")
    check_env(gym_env.unwrapped, skip_render_check=True)
    action = torch.rand(1, 30, 8, generator=torch.Generator().manual_seed(0)) * 2 - 1
    gym_env.reset(seed=0)
    env = make_ant(controller="closed_loop", num_envs=1)
    td = env.reset()
    for t in range(30):
        _, reward, *_ = gym_env.step(action[0, t].numpy())
        td = env.step(td.set("action", action[:, t]))["next"]
        assert reward == td["reward"].item()


def test_the_contract_counts_wrappers_out_and_says_what_is_missing(make_ant):
    env = make_ant(num_envs=2)
    assert is_task_env(env) and not is_task_env(TransformedEnv(env, RewardSum()))
    with pytest.raises(TypeError, match=r"MAPElites needs an env .*lacks \['fitness_key'"):
        require_task_env(TransformedEnv(env, RewardSum()), "MAPElites")
    twin = env.like(3, seed=1)
    assert (
        isinstance(twin, AntEnv) and twin.batch_size == (3,) and twin.controller == env.controller
    )


def test_map_elites_random_search_and_ppo_run_on_the_ant_from_its_configs(tmp_path):
    from hexrl.builders import build_run
    from hexrl.config import load_config

    configs = Path(__file__).parents[2] / "configs"
    small = {
        "map_elites": ["algorithm.batch_size=4", "env.num_envs=4"],
        "random_search": ["algorithm.population_size=4", "env.num_envs=4"],
        "ppo": ["env.num_envs=4", "algorithm.frames_per_batch=1000", "algorithm.num_minibatches=4"],
    }
    for name, overrides in small.items():
        config = load_config(configs / name / "ant.yaml", [*overrides, "env.num_threads=1"])
        algorithm, _ = build_run(config)
        metrics = hexrl.Trainer(algorithm, 1000, seed=0).train()
        assert isinstance(algorithm.env, AntEnv) and algorithm.frames >= 1000, name
        assert algorithm.headline() in metrics, name
        policy = algorithm.policy()
        assert policy(torch.zeros(1, 8)).shape == (1, 8)


def test_bad_robot_arguments_name_them():
    with pytest.raises(ValueError, match=r"robot must be one of \['ant', 'hexapod'\]"):
        hexrl.envs.LocomotionEnv(robot="spider")
    with pytest.raises(ValueError, match=r"action must have shape \[3, 8\]"):
        env = AntEnv(num_envs=3, num_threads=1)
        env.reset()
        env.step(TensorDict(action=torch.zeros(3, 18), batch_size=[3]))


def test_copies_keep_the_robot_and_the_robot_classes_refuse_another():
    class Mine(hexrl.envs.LocomotionEnv):
        pass

    mine = Mine(robot="ant", num_envs=2, num_threads=1)
    assert mine.like(1).robot.name == "ant" and type(mine.like(1)) is Mine
    assert AntEnv(num_envs=1, num_threads=1).like(2).robot.name == "ant"
    with pytest.raises(ValueError, match=r"AntEnv is the ant's env, got robot='hexapod'"):
        AntEnv(robot="hexapod")
