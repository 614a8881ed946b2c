"""Where a run's final policy leaves the robot: the torso's up axis at the end of one episode,
for the paper's "tip-over" gait (§4.1: open-loop PPO's gaits "quite often take a form of a
hexapod flipping over to the back and then walking upside-down").

Each final-phase run replays its final policy once as it ends (its `final.pt`) and keeps the
value in its `result.json` (`final_up`), so reports and committed studies read it instead of
replaying; a report replays the runs that ended without one (its `final.pt`, or its newest
checkpoint).
"""

from __future__ import annotations

from pathlib import Path

UPSIDE_DOWN = 0.0
"""A torso whose up axis's vertical component ends below this is upside down."""


def final_up(run_dir: str | Path) -> float | None:
    """The vertical component of the torso's up axis after one episode of the run's final
    policy (from the evaluation's first start, seed 0); None for an env that does not report
    it (the task contract's optional `up_key`).

    Raises:
        CheckpointError: the run has neither a checkpoint nor a `final.pt`.
    """
    import torch
    from tensordict.nn import TensorDictModule

    from hexrl.builders import build_env, load_run
    from hexrl.envs.contract import up_key

    algorithm, config, _ = load_run(run_dir)
    if config.env.is_gym:
        return None
    threads = {"num_threads": 1} if config.env.backend == "mujoco" else {}
    env = build_env(config.env, seed=0, num_envs=1, **threads)
    try:
        key = up_key(env)
        if key is None:
            return None
        module = TensorDictModule(algorithm.policy(), in_keys=["observation"], out_keys=["action"])
        with torch.no_grad():
            data = env.rollout(env.episode_steps, module, break_when_any_done=False)
        return float(data["next", key][0, -1, 0])
    finally:
        env.close()
