"""Frames/s of a random-search run, against pure evaluation and the raw physics, in one process.

Per controller, each round times the same G generations of P = 200 random policies three ways:

(a) raw: the physics alone, `backend.run_episodes` on the joint targets those policies
    produce (recorded beforehand), all cores: the limit;
(e) pure evaluation: `hexrl.algorithms.evaluate` of the G populations, no trainer, no hooks;
(l) the trainer's loop alone: `Trainer(RandomSearch(...))` with no hooks;
(h) the same as (t) without the evaluation hook;
(t) the trainer as `hexrl train` runs it: `build_trainer` from the shipped config with every
    hook on (TensorBoard, metrics file, progress bar, evaluation and a checkpoint every 2
    generations, more often than the config's), timed from `train()` to its return.

After one untimed warm-up of each, rounds interleave a, e, l, h, t so a slow spell of the shared
machine hits all alike; ratios are per round, then the median. The trainer's overhead over pure
evaluation is 1 - t/e; the evaluation hook's episodes are part of it (they are not charged as
frames).

    python benchmarks/trainer_overhead.py [--generations 3] [--rounds 3]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import torch

from hexrl.algorithms import evaluate
from hexrl.builders import build_algorithm, build_env, build_trainer
from hexrl.config import load_config
from hexrl.envs import EPISODE_STEPS, action_to_control
from hexrl.envs.task import clock
from hexrl.trainer import Trainer

CONFIGS = Path(__file__).parents[1] / "configs" / "random_search"


def populations(search, generations: int) -> list[torch.Tensor]:
    """The `[P, n]` parameters the search samples with seed 0, drawn the way it draws them."""
    g = torch.Generator().manual_seed(0)
    shape = (search.population_size, search.mlp.num_params)
    return [
        (2 * torch.rand(shape, generator=g) - 1) * search.param_range for _ in range(generations)
    ]


def recorded_targets(env, mlp, params: torch.Tensor) -> torch.Tensor:
    """`[P, T, 18]` float64 joint targets of P policies' episodes (closed loop: as stepped)."""
    if env.controller == "open_loop":
        t = clock(torch.arange(EPISODE_STEPS))
        return action_to_control(mlp(params, t.expand(len(params), *t.shape)))
    env.set_seed(0)
    td = env.reset()
    targets = []
    for _ in range(EPISODE_STEPS):
        action = mlp(params, td["observation"][:, None, :])[:, 0]
        targets.append(action_to_control(action))
        td = env.step(td.set("action", action))["next"]
    return torch.stack(targets, 1)


def measure(controller: str, generations: int, rounds: int) -> dict[str, list[float]]:
    every = 2 * 200 * EPISODE_STEPS
    overrides = [
        f"total_frames={generations * 200 * EPISODE_STEPS}",
        f"checkpoint.every={every}",
        f"evaluation.every={every}",
    ]
    config = load_config(CONFIGS / f"{controller}.yaml", overrides)
    env = build_env(config.env, seed=0)
    search = build_algorithm(config)
    search.env.close()
    params = populations(search, generations)
    targets = [recorded_targets(env, search.mlp, p) for p in params]
    zeros = torch.zeros(len(params[0]), 18, dtype=torch.float64)
    runs = []
    with tempfile.TemporaryDirectory() as tmp:

        def raw():
            for target in targets:
                env.backend.run_episodes(target, zeros, zeros)

        def pure():
            for p in params:
                evaluate(env, search.mlp, p)

        def trainer(*extra):
            runs.append(f"{tmp}/run{len(runs)}")
            run_config = load_config(
                CONFIGS / f"{controller}.yaml", [*overrides, *extra, f"run_dir={runs[-1]}"]
            )
            t = build_trainer(run_config)
            start = time.perf_counter()
            t.train()
            seconds = time.perf_counter() - start
            t.algorithm.env.close()
            return seconds

        def loop():
            t = Trainer(build_algorithm(config), config.total_frames, seed=0)
            start = time.perf_counter()
            t.train()
            seconds = time.perf_counter() - start
            t.algorithm.env.close()
            return seconds

        def timed(fn):
            start = time.perf_counter()
            fn()
            return time.perf_counter() - start

        frames = generations * 200 * EPISODE_STEPS
        fns = {
            "a": lambda: timed(raw),
            "e": lambda: timed(pure),
            "l": loop,
            "h": lambda: trainer("evaluation.every=null"),
            "t": trainer,
        }
        for fn in fns.values():
            fn()
        rates = {name: [] for name in fns}
        for _ in range(rounds):
            for name, fn in fns.items():
                rates[name].append(frames / fn())
    env.close()
    return rates


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=3, help="per timed run (default 3)")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(1)  # as `hexrl` does: the physics threads take the cores
    print(
        f"{args.generations} generations of 200 policies ({args.generations * 66600:,} "
        f"frames) per timed run, {args.rounds} rounds; frames/s, median over rounds"
    )
    print(
        f"{'controller':<12}{'a raw':>9}{'e eval':>9}{'l loop':>9}{'h hooks':>9}{'t train':>9}"
        f"{'e/a':>7}{'l/e':>7}{'h/e':>7}{'t/a':>7}{'t/e':>7}{'overhead':>10}"
    )
    for controller in ("open_loop", "closed_loop"):
        r = measure(controller, args.generations, args.rounds)
        ratio = {
            k: [x / y for x, y in zip(r[k[0]], r[k[2]], strict=True)]
            for k in ("e/a", "l/e", "h/e", "t/a", "t/e")
        }
        med = {k: statistics.median(v) for k, v in {**r, **ratio}.items()}
        print(
            f"{controller:<12}"
            + "".join(f"{med[k]:>9,.0f}" for k in "aelht")
            + "".join(f"{med[k]:>7.3f}" for k in ("e/a", "l/e", "h/e", "t/a", "t/e"))
            + f"{1 - med['t/e']:>10.1%}"
        )
        for k in ("h/e", "t/e"):
            print(f"{'':<12}per-round {k}: " + ", ".join(f"{x:.3f}" for x in ratio[k]))


if __name__ == "__main__":
    main()
