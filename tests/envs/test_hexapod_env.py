"""HexapodEnv: TorchRL contracts, the task's definition, determinism, fast path, bad input."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import check_env_specs

from hexrl.envs import EPISODE_STEPS, clock
from tests.conftest import random_actions, step_through


@pytest.mark.parametrize("controller", ["open_loop", "closed_loop"])
@pytest.mark.parametrize("num_envs", [1, 7, 256])
def test_check_env_specs_passes(make_hexapod, controller, num_envs):
    check_env_specs(make_hexapod(controller=controller, num_envs=num_envs, seed=0))


def test_episode_return_is_the_distance_walked_and_ends_truncated(make_hexapod):
    env = make_hexapod(controller="closed_loop", num_envs=4, seed=0)
    td = env.rollout(EPISODE_STEPS, break_when_any_done=False)
    nxt = td["next"]
    ret = nxt["reward"].sum(1)  # [4, 1]
    torch.testing.assert_close(ret, nxt["distance"][:, -1], rtol=0, atol=1e-5)
    assert nxt["truncated"][:, -1].all() and not nxt["truncated"][:, :-1].any()
    assert nxt["done"].equal(nxt["truncated"]) and not nxt["terminated"].any()


def test_distance_is_the_torsos_x_displacement_from_qpos(make_hexapod):
    env = make_hexapod(controller="open_loop", num_envs=3)
    action = random_actions(3, 50, seed=5)
    td = env.reset()
    x0 = env.backend.qpos[:, 0].clone()
    for t in range(50):
        td["action"] = action[:, t]
        td = env.step(td)["next"]
    expected = (env.backend.qpos[:, 0] - x0).to(torch.float32)
    assert torch.equal(td["distance"][:, 0], expected)


def test_descriptor_is_the_mean_contact_flag_and_lies_in_the_unit_cube(make_hexapod):
    env = make_hexapod(controller="closed_loop", num_envs=5, seed=1)
    nxt = env.rollout(EPISODE_STEPS, break_when_any_done=False)["next"]
    desc = nxt["descriptor"][:, -1]
    assert desc.shape == (5, 6)
    assert ((desc >= 0) & (desc <= 1)).all()
    torch.testing.assert_close(desc, nxt["contact"].float().mean(1), rtol=0, atol=1e-6)


def test_observations_are_the_clock_or_the_joint_angles(make_hexapod):
    open_env = make_hexapod(controller="open_loop", num_envs=2)
    td = open_env.rollout(100, break_when_any_done=False)
    expected = clock(torch.arange(100)).expand(2, 100, 1)
    assert torch.equal(td["observation"], expected)
    assert td["observation"][0, 67, 0].item() == pytest.approx(0.005)  # 67 x 15 ms mod 1 s
    closed = make_hexapod(controller="closed_loop", num_envs=2, seed=0)
    td = closed.rollout(10, break_when_any_done=False)
    assert torch.equal(
        td["next", "observation"][:, -1], closed.backend.qpos[:, 7:].to(torch.float32)
    )


def test_reset_noise_is_the_papers_and_off_for_open_loop(make_hexapod):
    closed = make_hexapod(controller="closed_loop", num_envs=64, seed=0)
    angles = closed.reset()["observation"]
    assert 0.09 < angles.abs().max() <= 0.1 and angles.abs().mean() > 0.04
    assert closed.backend.qvel[:, 6:].abs().max() <= 0.1
    open_env = make_hexapod(controller="open_loop", num_envs=4, seed=0)
    open_env.reset()
    assert (open_env.backend.qpos[:, 7:] == 0).all()


def test_partial_reset_touches_only_the_masked_rows(make_hexapod):
    env = make_hexapod(controller="closed_loop", num_envs=4, seed=0)
    td = env.reset()
    for _ in range(20):
        td["action"] = torch.full((4, 18), 0.3)
        td = env.step(td)["next"]
    before_qpos, before_td = env.backend.qpos.clone(), td.clone()
    mask = torch.tensor([[False], [True], [False], [True]])
    after = env.reset(td.set("_reset", mask))
    kept = [0, 2]
    assert torch.equal(env.backend.qpos[kept], before_qpos[kept])
    assert torch.equal(after["observation"][kept], before_td["observation"][kept])
    assert torch.equal(after["distance"][kept], before_td["distance"][kept])
    assert (after["distance"][[1, 3]] == 0).all() and (after["descriptor"][[1, 3]] == 0).all()
    assert env.task.steps.tolist() == [20, 0, 20, 0]


def test_same_seed_and_actions_give_bitwise_equal_rollouts(make_hexapod):
    action = random_actions(3, 60, seed=7)
    runs = [
        step_through(make_hexapod(controller="closed_loop", num_envs=3, seed=11), action)
        for _ in range(2)
    ]
    assert (runs[0] == runs[1]).all()
    other = step_through(make_hexapod(controller="closed_loop", num_envs=3, seed=12), action)
    assert not torch.equal(runs[0]["observation"], other["observation"])


def test_env_i_does_not_depend_on_the_batch_size_or_thread_count(make_hexapod):
    action = random_actions(7, 40, seed=8)
    big = step_through(
        make_hexapod(controller="closed_loop", num_envs=7, seed=3, num_threads=2), action
    )
    small = step_through(
        make_hexapod(controller="closed_loop", num_envs=2, seed=3, num_threads=1), action[:2]
    )
    assert (big[:2] == small).all()


def test_get_state_mid_episode_lets_another_env_continue_bitwise(make_hexapod):
    """Physics, episode counters and reset-noise streams all travel in the state."""
    action = random_actions(3, 30, seed=9)
    env = make_hexapod(controller="closed_loop", num_envs=3, seed=5)
    td = env.reset()
    for t in range(20):
        td = env.step(td.set("action", action[:, t]))["next"]
    state = env.get_state()
    copy = make_hexapod(controller="closed_loop", num_envs=3, seed=99)
    copy.set_state(state)
    for t in range(20, 30):
        td = env.step(td.set("action", action[:, t]))["next"]
        mine = copy.step(td.clone().set("action", action[:, t]))["next"]
        assert (mine == td).all()
    assert torch.equal(env.reset()["observation"], copy.reset()["observation"])  # noise streams
    with pytest.raises(ValueError, match="the state is for 3 envs, this task has 2"):
        make_hexapod(num_envs=2).set_state(state)


def test_stepping_continues_bitwise_across_automatic_resets(make_hexapod):
    """A second episode after an auto-reset is the same as a fresh env's first (open loop)."""
    env = make_hexapod(controller="open_loop", num_envs=2)
    td = env.rollout(
        2 * EPISODE_STEPS,
        break_when_any_done=False,
        policy=lambda td: td.set("action", torch.full((2, 18), 0.2)),
    )
    first, second = td["next"][:, :EPISODE_STEPS], td["next"][:, EPISODE_STEPS:]
    assert (first == second).all()


