"""`GymCollector`: PPO's batches from a Gymnasium env, stepped in one loop over its arrays.

Written by hand because TorchRL's per-step stack is most of the cost on a Gymnasium MuJoCo
task: through `Collector`, `GymEnv` and the transforms one HalfCheetah-v5 step cost about
1.05 ms on this project's 2-core machine, of which Gymnasium's own step was under 0.1 ms.
The loop here calls the Gymnasium env, the actor's sampler and the transforms' tensor
functions (`ClipTransform._inv_apply_transform`, `DoubleToFloat._apply_transform`,
`NormalizeObservation.observe`, `ScaleReward.scale`) directly, in the order the
`TransformedEnv` applies them, and hands back the TensorDict the `Collector` would have: the
same keys PPO reads, bitwise (tests/algorithms/test_gym_collector.py).

It takes the pipeline `PPO` builds on a Gymnasium env and nothing else; `gym_pipeline` says
why any other env is not one (PPO then uses TorchRL's `Collector`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict
from torch import nn
from torchrl.envs import EnvBase, GymWrapper, TransformedEnv
from torchrl.envs.transforms import ClipTransform, DoubleToFloat, RewardSum

from hexrl.algorithms._collector_state import is_torchrl_state, private
from hexrl.algorithms._loop_collector import NEXT_KEYS, LoopCollector, flat_transforms
from hexrl.envs.normalization import NormalizeObservation, ScaleReward

_ORDER = (DoubleToFloat, RewardSum, NormalizeObservation, ScaleReward)
"""The forward transforms the loop applies, in the only order it applies them (the order
`hexrl.builders` and `PPO` stack them). `ClipTransform` acts on actions only, anywhere."""


@dataclass
class _Pipeline:
    """A `TransformedEnv` over a Gymnasium env, taken apart."""

    base: GymWrapper
    """The innermost env, whose specs give the raw arrays' dtypes and shapes."""
    gym: Any
    """The Gymnasium env or vector env that `GymWrapper` wraps."""
    batch_shape: tuple[int, ...]
    """`()` for one env, `(N,)` for a vector env."""
    transforms: list[Any]
    """The forward transforms, in `_ORDER`."""
    clip: ClipTransform | None


def gym_pipeline(env: EnvBase) -> _Pipeline | str:
    """`env` taken apart for `GymCollector`, or why it can't be: a `GymWrapper` (`GymEnv`) of
    a Gymnasium env (a vector env with auto-reset off, as `hexrl.make_env` builds it) with
    one `"observation"` array, on the CPU, inside `TransformedEnv`s of the transforms in
    `_ORDER` (each at most once) and `ClipTransform` on the action."""
    import gymnasium

    transforms: list[Any] = []
    while isinstance(env, TransformedEnv):
        transforms = flat_transforms(env.transform) + transforms
        env = env.base_env
    if not isinstance(env, GymWrapper):
        return f"the env is a {type(env).__name__}, not TorchRL's GymWrapper/GymEnv"
    gym = private(env, "_env")
    if env.device not in (None, torch.device("cpu")):
        return f"the env is on {env.device}, not the CPU"
    if env.batch_size:
        if getattr(gym, "autoreset_mode", None) != gymnasium.vector.AutoresetMode.DISABLED:
            return "its vector env resets by itself (hexrl.make_env turns auto-reset off)"
    elif not isinstance(gym, gymnasium.Env):
        return f"it wraps a {type(gym).__name__}, not a Gymnasium env"
    if env.wrapper_frame_skip != 1:
        return f"the GymEnv repeats each action (frame_skip={env.wrapper_frame_skip})"
    if env.info_dict_reader:
        return "the GymEnv reads Gymnasium's info into the data"
    if list(env.observation_spec.keys()) != ["observation"] or env.action_keys != ["action"]:
        return "its observation is not one array (a Box space)"
    forward, clip = [], None
    for t in transforms:
        if isinstance(t, ClipTransform) and t.in_keys == [] and t.in_keys_inv == ["action"]:
            if clip is not None:
                return "it clips the action twice"
            clip = t
        elif _applies(t):
            forward.append(t)
        else:
            return f"it has a {type(t).__name__} transform, which GymCollector does not apply"
    ranks = [next(i for i, kind in enumerate(_ORDER) if isinstance(t, kind)) for t in forward]
    if ranks != sorted(set(ranks)):
        return "its transforms are not in the order " + ", ".join(k.__name__ for k in _ORDER)
    return _Pipeline(env, gym, tuple(env.batch_size), forward, clip)


def _applies(t: Any) -> bool:
    """Whether the loop applies `t` as the `TransformedEnv` does (on these keys only)."""
    if isinstance(t, DoubleToFloat):
        return t.in_keys_inv == [] and t.in_keys in ([], ["observation"])
    if isinstance(t, RewardSum):
        return t.in_keys == ["reward"] and t.out_keys == ["episode_reward"]
    return isinstance(t, NormalizeObservation | ScaleReward)


