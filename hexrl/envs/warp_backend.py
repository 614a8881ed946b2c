"""The `"warp"` backend: MuJoCo Warp, N robots as N worlds of one batched simulation.

MuJoCo Warp (`mujoco_warp`) runs MuJoCo's pipeline as Warp kernels, one thread per world, on an
NVIDIA GPU or (slowly, as a correctness check) on the CPU. Its state lives in Warp arrays; the
backend hands them to the task as torch views of the same memory (`warp.to_torch`), so a control
step on the GPU never copies the state to the host. On CUDA a physics step is captured once as
a CUDA graph and replayed on torch's current stream (three per control step, with torch's
divergence check between them), so torch's and Warp's work stay in stream order without a host
synchronisation.

MuJoCo Warp computes in float32 where the C engine uses float64, so its trajectories follow the
`"mujoco"` backend's to float32 rounding until a contact event splits them (legged contact is
chaotic); `tests/envs/test_warp_backend.py` and `benchmarks/warp.py` measure how far.
"""

from __future__ import annotations

import contextlib

import mujoco
import torch

from hexrl._checks import check_positive_int
from hexrl.envs.physics import (
    JOINT_QPOS,
    JOINT_QVEL,
    PhysicsBackend,
    Trajectory,
    load_model,
    num_legs,
)
from hexrl.envs.robots import Robot, get_robot

mjw = wp = None
"""`mujoco_warp` and `warp`, imported by the first `WarpBackend`: an optional extra, and
Warp's info log (a banner, a line per kernel module) is raised to warnings first."""

_MAX_VALUE = 1e10
"""MuJoCo's `mjMAXVAL`: the C engine warns (and the env counts a divergence) beyond it."""


def _import_warp() -> None:
    global mjw, wp
    if mjw is not None:
        return
    try:
        import warp
    except ImportError:
        raise ImportError(
            "backend 'warp' needs the mujoco-warp package: pip install -e '.[warp]' "
            "(or pip install mujoco-warp)"
        ) from None
    # Warp prints a banner and a line per kernel module it compiles or loads from its cache.
    if warp.config.log_level < warp.LOG_WARNING:
        warp.config.log_level = warp.LOG_WARNING
    warp.init()
    import mujoco_warp

    wp, mjw = warp, mujoco_warp