def test_open_loop_fast_path_equals_stepping_bitwise(make_hexapod):
    action = random_actions(6, EPISODE_STEPS, seed=9)
    stepped = step_through(make_hexapod(controller="open_loop", num_envs=6), action)
    fast = make_hexapod(controller="open_loop", num_envs=1, num_threads=2).run_open_loop(action)
    assert torch.equal(fast["distance"], stepped["distance"][:, -1, 0])
    assert torch.equal(fast["descriptor"], stepped["descriptor"][:, -1])
    assert not fast["diverged"].any()


def test_fast_path_final_state_matches_the_stepped_env(make_hexapod):
    action = random_actions(2, 50, seed=10)
    env = make_hexapod(controller="closed_loop", num_envs=2, reset_noise_scale=0.0)
    step_through(env, action)
    fast = env.run_open_loop(action)
    assert torch.equal(fast["qpos"], env.backend.qpos)
    assert torch.equal(fast["qvel"], env.backend.qvel)


def test_a_diverging_env_ends_its_episode_and_the_others_carry_on(make_hexapod):
    env = make_hexapod(controller="closed_loop", num_envs=3, reset_noise_scale=0.0)
    td = env.reset()
    vel = torch.zeros(3, 18, dtype=torch.float64)
    vel[2, 0] = 1e12
    env.backend.reset(torch.tensor([False, False, True]), torch.zeros_like(vel), vel)
    td["action"] = torch.zeros(3, 18)
    nxt = env.step(td)["next"]
    assert nxt["diverged"][:, 0].tolist() == [False, False, True]
    assert nxt["terminated"][:, 0].tolist() == [False, False, True]
    assert nxt["done"][:, 0].tolist() == [False, False, True]
    assert torch.isfinite(nxt["reward"]).all() and nxt["reward"][2, 0] == 0
    assert torch.isfinite(nxt["observation"]).all()
    after = env.reset(nxt.set("_reset", nxt["done"]))
    assert env.task.steps.tolist() == [1, 1, 0]
    assert not after["diverged"].any()


