"""`StaggeredStarts`: N envs that run out of phase, so a short batch still sees whole episodes.

Envs that start together stay in step: with N envs x S steps per batch and S shorter than an
episode's T steps, every batch would see the same part of the episode (the first S steps of
all N, then the next S, ...). Cutting env i's first episode short, after `T - o_i` steps with
`o_i = floor(i T / N)`, puts the envs' episodes `T / N` steps apart from then on, so any S
consecutive steps of the N envs hold every step of the episode about `N S / T` times, as a
single env's long batch does. It is the "random initial episode length" of massively parallel
locomotion codes, with evenly spread offsets instead of random ones (nothing to seed).

TorchRL's `StepCounter` truncates at a fixed count from each reset, and its count travels in
the data (it restarts at 0 at every reset), so it can't give one env a shorter first episode;
this transform keeps the countdown in its own buffers, which checkpoints carry.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Categorical, Composite
from torchrl.envs.transforms import Transform

from hexrl._checks import check_positive_int


class StaggeredStarts(Transform):
    """Ends env i's first episode after `T - floor(i T / N)` steps (`truncated`), once.

    Env 0 keeps its whole first episode; after its first episode every env runs whole
    episodes, `T / N` steps out of phase with its neighbours. An episode that the env itself
    ends first (a divergence, say) ends as it would have.

    Args:
        num_envs: N, the env's batch size.
        episode_steps: T, the env's episode length in steps.

    Keys: writes `"shortened"` `[N, 1]` bool at reset and step: this step belongs to the first
    episode of an env with an offset, the one the transform cuts short (unless the env ends it
    first); its end is no whole episode's, so learning curves leave it out. Sets
    `"truncated"` and `"done"` `[N, 1]` where it cuts.

    Examples:
        >>> from torchrl.envs import TransformedEnv
        >>> from hexrl.envs import HexapodEnv
        >>> env = TransformedEnv(HexapodEnv(num_envs=4, num_threads=1), StaggeredStarts(4, 333))
        >>> td = env.rollout(333, break_when_any_done=False)
        >>> td["next", "done"].squeeze(-1).float().argmax(-1).tolist()  # each env's first end
        [332, 249, 166, 83]
    """

    def __init__(self, num_envs: int, episode_steps: int) -> None:
        check_positive_int("num_envs", num_envs)
        check_positive_int("episode_steps", episode_steps)
        super().__init__()
        self.num_envs, self.episode_steps = num_envs, episode_steps
        self.register_buffer("left", torch.zeros(num_envs, dtype=torch.int64))
        self.register_buffer("shortening", torch.zeros(num_envs, dtype=torch.bool))
        self.restart()

    def restart(self) -> None:
        """Staggers again from the next reset: env i's coming episode is cut at `T - o_i`."""
        offsets = torch.arange(self.num_envs) * self.episode_steps // self.num_envs
        self.left.copy_(self.episode_steps - offsets)
        self.shortening.copy_(offsets > 0)

    def _on(self, device: torch.device) -> None:
        # The countdown lives where the env's flags do: no copy, and no wait for a GPU, a step.
        if self.left.device != device:
            self.left, self.shortening = self.left.to(device), self.shortening.to(device)

    def advance(self, done: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """One step of the countdown, given the env's `done` `[N, 1]`: returns where this
        step is cut `[N, 1]` (to add to `truncated` and `done`) and `"shortened"` `[N, 1]`."""
        self._on(done.device)
        shortened = self.shortening.reshape(done.shape).clone()
        self.left -= self.shortening.long()
        ended = done.reshape(-1)
        cut = self.shortening & (self.left == 0) & ~ended
        self.shortening &= ~(ended | cut)
        return cut.reshape(done.shape), shortened

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        done = next_tensordict.get("done")  # [N, 1]
        cut, shortened = self.advance(done)
        next_tensordict.set("truncated", next_tensordict.get("truncated") | cut)
        next_tensordict.set("done", done | cut)
        next_tensordict.set("shortened", shortened)
        return next_tensordict

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        done = tensordict_reset.get("done")
        self._on(done.device)
        tensordict_reset.set("shortened", self.shortening.reshape(done.shape).clone())
        return tensordict_reset

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        done = self.parent.full_done_spec["done"]
        observation_spec["shortened"] = Categorical(
            2, shape=done.shape, dtype=torch.bool, device=done.device
        )
        return observation_spec
