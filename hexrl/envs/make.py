"""`make_env`: builds an environment by name."""

from __future__ import annotations

from torchrl.envs import EnvBase

from hexrl.envs.hexapod import HexapodEnv

_GYM_PREFIX = "gym:"


def make_env(name: str, **kwargs: object) -> EnvBase:
    """Builds a TorchRL environment by name.

    Args:
        name: "hexapod" for `HexapodEnv`, or "gym:<id>" for any registered Gymnasium env
            through TorchRL's `GymEnv` (e.g. "gym:HalfCheetah-v5", "gym:hexrl/Hexapod-v0").
        **kwargs: passed to `HexapodEnv` or to `GymEnv` (and from there to `gymnasium.make`).

    Raises:
        ValueError: an unknown name.

    Examples:
        >>> make_env("hexapod", num_envs=3, num_threads=1).batch_size
        torch.Size([3])
    """
    if name == "hexapod":
        return HexapodEnv(**kwargs)
    if isinstance(name, str) and name.startswith(_GYM_PREFIX) and len(name) > len(_GYM_PREFIX):
        from torchrl.envs import GymEnv  # imported here: it pulls in the Gym bindings

        return GymEnv(name[len(_GYM_PREFIX) :], **kwargs)
    raise ValueError(
        f"name must be 'hexapod' or 'gym:<gymnasium id>' (e.g. 'gym:HalfCheetah-v5'), got {name!r}"
    )