def test_bad_actions_are_refused_with_the_argument_named(make_hexapod):
    env = make_hexapod(controller="closed_loop", num_envs=2, seed=0)
    env.reset()
    cases = [
        (torch.zeros(2, 17), ValueError, r"action must have shape \[2, 18\], got \[2, 17\]"),
        (torch.zeros(2, 18, dtype=torch.int64), TypeError, "action must be a floating-point"),
        (torch.zeros(2, 18, device="meta"), ValueError, "action must be on device cpu, got meta"),
        (torch.tensor([[float("nan")] * 18] * 2), ValueError, r"action must be finite, got nan"),
        (torch.full((2, 18), float("inf")), ValueError, "action must be finite, got inf"),
    ]
    for action, error, message in cases:
        with pytest.raises(error, match=message):
            env.step(TensorDict(action=action, batch_size=[2]))  # no device: nothing moves it
    with pytest.raises(KeyError, match="no 'action' entry"):
        env.step(TensorDict(batch_size=[2]))


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"controller": "closed"}, ValueError, "controller must be one of .*did you mean"),
        ({"backend": "bullet"}, ValueError, "backend must be one of"),
        ({"num_envs": 0}, ValueError, "num_envs must be >= 1, got 0"),
        ({"num_envs": 2.0}, TypeError, "num_envs must be an int"),
        ({"reset_noise_scale": -0.1}, ValueError, "reset_noise_scale must be a number >= 0"),
    ],
)
def test_bad_constructor_arguments_are_named(make_hexapod, kwargs, error, message):
    with pytest.raises(error, match=message):
        make_hexapod(**kwargs)


def test_fast_path_refuses_bad_action_batches(make_hexapod):
    env = make_hexapod(controller="open_loop", num_envs=1)
    with pytest.raises(ValueError, match=r"action must have shape \[B, T, 18\] .*got \[333, 18\]"):
        env.run_open_loop(torch.zeros(333, 18))
    with pytest.raises(ValueError, match=r"1 <= T <= 333, got \[1, 334, 18\]"):
        env.run_open_loop(torch.zeros(1, 334, 18))
    with pytest.raises(ValueError, match="action must be finite"):
        env.run_open_loop(torch.full((1, 5, 18), float("nan")))


def test_ground_only_contact_changes_the_flags_not_the_physics(make_hexapod):
    from hexrl.envs import random_gaits

    gaits = random_gaits(8, 0)
    anything = make_hexapod(controller="open_loop", num_envs=8).run_open_loop(gaits)
    ground = make_hexapod(controller="open_loop", num_envs=8, contact="ground").run_open_loop(gaits)
    assert torch.equal(anything["distance"], ground["distance"])
    # Ground contacts are some of all contacts; these gaits also touch other bodies.
    assert (ground["descriptor"] <= anything["descriptor"]).all()
    assert (ground["descriptor"] < anything["descriptor"]).any()
    with pytest.raises(
        ValueError, match=r"contact must be one of \['any', 'ground'\], got 'floor'"
    ):
        make_hexapod(contact="floor")


