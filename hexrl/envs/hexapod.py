"""`HexapodEnv`: the hexapod task as a batched TorchRL environment."""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from hexrl._checks import check_positive_int, check_tensor
from hexrl.envs.physics import NUM_JOINTS, NUM_LEGS, PhysicsBackend, make_backend
from hexrl.envs.task import EPISODE_STEPS, HexapodTask, observation_dim


class HexapodEnv(EnvBase):
    """N hexapods walking along x for 5 s, stepped together by a physics backend.

    Episodes end after 333 control steps of 15 ms (`truncated`), or early where the physics
    diverged (`terminated` and `diverged`); the other envs carry on. Partial resets go through
    `"_reset"`, as TorchRL's rollouts and collectors send it.

    Args:
        controller: "closed_loop" (observes the 18 joint angles) or "open_loop" (observes the
            time modulo 1 s).
        num_envs: N, the batch size.
        backend: the physics backend's registered name; see `hexrl.envs.available_backends`.
        reset_noise_scale: U(-1, 1) times this is added to the joint angles and velocities at
            reset; default 0.1 closed loop, 0 open loop (the paper's PPO code's default; the
            paper's text states no reset noise, and its MAP-Elites code is not public).
        num_threads: threads of the "mujoco" backend's pool; default all cores this process
            may use ("warp" takes none).
        seed: seeds the reset noise; env i's episodes depend only on the seed and on i.
        device: the backend's device; default the backend's own ("cpu" for "mujoco", "cuda"
            for "warp", which also runs on "cpu").
        contact: "any" (default): a leg's contact flag counts any contact of its lower leg, as
            the lab's descriptor code does; "ground": only its contacts with the floor, as the
            paper's text words it ("in contact with the ground").

    Keys (shapes for the batch `[N]`; all but `action` are written by `reset` and `step`):
        action: `[N, 18]` float32 joint commands in radians, clipped to [-1, 1].
        observation: `[N, O]` float32, O = 1 (open loop: seconds modulo 1) or 18 (closed loop:
            joint angles, radians, leg-major: leg k's yaw, pitch, knee at 3k, 3k+1, 3k+2).
        reward: `[N, 1]` float32 forward displacement of the torso in this step, metres.
        contact: `[N, 6]` bool, per leg, whether its lower segment (tibia or foot) touched
            anything (the floor only, with `contact="ground"`) in this step.
        descriptor: `[N, 6]` float32, per leg, the fraction of this episode's steps in contact;
            where `done` is set it is the episode's descriptor.
        distance: `[N, 1]` float32 metres walked along x since reset (the sum of the episode's
            rewards); where `done` is set it is the episode's fitness.
        diverged: `[N, 1]` bool, the physics went unstable in this step (the state was kept
            from before the step, the reward is 0).
        done, terminated, truncated: `[N, 1]` bool; truncated at 333 steps, terminated on
            divergence, done = either.

    Examples:
        >>> env = HexapodEnv(controller="open_loop", num_envs=4, num_threads=1)
        >>> td = env.rollout(333, break_when_any_done=False)
        >>> td["next", "distance"].shape, td["next", "done"][:, -1].all().item()
        (torch.Size([4, 333, 1]), True)
        >>> result = env.run_open_loop(torch.zeros(2, 333, 18))
        >>> result["descriptor"].shape
        torch.Size([2, 6])
    """

    batch_locked = True

    def __init__(
        self,
        *,
        controller: str = "closed_loop",
        num_envs: int = 1,
        backend: str = "mujoco",
        reset_noise_scale: float | None = None,
        num_threads: int | None = None,
        seed: int | None = None,
        device: str | torch.device | None = None,
        contact: str = "any",
    ) -> None:
        check_positive_int("num_envs", num_envs)
        obs_dim = observation_dim(controller)
        where = {} if device is None else {"device": device}
        physics = make_backend(
            backend, num_envs=num_envs, num_threads=num_threads, contact=contact, **where
        )
        self.contact_kind = contact
        """What the contact flags (and so the descriptor) count: "any" or "ground"."""
        super().__init__(device=physics.device, batch_size=torch.Size([num_envs]))
        self.controller = controller
        self.backend_name = backend
        """The backend's registered name."""
        self.task = HexapodTask(physics, controller, reset_noise_scale=reset_noise_scale, seed=seed)
        self._make_specs(num_envs, obs_dim)

    @property
    def backend(self) -> PhysicsBackend:
        """The physics backend stepping the N envs."""
        return self.task.backend

    def _make_specs(self, n: int, obs_dim: int) -> None:
        flag = {"n": 2, "shape": (n, 1), "dtype": torch.bool, "device": self.device}
        self.observation_spec = Composite(
            observation=Unbounded(shape=(n, obs_dim), device=self.device),
            contact=Categorical(2, shape=(n, NUM_LEGS), dtype=torch.bool, device=self.device),
            descriptor=Bounded(0.0, 1.0, shape=(n, NUM_LEGS), device=self.device),
            distance=Unbounded(shape=(n, 1), device=self.device),
            diverged=Categorical(**flag),
            shape=(n,),
            device=self.device,
        )
        self.action_spec = Bounded(-1.0, 1.0, shape=(n, NUM_JOINTS), device=self.device)
        self.reward_spec = Unbounded(shape=(n, 1), device=self.device)
        self.done_spec = Composite(
            done=Categorical(**flag),
            terminated=Categorical(**flag),
            truncated=Categorical(**flag),
            shape=(n,),
            device=self.device,
        )

    def _output(self, contact, diverged, terminated, truncated, reward=None) -> TensorDict:
        out = TensorDict(
            observation=self.task.observation(),
            contact=contact,
            descriptor=self.task.descriptor(),
            distance=self.task.distance()[:, None],
            diverged=diverged[:, None],
            done=(terminated | truncated)[:, None],
            terminated=terminated[:, None],
            truncated=truncated[:, None],
            batch_size=self.batch_size,
            device=self.device,
        )
        if reward is not None:
            out["reward"] = reward[:, None]
        return out

    def _reset(self, tensordict: TensorDictBase | None, **kwargs) -> TensorDict:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        if mask is not None:
            mask = mask.reshape(self.batch_size)
        self.task.reset(mask)
        no = torch.zeros(self.batch_size, dtype=torch.bool, device=self.device)
        return self._output(self.task.backend.contact.clone(), no, no, no)

    def _step(self, tensordict: TensorDictBase) -> TensorDict:
        action = tensordict.get("action", None)
        if action is None:
            raise KeyError("the input tensordict has no 'action' entry")
        # On a GPU the finiteness check would wait for the device every step; a NaN action
        # there makes the physics diverge instead, which ends the episode (`terminated`).
        check_tensor(
            "action",
            action,
            (*self.batch_size, NUM_JOINTS),
            self.device,
            finite=self.device.type == "cpu",
        )
        t = self.task.step(action)
        return self._output(t.contact, t.diverged, t.diverged, t.truncated, t.reward)

    def _set_seed(self, seed: int | None) -> None:
        self.task.seed(seed)

    def run_open_loop(self, action: torch.Tensor) -> TensorDict:
        """The fast path for open-loop controllers: B whole episodes in one physics call.

        Bitwise identical to resetting an env with `reset_noise_scale=0` and stepping it
        through the same actions, and independent of the N stepped envs (which it leaves alone).

        Args:
            action: `[B, T, 18]` actions for T <= 333 control steps, any B.

        Returns:
            TensorDict `[B]`: `distance` `[B]` float32 metres, `descriptor` `[B, 6]` float32,
            `diverged` `[B]` bool, final `qpos` `[B, 25]` and `qvel` `[B, 24]` float64.
        """
        is_batch = isinstance(action, torch.Tensor) and action.dim() == 3
        if not (is_batch and action.shape[0] >= 1 and 1 <= action.shape[1] <= EPISODE_STEPS):
            got = list(action.shape) if isinstance(action, torch.Tensor) else type(action).__name__
            raise ValueError(
                f"action must have shape [B, T, {NUM_JOINTS}] with B >= 1 and "
                f"1 <= T <= {EPISODE_STEPS}, got {got}"
            )
        check_tensor("action", action, (*action.shape[:2], NUM_JOINTS), self.device)
        return self.task.run_open_loop(action)

    def get_state(self) -> dict:
        """Everything the N envs need to continue bitwise: physics, episode counters and each
        env's reset-noise stream, as tensors, ints and dicts that
        `torch.load(weights_only=True)` accepts.

        Not `state_dict`: `nn.Module.state_dict` keeps its meaning (the module's buffers).
        """
        return self.task.state_dict()

    def set_state(self, state: dict) -> None:
        """Restores what `get_state` returned, for an env with the same N and backend."""
        self.task.load_state_dict(state)

    def close(self, *, raise_if_closed: bool = True) -> None:
        if not self.is_closed:
            self.task.backend.close()
        super().close(raise_if_closed=raise_if_closed)
