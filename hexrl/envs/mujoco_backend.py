"""The `"mujoco"` backend: MuJoCo's C engine, N states stepped by `mujoco.rollout`.

One `MjModel`, one `MjData` per worker thread and a persistent `mujoco.rollout.Rollout` thread
pool. The N env states live in one `[N, nstate]` array of MuJoCo's full physics state; a control
step is one `rollout` call of `num_substeps` physics steps over all N, so no Python runs
between substeps and the C threads share the batch; or, through `lanes()`, one call per block
of rows, each on its calling thread.
"""

from __future__ import annotations

import copy
import itertools

import mujoco
import mujoco.rollout
import numpy as np
import torch

from hexrl._checks import check_positive_int
from hexrl.envs.backends import available_cores
from hexrl.envs.physics import (
    JOINT_QPOS,
    JOINT_QVEL,
    PhysicsBackend,
    Trajectory,
    load_model,
    num_legs,
)
from hexrl.envs.robots import Robot, get_robot

_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS.value
EPISODES_PER_CALL = 256
"""Whole episodes per `rollout` call in `run_episodes`: keeps its state buffer near 100 MB."""


class MujocoBackend(PhysicsBackend):
    """N robots on MuJoCo's CPU engine with a persistent thread pool.

    Args:
        num_envs: N, the number of envs stepped together.
        num_threads: worker threads of the pool; default: the cores this process may use.
            Results do not depend on it: each env is simulated by one thread at a time.
        robot: the robot's registered name or a `Robot` (`hexrl.envs.robots`).
        contact: what the contact flags count, "any" or "ground" (`physics.CONTACTS`).
        device: must be "cpu".

    Examples:
        >>> import torch
        >>> b = MujocoBackend(num_envs=2, num_threads=1)
        >>> b.step(torch.zeros(2, 18, dtype=torch.float64)).tolist()
        [False, False]
        >>> b.qpos.shape
        torch.Size([2, 25])
    """

    def __init__(
        self,
        num_envs: int,
        *,
        num_threads: int | None = None,
        robot: str | Robot = "hexapod",
        contact: str = "any",
        device: str | torch.device = "cpu",
    ) -> None:
        check_positive_int("num_envs", num_envs)
        if num_threads is not None:
            check_positive_int("num_threads", num_threads)
        self.device = torch.device(device)
        if self.device.type != "cpu":
            raise ValueError(f"device must be 'cpu' for backend 'mujoco', got {device!r}")
        self.robot = get_robot(robot)
        self.model, self.num_substeps = load_model(self.robot, contact=contact)
        self.num_envs = num_envs
        self.num_joints, self.num_legs = self.model.nu, num_legs(self.model)
        self.num_threads = num_threads or available_cores()
        self._datas = [mujoco.MjData(self.model) for _ in range(self.num_threads)]
        # nthread=0 runs on the calling thread, which is what one thread means.
        self._pool = mujoco.rollout.Rollout(nthread=self.num_threads if self.num_threads > 1 else 0)
        self._initial = self._initial_state()
        nq, nv, size = self.model.nq, self.model.nv, self._initial.size
        self._qpos_cols = slice(1, 1 + nq)  # full physics state: time, qpos, qvel, ...
        self._qvel_cols = slice(1 + nq, 1 + nq + nv)
        self._models = [self.model] * num_envs
        self._state = np.tile(self._initial, (num_envs, 1))
        self._contact = np.zeros((num_envs, self.num_legs), dtype=bool)
        self._ctrl = np.zeros((num_envs, self.num_substeps, self.model.nu))
        self._out_state = np.zeros((num_envs, self.num_substeps, size))
        self._out_sensor = np.zeros((num_envs, self.num_substeps, self.model.nsensordata))
        self._views()
        self._lane_pools: list[mujoco.rollout.Rollout] = []
        self._is_lane = False

    def _views(self) -> None:
        # Torch views of the numpy buffers: no copy when the task reads them.
        self._qpos = torch.from_numpy(self._state[:, self._qpos_cols])
        self._qvel = torch.from_numpy(self._state[:, self._qvel_cols])
        self._contact_t = torch.from_numpy(self._contact)

    def _initial_state(self) -> np.ndarray:
        data = mujoco.MjData(self.model)
        state = np.zeros(mujoco.mj_stateSize(self.model, _FULL))
        mujoco.mj_getState(self.model, data, state, _FULL)
        return state

    def _chunk(self, batch: int) -> int:
        # Episodes differ in cost with their contacts, so small chunks keep every thread busy
        # to the end of a whole-episode call (halves of the batch ran ~10% slower than chunks
        # of 4 at B = 256); for single control steps the size made no measurable difference.
        return max(1, batch // (self.num_threads * 32))

    def _start_states(self, joint_pos: np.ndarray, joint_vel: np.ndarray) -> np.ndarray:
        state = np.tile(self._initial, (len(joint_pos), 1))
        state[:, self._qpos_cols][:, JOINT_QPOS] += joint_pos
        state[:, self._qvel_cols][:, JOINT_QVEL] += joint_vel
        return state

    def reset(self, mask: torch.Tensor, joint_pos: torch.Tensor, joint_vel: torch.Tensor) -> None:
        rows = mask.numpy()
        self._state[rows] = self._start_states(joint_pos.numpy()[rows], joint_vel.numpy()[rows])
        self._contact[rows] = False

    def _rollout(self, start, ctrl, state, sensor) -> None:
        batch = len(start)
        models = self._models if batch == self.num_envs else [self.model] * batch
        self._pool.rollout(
            models,
            self._datas,
            start,
            ctrl,
            skip_checks=True,
            nstep=ctrl.shape[1],
            state=state,
            sensordata=sensor,
            chunk_size=self._chunk(batch),
        )

    def _finite_and_on_time(self, state: np.ndarray, start_time: np.ndarray) -> np.ndarray:
        # After an instability warning MuJoCo resets the data and rollout stops stepping it,
        # so its clock falls behind: the clock catches warnings, isfinite catches NaNs.
        expected = start_time + self.num_substeps * self.model.opt.timestep
        on_time = np.abs(state[..., 0] - expected) < 0.5 * self.model.opt.timestep
        return on_time & np.isfinite(state).all(-1)

    def step(self, target: torch.Tensor) -> torch.Tensor:
        self._ctrl[:] = target.numpy()[:, None, :]
        self._rollout(self._state, self._ctrl, self._out_state, self._out_sensor)
        end = self._out_state[:, -1]
        ok = self._finite_and_on_time(end, self._state[:, 0])
        np.copyto(self._state, end, where=ok[:, None])
        np.greater(self._out_sensor[:, -1, : self.num_legs], 0, out=self._contact)
        self._contact &= ok[:, None]
        return torch.from_numpy(~ok)

    @property
    def qpos(self) -> torch.Tensor:
        return self._qpos

    @property
    def qvel(self) -> torch.Tensor:
        return self._qvel

    @property
    def contact(self) -> torch.Tensor:
        return self._contact_t

    def run_episodes(
        self, target: torch.Tensor, joint_pos: torch.Tensor, joint_vel: torch.Tensor
    ) -> Trajectory:
        batch, steps, _ = target.shape
        start = self._start_states(joint_pos.numpy(), joint_vel.numpy())
        ctrl = target.numpy()
        qpos = np.empty((batch, steps + 1, self.model.nq))
        qvel = np.empty((batch, self.model.nv))
        contact = np.empty((batch, steps, self.num_legs), dtype=bool)
        diverged = np.empty((batch, steps), dtype=bool)
        # rollout records every physics step's full state; chunks bound that buffer.
        size = min(batch, EPISODES_PER_CALL)
        out = np.empty((size, steps * self.num_substeps, start.shape[1]))
        sensor = np.empty((size, steps * self.num_substeps, self.model.nsensordata))
        for lo in range(0, batch, size):
            rows = slice(lo, min(lo + size, batch))
            n = rows.stop - rows.start
            states, contact[rows], diverged[rows] = self._episodes(
                start[rows], ctrl[rows], out[:n], sensor[:n]
            )
            qpos[rows] = states[..., self._qpos_cols]
            qvel[rows] = states[:, -1, self._qvel_cols]
        return Trajectory(
            qpos=torch.from_numpy(qpos),
            qvel=torch.from_numpy(qvel),
            contact=torch.from_numpy(contact),
            diverged=torch.from_numpy(diverged),
        )

    def _episodes(self, start, target, out, sensor):
        """One rollout call; returns the states `[b, T + 1, nstate]` at control-step ends
        (frozen after a divergence), the contact flags and the divergence flags."""
        batch, steps, sub = len(start), target.shape[1], self.num_substeps
        self._rollout(start, np.repeat(target, sub, axis=1), out, sensor)
        states = np.concatenate([start[:, None], out[:, sub - 1 :: sub]], axis=1)
        ok = self._finite_and_on_time(states[:, 1:], states[:, :-1, 0])  # [b, T]
        good = np.logical_and.accumulate(ok, axis=1)
        contact = (sensor[:, sub - 1 :: sub, : self.num_legs] > 0) & good[..., None]
        diverged = ~good & np.concatenate([np.ones((batch, 1), bool), good[:, :-1]], axis=1)
        if not good.all():
            # Freeze each diverged episode at its last good state, as `step` does.
            last_good = np.maximum.accumulate(np.where(good, np.arange(1, steps + 1), 0), axis=1)
            index = np.concatenate([np.zeros((batch, 1), int), last_good], axis=1)
            states = np.take_along_axis(states, index[..., None], axis=1)
        return states, contact, diverged

    def state_dict(self) -> dict[str, torch.Tensor]:
        return {
            "state": torch.from_numpy(self._state.copy()),
            "contact": torch.from_numpy(self._contact.copy()),
        }

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        for key, mine in (("state", self._state), ("contact", self._contact)):
            value = state[key]
            if tuple(value.shape) != mine.shape:
                raise ValueError(
                    f"state[{key!r}] must have shape {list(mine.shape)}, got {list(value.shape)}"
                )
        # In place: the qpos/qvel/contact tensors are views of these arrays.
        self._state[:] = state["state"].numpy()
        self._contact[:] = state["contact"].numpy()

    def lanes(self) -> list[MujocoBackend]:
        """One lane per thread of the pool (at most one per env), each stepping its block of
        rows on the calling thread with its own `MjData`.

        A control step is 3 physics steps, so the pool's hand-out and wait, once per step,
        are a large share of it: a bare loop of two lanes (the policy and the physics calls
        alone) ran a closed-loop batch at 0.94 of whole-episode calls where one loop over the
        pool ran at 0.76; with the task's per-step bookkeeping in each lane the two measure
        alike, within a noisy machine's spread (docs/speed.md). Each env is simulated alone
        either way: the same bits.
        """
        count = min(self.num_threads, self.num_envs)
        if count == 1:
            return [self]
        while len(self._lane_pools) < count:
            self._lane_pools.append(mujoco.rollout.Rollout(nthread=0))
        bounds = np.linspace(0, self.num_envs, count + 1).round().astype(int)
        blocks = itertools.pairwise(bounds.tolist())
        return [self._lane(k, slice(lo, hi)) for k, (lo, hi) in enumerate(blocks)]

    def _lane(self, k: int, rows: slice) -> MujocoBackend:
        lane = copy.copy(self)  # the model and settings; the buffers below are views
        lane.num_envs, lane.num_threads = rows.stop - rows.start, 1
        lane._datas, lane._pool, lane._lane_pools = [self._datas[k]], self._lane_pools[k], []
        lane._is_lane = True
        lane._models = self._models[: lane.num_envs]
        for name in ("_state", "_contact", "_ctrl", "_out_state", "_out_sensor"):
            setattr(lane, name, getattr(self, name)[rows])
        lane._views()
        return lane

    def close(self) -> None:
        if self._is_lane:  # a view: its backend owns the pool
            return
        for pool in self._lane_pools:
            pool.close()
        if self._pool.rollout_ is not None:
            self._pool.close()
