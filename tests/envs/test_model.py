"""The MJCF model: the paper's robot, and the servo/timestep choices written in its header."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
import torch

from hexrl.envs import HEXAPOD_XML, MujocoBackend
from hexrl.envs.physics import JOINT_QPOS

F64 = torch.float64


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(HEXAPOD_XML))


def body_of_geom(model, geom: int) -> str:
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.geom_bodyid[geom])


def test_model_has_the_papers_masses_joints_and_limits(model):
    assert model.body_mass.sum() == pytest.approx(2.4683, abs=1e-4)
    assert (model.nq, model.nv, model.nu) == (25, 24, 18)
    hinges = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    assert len(hinges) == 18
    np.testing.assert_allclose(model.jnt_range[hinges], [[-1.5708, 1.5708]] * 18)
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in hinges]
    assert names[:6] == [
        "body_leg_0",
        "leg_0_1_2",
        "leg_0_2_3",
        "body_leg_1",
        "leg_1_1_2",
        "leg_1_2_3",
    ]
    axes = model.jnt_axis[hinges].reshape(6, 3, 3)
    np.testing.assert_array_equal(axes[:, 0], [[0, 0, 1]] * 6)  # hip yaw
    np.testing.assert_array_equal(axes[:, 1], [[0, 1, 0]] * 6)  # hip pitch
    np.testing.assert_array_equal(axes[:, 2], [[0, -1, 0]] * 6)  # knee: negative axis
    np.testing.assert_array_equal(model.actuator_forcerange, [[-4.0, 4.0]] * 18)
    assert model.actuator_forcelimited.all()
    assert list(model.actuator_trnid[:, 0]) == hinges  # actuator i drives joint i
    assert model.geom_friction[0, 0] == 1.0 and model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL


def test_non_adjacent_legs_collide_with_each_other(model):
    data = mujoco.MjData(model)
    data.qpos[2] = 1.0  # in the air: only self-contacts
    data.qpos[7] = -1.5  # swing leg 0 (front-right, at -45 deg) back into leg 1 (at -90 deg)
    mujoco.mj_forward(model, data)
    pairs = {
        (body_of_geom(model, c.geom1), body_of_geom(model, c.geom2))
        for c in data.contact[: data.ncon]
    }
    legs = {tuple(sorted((a[:5], b[:5]))) for a, b in pairs}
    assert ("leg_0", "leg_1") in legs


def test_zero_targets_land_on_the_feet_and_stand_still_for_5_s():
    backend = MujocoBackend(num_envs=1, num_threads=1)
    zero = torch.zeros(1, 333, 18, dtype=F64)
    traj = backend.run_episodes(zero, zero[:, 0], zero[:, 0])
    z = traj.qpos[0, :, 2]
    settled = z[34:]  # 0.5 s after the drop from 0.15 m
    assert not traj.diverged.any()
    assert 0.125 < float(settled.mean()) < 0.136  # feet (0.136 m below the torso) on the floor
    assert float(settled.max() - settled.min()) < 1e-3
    assert float(traj.qpos[0, -1, :2].abs().max()) < 1e-3  # no drift in x, y
    assert bool(traj.contact[0, 34:].all())  # all six legs on the ground


@pytest.mark.parametrize("joint", [0, 1, 2], ids=["hip_yaw", "hip_pitch", "knee"])
def test_a_target_step_is_followed_in_about_50_ms(joint):
    """In free fall (no gravity load on the joints) a 0.1 rad step reaches 63% in ~47 ms,
    the time constant of the paper's DART servo (pi x 15 ms)."""
    backend = MujocoBackend(num_envs=1, num_threads=1)
    model, sub = backend.model, backend.num_substeps
    data = mujoco.MjData(model)
    data.qpos[2] = 3.0
    data.ctrl[:] = 0.1
    angle = []
    for _ in range(40 * sub):  # 200 ms
        mujoco.mj_step(model, data)
        angle.append(data.qpos[JOINT_QPOS][joint::3].mean())
    angle = np.array(angle)
    t63 = (np.argmax(angle >= 0.063) + 1) * model.opt.timestep
    t95 = (np.argmax(angle >= 0.095) + 1) * model.opt.timestep
    assert 0.035 <= t63 <= 0.060
    assert t95 <= 0.2


@pytest.mark.slow
def test_1000_episodes_of_random_targets_stay_finite_and_grounded():
    backend = MujocoBackend(num_envs=1)
    g = torch.Generator().manual_seed(0)
    for _ in range(4):
        target = (torch.rand(250, 333, 18, generator=g, dtype=F64) * 2 - 1) * math.pi / 2
        zero = torch.zeros(250, 18, dtype=F64)
        traj = backend.run_episodes(target, zero, zero)
        # MuJoCo's instability warnings reset the data; run_episodes reports them as diverged.
        assert not traj.diverged.any()
        assert torch.isfinite(traj.qpos).all() and torch.isfinite(traj.qvel).all()
        assert float(traj.qpos[..., :2].abs().max()) < 5.0  # metres from the start
        assert float(traj.qpos[..., 2].max()) < 1.0  # no flight
        speed = traj.qpos[:, 1:, :3].sub(traj.qpos[:, :-1, :3]).norm(dim=-1) / 0.015
        assert float(speed.max()) < 5.0  # m/s, averaged over a control step
