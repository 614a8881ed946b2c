"""The `hexrl` command line."""

from __future__ import annotations

import argparse
import sys
import time

import torch

from hexrl.envs import EPISODE_STEPS, make_env


def _random_gaits(num: int, seed: int) -> torch.Tensor:
    """`[num, 333, 18]` random periodic open-loop actions: one sine per joint, 1 s period."""
    g = torch.Generator().manual_seed(seed)
    t = torch.arange(EPISODE_STEPS) * 0.015
    amplitude, phase = torch.rand(num, 1, 18, generator=g), torch.rand(num, 1, 18, generator=g)
    offset = torch.rand(num, 1, 18, generator=g) * 0.6 - 0.3
    return offset + amplitude * torch.sin(2 * torch.pi * (t[None, :, None] + phase))


def demo(args: argparse.Namespace) -> int:
    """Runs a batch of episodes and prints each one's distance and descriptor."""
    env = make_env("hexapod", controller=args.controller, num_envs=args.num_envs, seed=args.seed)
    start = time.perf_counter()
    if args.controller == "open_loop":
        out = env.run_open_loop(_random_gaits(args.num_envs, args.seed))
        distance, descriptor = out["distance"], out["descriptor"]
        how = "random periodic gaits, open-loop fast path"
    else:
        g = torch.Generator().manual_seed(args.seed)

        def policy(td):  # uniform random actions from a seeded generator
            return td.set("action", torch.rand(args.num_envs, 18, generator=g) * 2 - 1)

        td = env.rollout(EPISODE_STEPS, policy, break_when_any_done=False)
        distance, descriptor = td["next", "distance"][:, -1, 0], td["next", "descriptor"][:, -1]
        how = "uniform random actions, HexapodEnv.rollout"
    seconds = time.perf_counter() - start
    print(f"{args.num_envs} episodes of {EPISODE_STEPS} steps ({args.controller}, {how})")
    print(f"{'env':>4} {'distance (m)':>13}   descriptor: contact fraction of legs 0-5")
    for i, (d, c) in enumerate(zip(distance.tolist(), descriptor.tolist(), strict=True)):
        print(f"{i:>4} {d:>13.3f}   " + " ".join(f"{x:.2f}" for x in c))
    best = int(distance.argmax())
    frames = args.num_envs * EPISODE_STEPS
    print(
        f"best: env {best}, {float(distance[best]):.3f} m; "
        f"{frames} frames in {seconds:.2f} s ({frames / seconds:,.0f} frames/s)"
    )
    env.close()
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hexrl", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)
    p = commands.add_parser("demo", help="build the hexapod env, run episodes, print results")
    p.add_argument("--controller", choices=["open_loop", "closed_loop"], default="open_loop")
    p.add_argument("--num-envs", type=int, default=16, help="episodes to run (default 16)")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(run=demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `hexrl` command; returns the exit code."""
    args = _parser().parse_args(argv)
    # The physics threads take every core; torch's own threads would spin against them.
    torch.set_num_threads(1)
    if getattr(args, "num_envs", 1) < 1:
        print(f"hexrl: error: --num-envs must be >= 1, got {args.num_envs}", file=sys.stderr)
        return 2
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
