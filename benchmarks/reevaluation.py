"""What the Reevaluation hook costs per call: every elite of a closed-loop MAP-Elites archive
re-run from the same S seeded starts, against the raw physics measured in the same process.

Builds the closed-loop config's MAP-Elites (hidden [4, 5], 4 bins, 200 per generation), runs
its random start and `--generations` generations, then times `--rounds` calls of the hook's
`Reevaluator` (S = `--samples`) on the archive, and (a) the raw physics
(`backend.run_episodes`) on the recorded joint targets of 200 of those episodes. Prints the
call's seconds, its episodes/s and their ratio to (a)'s.

    python benchmarks/reevaluation.py [--samples 8] [--generations 3] [--rounds 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
from trainer_overhead import recorded_targets  # a sibling script: benchmarks/ is on sys.path

from hexrl.algorithms import MAPElites
from hexrl.algorithms.sampling import Reevaluator
from hexrl.envs import HexapodEnv


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=8)
    parser.add_argument("--generations", type=int, default=3)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(1)  # as `hexrl` does: the physics threads take the cores
    env = HexapodEnv(controller="closed_loop", num_envs=200, seed=0)
    me = MAPElites(env, hidden=[4, 5], batch_size=200, mutation_rate=0.188637, seed=0)
    for _ in range(args.generations + 1):
        me.step()
    elites = me.archive.params[me.archive.filled]
    reevaluator = Reevaluator(env, me.mlp, args.samples, seed=0, chunk=max(1, 256 // args.samples))
    replay = HexapodEnv(controller="closed_loop", num_envs=200, seed=0)
    targets = recorded_targets(replay, me.mlp, elites[:200].repeat(1 + 200 // len(elites), 1)[:200])
    zeros = torch.zeros(200, 18, dtype=torch.float64)
    episodes = len(elites) * args.samples
    calls, raw = [], []
    for _ in range(args.rounds):
        start = time.perf_counter()
        env.backend.run_episodes(targets, zeros, zeros)
        raw.append(200 / (time.perf_counter() - start))
        start = time.perf_counter()
        reevaluator(elites)
        calls.append(time.perf_counter() - start)
    rate = [episodes / c for c in calls]
    ratio = [r / a for r, a in zip(rate, raw, strict=True)]
    print(
        f"{len(elites)} elites x {args.samples} starts = {episodes:,} episodes "
        f"({episodes * env.frames_per_episode:,} frames) per call"
    )
    print(
        f"call {statistics.median(calls):.1f} s; {statistics.median(rate):,.0f} episodes/s; "
        f"raw physics {statistics.median(raw):,.0f} episodes/s; ratio "
        f"{statistics.median(ratio):.3f} (rounds: " + ", ".join(f"{x:.3f}" for x in ratio) + ")"
    )
    reevaluator.close()
    env.close(), replay.close()


if __name__ == "__main__":
    main()
