"""Training frames/s of PPO on the hexapod, against the raw physics limit and against the same
PPO fed by TorchRL's `GymEnv`, measured in one process.

All three use the paper's closed-loop settings (configs/ppo/closed_loop.yaml: [5, 5] nets,
batches of 32 Ki frames, 10 epochs of 32 minibatches); a frame is one 15 ms control step.

(a) raw `mujoco.rollout` of whole episodes, all cores, on the joint targets PPO's stochastic
    policy produced: the physics limit for PPO's own gaits;
(b) hexrl: one PPO iteration (collection through TorchRL's `Collector` over `HexapodEnv` of
    64 envs, then the updates), as `hexrl train` runs it;
(c) baseline: the same PPO on TorchRL's `GymEnv("hexrl/Hexapod-v0")`, one env, the way a
    Gymnasium env usually enters TorchRL.

Rounds run a, b, c in turn so that a slow spell of the shared machine hits a round alike; each
ratio pairs runs of one round, and the table shows medians.
Targets on a 2-core machine: b/a >= 0.5 and b/c >= 5.

    python benchmarks/ppo.py [--rounds 3] [--baseline-rounds 1] [--num-envs 64]
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings
from pathlib import Path

import torch
from torchrl.envs import GymEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type

from hexrl.algorithms import PPO
from hexrl.builders import build_algorithm
from hexrl.config import load_config
from hexrl.envs import EPISODE_STEPS, action_to_control
from hexrl.envs.mujoco_backend import available_cores

CONFIG = Path(__file__).parents[1] / "configs" / "ppo" / "closed_loop.yaml"


def ppo_kwargs(config) -> dict:
    kwargs = {k: v for k, v in vars(config.algorithm).items() if k != "name"}
    return {**kwargs, "seed": config.seed}


def recorded_targets(ppo: PPO) -> torch.Tensor:
    """`[N, 333, 18]` joint targets of one stochastic episode per env."""
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        td = ppo.train_env.rollout(EPISODE_STEPS, ppo.actor, break_when_any_done=False)
    return action_to_control(td["action"])


def timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--baseline-rounds", type=int, default=1, help="(c) is ~80 s a round")
    parser.add_argument("--num-envs", type=int, default=64, help="N of (b); the config's is 64")
    args = parser.parse_args()
    warnings.filterwarnings("ignore")
    config = load_config(CONFIG, [f"env.num_envs={args.num_envs}"])
    ppo = build_algorithm(config)
    ppo.set_seed(config.seed)
    batch = config.algorithm.frames_per_batch
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gym = PPO(GymEnv("hexrl/Hexapod-v0", controller="closed_loop"), **ppo_kwargs(config))
    gym.set_seed(config.seed)
    env = ppo.env
    zeros = torch.zeros(env.batch_size[0], 18, dtype=torch.float64)

    ppo.step()  # warm-up: the first iteration also fills caches
    rows = {"a": [], "b": [], "c": [], "collect": [], "update": []}
    for r in range(args.rounds):
        target = recorded_targets(ppo)
        raw_frames = target.shape[0] * target.shape[1]
        raw_seconds = timed(lambda t=target: env.backend.run_episodes(t, zeros, zeros))
        rows["a"].append(raw_frames / raw_seconds)
        start = time.perf_counter()
        metrics = ppo.step()
        rows["b"].append(batch / (time.perf_counter() - start))
        rows["collect"].append(metrics["time/collect_seconds"])
        rows["update"].append(metrics["time/update_seconds"])
        if r < args.baseline_rounds:
            rows["c"].append(batch / timed(gym.step))
        done = ", ".join(f"{k} {v[-1]:,.1f}" for k, v in rows.items() if v)
        print(f"round {r}: {done}", flush=True)

    def median(name):
        return statistics.median(rows[name])

    b_over_a = statistics.median(b / a for a, b in zip(rows["a"], rows["b"], strict=True))
    b_over_c = statistics.median(
        [b / c for b, c in zip(rows["b"], rows["c"], strict=False)] or [float("nan")]
    )
    print(
        f"\nclosed loop, {env.batch_size[0]} envs, batch {batch}, "
        f"{config.algorithm.num_epochs} epochs x {config.algorithm.num_minibatches} minibatches, "
        f"{available_cores()} cores, {args.rounds} rounds ({args.baseline_rounds} of (c))"
    )
    print("| what | frames/s |")
    print("|---|---:|")
    print(f"| (a) raw mujoco.rollout, whole episodes, PPO's actions | {median('a'):,.0f} |")
    print(f"| (b) hexrl PPO, HexapodEnv, collection + updates | {median('b'):,.0f} |")
    if rows["c"]:
        print(f"| (c) the same PPO on TorchRL GymEnv('hexrl/Hexapod-v0') | {median('c'):,.0f} |")
    print(
        f"per iteration of (b): collection {median('collect'):.2f} s "
        f"({batch / median('collect'):,.0f} frames/s), updates {median('update'):.2f} s"
    )
    print(f"b/a = {b_over_a:.3f} (target >= 0.5)   b/c = {b_over_c:.2f} (target >= 5)")


if __name__ == "__main__":
    main()