def test_up_is_the_torsos_up_axis_and_a_key_of_the_contract():
    import math

    import hexrl
    from hexrl.envs.contract import up_key
    from hexrl.envs.physics import torso_up

    env = hexrl.make_env("hexapod", controller="closed_loop", num_envs=2, seed=0)
    assert up_key(env) == "up" and env.observation_spec["up"].shape == (2, 1)
    assert env.reset()["up"].tolist() == [[1.0], [1.0]]  # the torso starts level
    qpos = torch.zeros(4, 25, dtype=torch.float64)
    half = math.pi / 4  # rotations by pi / 2 and pi about x: on its side, upside down
    qpos[:, 3:7] = torch.tensor(
        [[1, 0, 0, 0], [math.cos(half), math.sin(half), 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]],
        dtype=torch.float64,
    )
    assert torso_up(qpos).tolist() == pytest.approx([1.0, 0.0, -1.0, -1.0], abs=1e-7)
    td = env.rollout(5, break_when_any_done=False)
    assert torch.equal(td["next", "up"][:, -1, 0], torso_up(env.backend.qpos))


def test_direct_step_and_reset_write_what_step_and_reset_write(make_hexapod):
    from hexrl.envs.contract import has_direct_step

    stepped = make_hexapod(controller="closed_loop", num_envs=3, seed=4)
    direct = make_hexapod(controller="closed_loop", num_envs=3, seed=4)
    assert has_direct_step(direct) and not has_direct_step(torch.nn.Linear(1, 1))
    td = stepped.reset()
    assert torch.equal(direct.direct_reset(), td["observation"])
    action = random_actions(3, 40, seed=2)
    for t in range(40):
        if t == 25:  # a partial reset of envs 0 and 2 mid-episode
            mask = torch.tensor([True, False, True])
            td = stepped.reset(td.set("_reset", mask[:, None]))
            assert torch.equal(direct.direct_reset(mask), td["observation"])
        td["action"] = action[:, t]
        out = stepped.step(td)["next"]
        got = direct.direct_step(action[:, t])
        assert torch.equal(got.observation, out["observation"])
        assert torch.equal(got.reward, out["reward"][:, 0])
        assert torch.equal(got.terminated, out["terminated"][:, 0])
        assert torch.equal(got.truncated, out["truncated"][:, 0])
        assert torch.equal(got.fitness, out[stepped.fitness_key][:, 0])
        assert torch.equal(got.descriptor, out[stepped.descriptor_key])
        td = out
    with pytest.raises(ValueError, match=r"action must have shape \[3, 18\], got \[3, 17\]"):
        direct.direct_step(torch.zeros(3, 17))


def test_repeated_starts_give_env_i_the_start_of_env_i_mod_k(make_hexapod):
    from hexrl.envs.contract import has_repeated_starts

    three = make_hexapod(controller="closed_loop", num_envs=3, seed=5)
    assert has_repeated_starts(three)
    seven = three.like(7, seed=5, starts=3)
    mine = seven.reset()["observation"]
    theirs = three.reset()["observation"]
    assert torch.equal(mine, theirs[[0, 1, 2, 0, 1, 2, 0]])
    assert not torch.equal(mine[0], mine[1])  # the noise is there: three different starts
    seven.set_seed(5)  # and again from the seed: the same starts
    assert torch.equal(seven.reset()["observation"], mine)
    plain = three.like(7, seed=5)  # without starts: env i's own stream, as before
    assert torch.equal(plain.reset()["observation"][:3], theirs)
    assert not torch.equal(plain.reset()["observation"][3], theirs[0])
    with pytest.raises(ValueError, match="starts must be >= 1, got 0"):
        three.like(2, seed=5, starts=0)
