"""The "mujoco" backend against MuJoCo itself, and its registry."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import mujoco
import numpy as np
import pytest
import torch

from hexrl.envs import MujocoBackend, available_backends, make_backend, mujoco_backend
from tests.conftest import random_actions

F64 = torch.float64


def all_rows(n: int) -> torch.Tensor:
    return torch.ones(n, dtype=torch.bool)


def test_registry_lists_mujoco_and_rejects_unknown_names_with_a_suggestion():
    assert "mujoco" in available_backends()
    with pytest.raises(
        ValueError, match=r"backend must be one of .*'mujoc'.*did you mean 'mujoco'"
    ):
        make_backend("mujoc", num_envs=1)


def test_bad_arguments_name_themselves():
    with pytest.raises(ValueError, match="num_envs must be >= 1, got 0"):
        MujocoBackend(num_envs=0)
    with pytest.raises(TypeError, match="num_threads must be an int"):
        MujocoBackend(num_envs=1, num_threads=1.5)
    with pytest.raises(ValueError, match="device must be 'cpu' for backend 'mujoco'"):
        MujocoBackend(num_envs=1, device="cuda")


def test_step_is_mj_step_with_the_target_held_for_each_substep():
    backend = MujocoBackend(num_envs=2, num_threads=2)
    target = random_actions(2, 20, seed=1).to(F64)
    model, data = backend.model, mujoco.MjData(backend.model)
    leg_bodies = [
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"leg_{k}_3") for k in range(6)
    ]
    for t in range(20):
        backend.step(target[:, t])
        data.ctrl[:] = target[1, t].numpy()
        for _ in range(backend.num_substeps):
            mujoco.mj_step(model, data)
        np.testing.assert_array_equal(backend.qpos[1].numpy(), data.qpos)
        np.testing.assert_array_equal(backend.qvel[1].numpy(), data.qvel)
        touching = {
            model.geom_bodyid[g] for c in data.contact[: data.ncon] for g in (c.geom1, c.geom2)
        }
        assert backend.contact[1].tolist() == [b in touching for b in leg_bodies]


def test_run_episodes_equals_stepping_bitwise_with_joint_offsets():
    g = torch.Generator().manual_seed(2)
    pos, vel = (torch.rand(3, 18, generator=g, dtype=F64) - 0.5 for _ in range(2))
    target = random_actions(3, 40, seed=3).to(F64)
    backend = MujocoBackend(num_envs=3, num_threads=2)
    backend.reset(all_rows(3), pos, vel)
    qpos, contact = [backend.qpos.clone()], []
    for t in range(40):
        backend.step(target[:, t])
        qpos.append(backend.qpos.clone())
        contact.append(backend.contact.clone())
    traj = backend.run_episodes(target, pos, vel)
    assert torch.equal(traj.qpos, torch.stack(qpos, 1))
    assert torch.equal(traj.qvel, backend.qvel)
    assert torch.equal(traj.contact, torch.stack(contact, 1))


def test_results_do_not_depend_on_the_thread_count():
    target = random_actions(5, 30, seed=4).to(F64)
    zero = torch.zeros(5, 18, dtype=F64)
    runs = [
        MujocoBackend(num_envs=5, num_threads=n).run_episodes(target, zero, zero).qpos
        for n in (1, 2, 3)
    ]
    assert torch.equal(runs[0], runs[1]) and torch.equal(runs[0], runs[2])


def test_reset_touches_only_masked_rows():
    backend = MujocoBackend(num_envs=3, num_threads=1)
    for _ in range(5):
        backend.step(torch.full((3, 18), 0.5, dtype=F64))
    before = backend.qpos.clone()
    offset = torch.full((3, 18), 0.1, dtype=F64)
    backend.reset(torch.tensor([False, True, False]), offset, torch.zeros(3, 18, dtype=F64))
    assert torch.equal(backend.qpos[[0, 2]], before[[0, 2]])
    assert torch.equal(backend.qpos[1, 7:], offset[1])
    assert backend.qpos[1, :3].tolist() == [0.0, 0.0, 0.15]


def test_a_diverging_env_keeps_its_last_state_and_the_others_carry_on():
    backend = MujocoBackend(num_envs=3, num_threads=2)
    vel = torch.zeros(3, 18, dtype=F64)
    vel[1, 4] = 1e12  # MuJoCo flags the velocity as unstable and resets its data
    backend.reset(all_rows(3), torch.zeros(3, 18, dtype=F64), vel)
    before = backend.qpos.clone()
    diverged = backend.step(torch.zeros(3, 18, dtype=F64))
    assert diverged.tolist() == [False, True, False]
    assert torch.equal(backend.qpos[1], before[1])
    assert not backend.contact[1].any()
    assert not torch.equal(backend.qpos[0], before[0])  # the others moved on
    traj = backend.run_episodes(
        torch.zeros(3, 4, 18, dtype=F64), torch.zeros(3, 18, dtype=F64), vel
    )
    assert traj.diverged.tolist()[1] == [True, False, False, False]
    assert not traj.diverged[[0, 2]].any()
    assert (traj.qpos[1] == traj.qpos[1, 0]).all()


def test_run_episodes_in_chunks_equals_one_call(monkeypatch):
    target = random_actions(5, 25, seed=6).to(F64)
    zero = torch.zeros(5, 18, dtype=F64)
    backend = MujocoBackend(num_envs=1, num_threads=2)
    whole = backend.run_episodes(target, zero, zero)
    monkeypatch.setattr(mujoco_backend, "EPISODES_PER_CALL", 2)  # chunks of 2, 2, 1
    chunked = backend.run_episodes(target, zero, zero)
    for name in ("qpos", "qvel", "contact", "diverged"):
        assert torch.equal(getattr(whole, name), getattr(chunked, name)), name


def test_lanes_step_their_rows_from_threads_as_the_whole_backend_does():
    target = random_actions(5, 20, seed=4).to(F64)
    zero, vel = torch.zeros(5, 18, dtype=F64), torch.zeros(5, 18, dtype=F64)
    vel[3, 4] = 1e12  # env 3, in the second lane, diverges at its first step
    whole = MujocoBackend(num_envs=5, num_threads=1)
    laned = MujocoBackend(num_envs=5, num_threads=2)
    for backend in (whole, laned):
        backend.reset(all_rows(5), zero, vel)
    lanes = laned.lanes()
    assert [lane.num_envs for lane in lanes] == [2, 3] and whole.lanes() == [whole]
    rows = [slice(0, 2), slice(2, 5)]
    with ThreadPoolExecutor(2) as threads:
        for t in range(20):
            diverged = whole.step(target[:, t])
            steps = threads.map(lambda lane, r, t=t: lane.step(target[r, t]), lanes, rows)
            assert torch.equal(torch.cat(list(steps)), diverged)
            assert torch.equal(laned.qpos, whole.qpos) and torch.equal(laned.qvel, whole.qvel)
            assert torch.equal(laned.contact, whole.contact)
    # A lane resets only its rows, as the whole backend does with those rows masked.
    offset = torch.full((5, 18), 0.1, dtype=F64)
    whole.reset(torch.tensor([False, False, False, True, False]), offset, zero)
    lanes[1].reset(torch.tensor([False, True, False]), offset[2:], zero[2:])
    assert torch.equal(laned.qpos, whole.qpos) and torch.equal(laned.contact, whole.contact)
    laned.close()