class GymCollector(LoopCollector):
    """Yields `[*B, T]` TensorDicts of `frames_per_batch` frames, as TorchRL's `Collector` on
    the same env and policy would: `observation`, `action`, `action_log_prob`, and under
    `"next"` the `observation`, `reward`, `done`, `terminated`, `truncated` and
    `episode_reward` (if `RewardSum` is there), after the env's transforms. Envs whose
    episode ended are reset before the next step, as `Collector` does.

    Args:
        env: the `TransformedEnv` PPO collects from (`gym_pipeline` must accept it).
        policy: `[*B, O]` observations to `[*B, A]` actions and `[*B]` log-probabilities
            (PPO's `GaussianSampler`), called under `no_grad`.
        frames_per_batch: a multiple of N.

    Raises:
        ValueError: an env `gym_pipeline` does not accept, naming why.
    """

    def __init__(self, env: EnvBase, policy: nn.Module, frames_per_batch: int) -> None:
        super().__init__(env, policy, gym_pipeline)
        pipeline = self.pipeline
        self._gym = pipeline.gym
        clip = pipeline.clip
        self._unclip = None if clip is None else private(clip, "_inv_apply_transform")
        self._envs = _sync_envs(pipeline.gym)
        self.transforms = pipeline.transforms
        self._batch = pipeline.batch_shape
        base = pipeline.base
        self._obs_dtype = base.observation_spec["observation"].dtype
        self._reward_dtype = base.reward_spec.dtype
        self._done_shape = tuple(base.full_done_spec["done"].shape)
        self.steps = frames_per_batch // max(1, int(torch.Size(self._batch).numel()))
        self.reset()

    def reset(self) -> None:
        """Resets every env (Gymnasium's `reset()`, unseeded: the env's seed is `set_seed`'s)
        and the transforms' per-episode state."""
        obs, _ = self._gym.reset()
        self._observation = self._reset_observation(obs, None)
        self._episode_reward = torch.zeros(self._done_shape, dtype=self._reward_dtype)

    def state_dict(self) -> dict[str, int]:
        """The counters; the Gymnasium envs' state can't be saved, so neither can the current
        episodes'."""
        return {"frames": self.frames, "iter": self.iterations}

    def load_state_dict(self, state: dict[str, Any], *, carrier: bool = False) -> None:
        """Restores `state_dict()`'s counters, or a TorchRL `Collector`'s (`_collector_state`:
        its `iter` indexes the last batch, one less than the batches counted); a carrier,
        which a Gymnasium env's episodes can't continue from, is never read (`carrier` is
        the other collectors' argument)."""
        self.frames, self.iterations = state["frames"], state["iter"] + is_torchrl_state(state)

    def _reset_observation(self, obs: Any, mask: torch.Tensor | None) -> torch.Tensor:
        """The transformed observations of a reset (`mask` `[*B, 1]`: which envs; None: all),
        as the transforms' `_reset` give them: normalised, not counted in the statistics."""
        return self.at_reset(torch.as_tensor(obs, dtype=self._obs_dtype), mask)

    def _collect(self) -> TensorDict:
        keys = ("observation", "action", "action_log_prob", "next_observation", *NEXT_KEYS)
        keys += ("episode_reward",)
        out: dict[str, list[torch.Tensor]] = {key: [] for key in keys}
        obs, episode_reward = self._observation, self._episode_reward
        for _ in range(self.steps):
            action, log_prob = self.policy(obs)
            sent = action if self._unclip is None else self._unclip(action)
            raw_obs, raw_reward, terminated, truncated = self._step(sent.numpy())
            next_obs = torch.as_tensor(raw_obs, dtype=self._obs_dtype)
            reward = torch.as_tensor(raw_reward, dtype=self._reward_dtype).reshape(self._done_shape)
            terminated = torch.as_tensor(terminated).reshape(self._done_shape)
            truncated = torch.as_tensor(truncated).reshape(self._done_shape)
            next_obs, reward, truncated, done, episode_reward, _ = self.after_step(
                next_obs, reward, terminated, truncated, episode_reward
            )
            values = (obs, action, log_prob, next_obs, reward, terminated, truncated, done)
            for key, value in zip(keys, (*values, episode_reward), strict=True):
                out[key].append(value)
            obs = next_obs
            if done.any():
                obs, episode_reward = self._reset_done(done, obs, episode_reward)
        self._observation, self._episode_reward = obs, episode_reward
        return self.stack(out, self._batch)

    def _step(self, action: np.ndarray) -> tuple[Any, Any, Any, Any]:
        """Gymnasium's step of every env: observations, rewards, terminated, truncated."""
        if self._envs is None:
            return self._gym.step(action)[:4]
        # A `SyncVectorEnv`'s envs one by one, as its `step` calls them (and as SB3's
        # DummyVecEnv does), leaving out the merge of every env's info dict into arrays,
        # which nothing here reads: 8 HalfCheetahs step in 0.32 ms instead of 0.39 ms.
        steps = [env.step(a) for env, a in zip(self._envs, action, strict=True)]
        return tuple(np.stack([s[k] for s in steps]) for k in range(4))

    def _reset_done(
        self, done: torch.Tensor, obs: torch.Tensor, episode_reward: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The next step's observations and episode returns once the ended envs are reset."""
        if not self._batch:  # one env: reset it whole, as GymEnv does
            raw, _ = self._gym.reset()
            return self._reset_observation(raw, None), torch.zeros_like(episode_reward)
        mask = done.reshape(-1)
        index = mask.nonzero()[:, 0]
        if self._envs is None:
            raw, _ = self._gym.reset(options={"reset_mask": mask.numpy()})
            raw = raw[index.numpy()]
        else:  # each ended env, as `SyncVectorEnv.reset(options={"reset_mask": ...})` does
            raw = np.stack([self._envs[i].reset(seed=None, options={})[0] for i in index.tolist()])
        obs = obs.index_put((index,), self._reset_observation(raw, done))
        return obs, torch.where(done, 0.0, episode_reward)


def _sync_envs(gym: Any) -> list | None:
    """A `SyncVectorEnv`'s envs, which `GymCollector` steps itself; None for any other env."""
    import gymnasium

    return list(gym.envs) if isinstance(gym, gymnasium.vector.SyncVectorEnv) else None