class _Worlds:
    """One MuJoCo Warp `Data` of W worlds, with torch views of the state the task reads.

    Attributes (torch views on the backend's device, float32 unless stated):
        qpos: `[W, Q]`, qvel: `[W, V]`, qacc: `[W, V]`, time: `[W]`, ctrl: `[W, J]`,
        sensordata: `[W, nsensordata]`, overflow: `[W]` int32 bitmask of buffer overflows.
    """

    def __init__(self, backend: WarpBackend, nworld: int) -> None:
        self.backend = backend
        with wp.ScopedDevice(backend.warp_device):
            self.data = mjw.make_data(
                backend.mj_model, nworld=nworld, nconmax=backend.nconmax, njmax=backend.njmax
            )
        d = self.data
        self.qpos, self.qvel, self.qacc = (
            wp.to_torch(d.qpos),
            wp.to_torch(d.qvel),
            wp.to_torch(d.qacc),
        )
        self.time, self.ctrl = wp.to_torch(d.time), wp.to_torch(d.ctrl)
        self.sensordata, self.overflow = wp.to_torch(d.sensordata), wp.to_torch(d.overflow)
        self._before = (self.qpos.clone(), self.qvel.clone(), self.time.clone())
        self._graph = self._warp_stream = None
        if backend.device.type == "cuda" and backend.use_graph:
            self._graph = self._capture()

    def _capture(self):
        """Records one physics step as a CUDA graph (after compiling its kernels)."""
        saved = [x.clone() for x in (self.qpos, self.qvel, self.time)]
        with wp.ScopedDevice(self.backend.warp_device):
            mjw.step(self.backend.model, self.data)  # compiles and loads every kernel first
            wp.synchronize_device()
            with wp.ScopedCapture() as capture:
                mjw.step(self.backend.model, self.data)
            wp.synchronize_device()
        for x, value in zip((self.qpos, self.qvel, self.time), saved, strict=True):
            x.copy_(value)
        return capture.graph

    def _stream(self):
        """Warp's work goes on torch's current stream: both stay in order, with no waiting."""
        if self.backend.device.type != "cuda":
            return contextlib.nullcontext()
        current = torch.cuda.current_stream(self.backend.device)
        # Kept while torch's stream stays the same: wrapping a stream registers it with Warp.
        if self._warp_stream is None or self._warp_stream.cuda_stream != current.cuda_stream:
            self._warp_stream = wp.stream_from_torch(current)
        return wp.ScopedStream(self._warp_stream)

    def set(self, rows: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        """Puts the worlds where `rows` (`[W]` bool) is set in the given state, at time 0."""
        m = rows[:, None]
        self.qpos.copy_(torch.where(m, qpos, self.qpos))
        self.qvel.copy_(torch.where(m, qvel, self.qvel))
        self.time.masked_fill_(rows, 0.0)

    def _bad(self, *arrays: torch.Tensor) -> torch.Tensor:
        """`[W]` bool, worlds with a NaN, an infinity or a value beyond `mjMAXVAL` in any of
        `arrays` (default: positions, velocities, accelerations), the C engine's checks."""
        bad = torch.zeros(self.qpos.shape[0], dtype=torch.bool, device=self.qpos.device)
        for x in arrays or (self.qpos, self.qvel, self.qacc):
            bad |= ~(x.abs() <= _MAX_VALUE).all(1)  # NaN fails the comparison too
        return bad

    def step(self, target: torch.Tensor, frozen: torch.Tensor | None = None) -> torch.Tensor:
        """One control period of every world; worlds that went bad (or are `frozen`, which sit
        parked meanwhile) get their state from before the step back.

        Args:
            target: `[W, J]` controls (joint targets in radians), any float dtype.
            frozen: `[W]` bool, worlds to hold where they are.

        Returns:
            `[W]` bool, the worlds that went bad during this step (not counting `frozen`).
        """
        for saved, x in zip(self._before, (self.qpos, self.qvel, self.time), strict=True):
            saved.copy_(x)
        self.ctrl.copy_(target)
        self.overflow.zero_()
        with self._stream():
            # MuJoCo Warp steps a bad control as if it were a number; the C engine refuses it.
            bad = self._bad(self.ctrl)
            self.ctrl.masked_fill_(bad[:, None], 0.0)
            for _ in range(self.backend.num_substeps):
                self._park(bad if frozen is None else bad | frozen)
                if self._graph is not None:
                    wp.capture_launch(self._graph)
                else:
                    with wp.ScopedDevice(self.backend.warp_device):
                        mjw.step(self.backend.model, self.data)
                bad |= self._bad()
        # A world whose contact rows overflowed has lost contacts: wrong physics. The contact
        # buffers are shared, so their overflow flags every world.
        bad |= self.overflow != 0
        hold = bad if frozen is None else bad | frozen
        # Unconditionally: testing `hold.any()` first would wait for the GPU every step.
        for saved, x in zip(self._before, (self.qpos, self.qvel, self.time), strict=True):
            x.copy_(torch.where(hold.view(-1, *[1] * (x.dim() - 1)), saved, x))
        return bad

    def _park(self, rows: torch.Tensor) -> None:
        """Puts the worlds where `rows` is set at rest in the model's pose for the rest of the
        step (their state comes back at its end). MuJoCo Warp collides all worlds through
        shared contact buffers, and the geoms of a NaN world overlap everything: left as it
        is, one such world overflows the buffers and takes contacts from the others."""
        m = rows[:, None]
        self.qpos.copy_(torch.where(m, self.backend._qpos0, self.qpos))
        self.qvel.masked_fill_(m, 0.0)

    def contact(self, hold: torch.Tensor) -> torch.Tensor:
        """`[W, L]` bool per-leg contact flags of the last substep, False where `hold`."""
        return (self.sensordata[:, : self.backend.num_legs] > 0) & ~hold[:, None]


class WarpBackend(PhysicsBackend):
    """N robots as the worlds of one MuJoCo Warp simulation, on a CUDA device or the CPU.

    The state is float32 (MuJoCo Warp's precision): `qpos`, `qvel` and `Trajectory.qpos` are
    float32 tensors on `device`; everything else follows `PhysicsBackend`. On the CPU every
    kernel runs on one core, with no graph; use it for tests, not for speed.

    Args:
        num_envs: N, the number of worlds stepped together.
        device: "cuda", "cuda:K" or "cpu".
        robot: the robot's registered name or a `Robot` (`hexrl.envs.robots`).
        contact: what the contact flags count, "any" or "ground" (`physics.CONTACTS`).
        num_threads: must be None (Warp schedules its own threads); accepted so that
            `HexapodEnv` builds every backend alike.
        nconmax: contacts allocated per world, in one pool of `nconmax * N` that all worlds
            share. In 100 episodes of random open-loop MLPs with weights in [-5, 5]
            (MAP-Elites' start) the C engine saw at most 26 in one world.
        njmax: constraint rows allocated per world (at most 104 seen there: 4 per contact
            with the pyramidal cone, plus joint limits). A world whose rows overflow has lost
            contacts, so it counts as diverged; an overflow of the shared contact pool flags
            every world. A world that goes bad mid-step is parked at rest for the step's
            remaining substeps, so that its NaN geoms do not fill the shared pool.
        deterministic: MuJoCo Warp's run-to-run determinism on the GPU (sorted contacts,
            canonical constraint rows, ordered atomics); the CPU is deterministic anyway.
        use_graph: on CUDA, replay each physics step as a captured CUDA graph.

    Raises:
        ImportError: mujoco-warp is not installed.
        ValueError: a CUDA device without an NVIDIA GPU, or a non-None `num_threads`.

    Examples:
        >>> import torch
        >>> b = WarpBackend(num_envs=2, device="cpu")
        >>> b.step(torch.zeros(2, 18, dtype=torch.float64)).tolist()
        [False, False]
        >>> b.qpos.dtype, b.qpos.shape
        (torch.float32, torch.Size([2, 25]))
    """

    dtype = torch.float32

    def __init__(
        self,
        num_envs: int,
        *,
        device: str | torch.device = "cuda",
        robot: str | Robot = "hexapod",
        contact: str = "any",
        num_threads: int | None = None,
        nconmax: int = 64,
        njmax: int = 192,
        deterministic: bool = True,
        use_graph: bool = True,
    ) -> None:
        check_positive_int("num_envs", num_envs)
        check_positive_int("nconmax", nconmax)
        check_positive_int("njmax", njmax)
        if num_threads is not None:
            raise ValueError(
                f"num_threads must be None for backend 'warp' (Warp schedules its own), "
                f"got {num_threads!r}"
            )
        _import_warp()
        self.device = torch.device(device)
        if self.device.type == "cuda" and not torch.cuda.is_available():
            raise ValueError(f"device {str(device)!r} needs an NVIDIA GPU; torch sees none")
        if self.device.type not in ("cuda", "cpu"):
            raise ValueError(f"device must be 'cuda', 'cuda:K' or 'cpu', got {str(device)!r}")
        if self.device.type == "cuda" and self.device.index is None:
            self.device = torch.device("cuda", torch.cuda.current_device())
        self.warp_device = wp.device_from_torch(self.device)
        self.robot = get_robot(robot)
        self.mj_model, self.num_substeps = load_model(self.robot, contact=contact)
        self.num_envs = num_envs
        self.num_joints, self.num_legs = self.mj_model.nu, num_legs(self.mj_model)
        self.nconmax, self.njmax, self.use_graph = nconmax, njmax, use_graph
        # MuJoCo's C engine collides boxes with its box-box routine; MuJoCo Warp uses GJK/EPA
        # unless native CCD is off, and then the same routine. Leg-against-leg contacts are
        # box-box, so this keeps them alike (the C engine runs no CCD on this model).
        self.mj_model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_NATIVECCD
        with wp.ScopedDevice(self.warp_device):
            self.model = mjw.put_model(self.mj_model)
        self.model.opt.deterministic = deterministic
        self._qpos0 = torch.tensor(self.mj_model.qpos0, **self._f32)
        self._worlds = _Worlds(self, num_envs)
        self._episode_worlds: _Worlds | None = None  # run_episodes' batch, kept for reuse
        self._contact = torch.zeros(num_envs, self.num_legs, dtype=torch.bool, device=self.device)

    def _start(self, joint_pos: torch.Tensor, joint_vel: torch.Tensor):
        """`[B, Q]`, `[B, V]` float32 start states: the model's pose plus joint offsets."""
        qpos = self._qpos0.expand(len(joint_pos), -1).clone()
        qvel = torch.zeros(len(joint_pos), self.mj_model.nv, **self._f32)
        qpos[:, JOINT_QPOS] += joint_pos.to(qpos)
        qvel[:, JOINT_QVEL] += joint_vel.to(qvel)
        return qpos, qvel

    def reset(self, mask: torch.Tensor, joint_pos: torch.Tensor, joint_vel: torch.Tensor) -> None:
        mask = mask.to(self.device)
        self._worlds.set(mask, *self._start(joint_pos, joint_vel))
        self._contact.masked_fill_(mask[:, None], False)

    def step(self, target: torch.Tensor) -> torch.Tensor:
        bad = self._worlds.step(target)
        self._contact.copy_(self._worlds.contact(bad))
        return bad

    @property
    def qpos(self) -> torch.Tensor:
        return self._worlds.qpos

    @property
    def qvel(self) -> torch.Tensor:
        return self._worlds.qvel

    @property
    def contact(self) -> torch.Tensor:
        return self._contact

    def run_episodes(
        self, target: torch.Tensor, joint_pos: torch.Tensor, joint_vel: torch.Tensor
    ) -> Trajectory:
        batch, steps, _ = target.shape
        worlds = self._episode_worlds
        if worlds is None or worlds.qpos.shape[0] != batch:
            worlds = self._episode_worlds = _Worlds(self, batch)
        everyone = torch.ones(batch, dtype=torch.bool, device=self.device)
        worlds.set(everyone, *self._start(joint_pos, joint_vel))
        qpos = torch.empty(batch, steps + 1, self.mj_model.nq, **self._f32)
        contact = torch.empty(batch, steps, self.num_legs, dtype=torch.bool, device=self.device)
        diverged = torch.empty(batch, steps, dtype=torch.bool, device=self.device)
        dead = ~everyone
        qpos[:, 0] = worlds.qpos
        for t in range(steps):
            # A diverged episode stays frozen at its last good state, as `Trajectory` says.
            bad = worlds.step(target[:, t], frozen=dead) & ~dead
            diverged[:, t] = bad
            dead |= bad
            contact[:, t] = worlds.contact(dead)
            qpos[:, t + 1] = worlds.qpos
        return Trajectory(qpos=qpos, qvel=worlds.qvel.clone(), contact=contact, diverged=diverged)

    @property
    def _f32(self) -> dict:
        return {"dtype": torch.float32, "device": self.device}

    def state_dict(self) -> dict[str, torch.Tensor]:
        w = self._worlds
        return {
            "qpos": w.qpos.cpu().clone(),
            "qvel": w.qvel.cpu().clone(),
            "time": w.time.cpu().clone(),
            "contact": self._contact.cpu().clone(),
        }

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        w = self._worlds
        mine = {"qpos": w.qpos, "qvel": w.qvel, "time": w.time, "contact": self._contact}
        for key, x in mine.items():
            if key not in state:
                raise ValueError(
                    f"state has no {key!r} entry: it is not a 'warp' backend's state "
                    f"(keys: {sorted(state)})"
                )
            if tuple(state[key].shape) != tuple(x.shape):
                raise ValueError(
                    f"state[{key!r}] must have shape {list(x.shape)}, got {list(state[key].shape)}"
                )
        for key, x in mine.items():
            x.copy_(state[key].to(x.device, x.dtype))  # in place: the torch views stay valid
