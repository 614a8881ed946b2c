"""`make_env`: builds an environment by name."""

from __future__ import annotations

from torchrl.envs import EnvBase

from hexrl._checks import check_positive_int
from hexrl.envs.locomotion import AntEnv, HexapodEnv, LocomotionEnv
from hexrl.envs.robots import available_robots

_CLASSES = {"hexapod": HexapodEnv, "ant": AntEnv}
"""The env class of the built-in robots; another registered robot gets a `LocomotionEnv`."""

GYM_PREFIX = "gym:"


def env_names() -> list[str]:
    """What `make_env` takes: the registered robots, and "gym:<id>"."""
    return [*available_robots(), f"{GYM_PREFIX}<gymnasium id>"]


def make_env(name: str, **kwargs: object) -> EnvBase:
    """Builds a TorchRL environment by name.

    Args:
        name: a registered robot for a `LocomotionEnv` of it ("hexapod": `HexapodEnv`,
            "ant": `AntEnv`), or
            "gym:<id>" for any registered Gymnasium env through TorchRL's `GymEnv` (e.g.
            "gym:HalfCheetah-v5", "gym:hexrl/Hexapod-v0").
        **kwargs: passed to `LocomotionEnv`; for a Gymnasium env, `num_envs` > 1 makes it
            Gymnasium's `SyncVectorEnv` of that many (below), and the rest go to TorchRL's
            `GymEnv` (which passes what it does not take to `gymnasium.make`) for one env,
            to `gymnasium.make_vec` (and so to every env's constructor) for several.

    A Gymnasium env comes through TorchRL: one env as `GymEnv(id)`, N envs as
    `GymWrapper(gymnasium.make_vec(id, N, vectorization_mode="sync"))` with auto-reset off
    (TorchRL resets the envs whose episode ended). Not TorchRL's `GymEnv(id, num_envs=N)`,
    which runs an `AsyncVectorEnv` of N processes: on 2 cores PPO on 8 HalfCheetahs collected
    at half the speed of the sync vector env, whose N envs step in this process.

    Raises:
        ValueError: an unknown name.

    Examples:
        >>> make_env("hexapod", num_envs=3, num_threads=1).batch_size
        torch.Size([3])
        >>> make_env("ant", num_envs=2, num_threads=1).action_spec.shape
        torch.Size([2, 8])
    """
    if isinstance(name, str) and name in _CLASSES:
        return _CLASSES[name](**kwargs)
    if isinstance(name, str) and name in available_robots():
        return LocomotionEnv(robot=name, **kwargs)
    if isinstance(name, str) and name.startswith(GYM_PREFIX) and len(name) > len(GYM_PREFIX):
        return _gym_env(name[len(GYM_PREFIX) :], **kwargs)
    raise ValueError(f"name must be one of {env_names()} (e.g. 'gym:HalfCheetah-v5'), got {name!r}")


def _gym_env(gym_id: str, num_envs: int = 1, **kwargs: object) -> EnvBase:
    # Imported here: they pull in the Gym bindings.
    import gymnasium
    from torchrl.envs import GymEnv, GymWrapper

    if num_envs == 1:
        return GymEnv(gym_id, **kwargs)
    check_positive_int("num_envs", num_envs)
    vector = gymnasium.make_vec(
        gym_id,
        num_envs=num_envs,
        vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": gymnasium.vector.AutoresetMode.DISABLED},
        **kwargs,
    )
    return GymWrapper(vector)
