"""MAP-Elites speed: evaluations/s against the raw physics, and archive insertion against pyribs.

(1) Per controller, after a warm-up, each round times one generation of B = 200 offspring:
    (a) the raw physics, `backend.run_episodes` on the joint targets those exact offspring
    produce (computed beforehand from the same archive and generator state), and (m)
    `MAPElites.step()` with the default collector: select, mutate, evaluate, insert. Targets:
    m/a >= 0.9 open loop, >= 0.8 closed loop. Open loop, (o/a) is the step's time outside the
    physics call (`backend.run_episodes`, timed inside the step) over (a): the step's own cost,
    which two versions of hexrl compare on more steadily than m/a when the machine is shared
    (m/a moves with the physics' time from call to call; o/a does not). Closed loop (a)
    replays the recorded targets from the noise-free pose, and the same offspring are also
    evaluated alone by each way of collecting them (`Evaluator` with "auto", "task",
    "Collector", "rollout" and "MultiSyncCollector" over 2 worker processes, which start
    before the first round; `--collectors` picks some), each on its own env. Every ratio to
    (a) divides by the mean of the raw physics timed just before and just after the
    contender: on a shared machine the speed drifts within a round.
(2) The median time to insert a batch of 200 into a 15,625-cell (5 bins, 6-D) archive, hexrl's
    `GridArchive.insert` next to pyribs' `GridArchive.add` on the same batches
    (`pip install ribs`, a benchmark-only extra: `pip install -e ".[bench]"`).

    python benchmarks/map_elites.py [--rounds 5] [--controllers open_loop closed_loop]
        [--samples N]   (N episodes per offspring; the rates count episodes)
        [--collectors [auto task Collector rollout MultiSyncCollector]]
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
from trainer_overhead import recorded_targets  # a sibling script: benchmarks/ is on sys.path

from hexrl.algorithms import GridArchive, MAPElites
from hexrl.algorithms.evaluation import COLLECTORS, Evaluator
from hexrl.envs import HexapodEnv


def evaluations(
    controller: str, rounds: int, samples: int = 1, collectors: tuple[str, ...] = COLLECTORS
) -> dict[str, list[float]]:
    env = HexapodEnv(controller=controller, num_envs=200, seed=0)
    replay = HexapodEnv(controller=controller, num_envs=200 * samples, seed=0)
    hidden = [4, 4] if controller == "open_loop" else [4, 5]
    rate = 0.0891977 if controller == "open_loop" else 0.188637
    sampling = {"samples": samples} if samples > 1 else {}  # (so it runs on older hexrl too)
    me = MAPElites(env, hidden=hidden, batch_size=200, mutation_rate=rate, seed=0, **sampling)
    me.step(), me.step()  # the random start and a first generation, untimed
    zeros = torch.zeros(200 * samples, 18, dtype=torch.float64)
    episodes = 200 * samples
    rates = {"a": [], "m": [], "o": [], "m/a": []}
    physics = env.backend.run_episodes
    inside = [0.0]

    def timed_physics(*args):
        start = time.perf_counter()
        try:
            return physics(*args)
        finally:
            inside[0] += time.perf_counter() - start

    env.backend.run_episodes = timed_physics  # the instance's attribute: this env only
    evaluators = {}
    if controller == "closed_loop":
        for name in collectors:
            other = HexapodEnv(controller=controller, num_envs=200, seed=0)
            evaluators[name] = Evaluator(other, me.mlp, collector=name, workers=2)
            evaluators[name](me._to_params(torch.rand(200, me.mlp.num_params)))  # warm-up
            rates[name], rates[f"{name}/a"] = [], []

    def raw_rate() -> float:
        start = time.perf_counter()
        physics(targets, zeros, zeros)
        return episodes / (time.perf_counter() - start)

    for _ in range(rounds):
        state = me.state_dict()
        params = me._to_params(me._offspring())  # what the next step() will evaluate
        me.load_state_dict(state)
        targets = recorded_targets(replay, me.mlp, params.repeat_interleave(samples, 0))
        before = raw_rate()
        rates["a"].append(before)
        inside[0] = 0.0
        start = time.perf_counter()
        me.step()
        step = time.perf_counter() - start
        rates["m"].append(episodes / step)
        rates["o"].append((step - inside[0]) * before / episodes)
        # Each contender against the mean of the raw physics timed just before and just
        # after it: on a shared machine the speed drifts within a round.
        after = raw_rate()
        rates["m/a"].append(episodes / step / ((before + after) / 2))
        for name, evaluator in evaluators.items():
            before = after
            start = time.perf_counter()
            evaluator(params)
            rates[name].append(200 / (time.perf_counter() - start))
            after = raw_rate()
            rates[f"{name}/a"].append(rates[name][-1] / ((before + after) / 2))
    for evaluator in evaluators.values():
        evaluator.close()
        evaluator.env.close()
    env.close(), replay.close()
    return rates


def insertion(num_batches: int = 300) -> tuple[float, float | None]:
    """Median milliseconds per 200-individual insertion: hexrl's, pyribs' (None if absent)."""
    n, g = 209, torch.Generator().manual_seed(0)
    batches = [
        (
            torch.rand(200, n, generator=g),
            torch.randn(200, generator=g),
            torch.rand(200, 6, generator=g),
        )
        for _ in range(num_batches)
    ]
    archive = GridArchive(num_params=n, bins=5)
    mine = []
    for params, fitness, descriptor in batches:
        start = time.perf_counter()
        archive.insert(params, fitness, descriptor)
        mine.append(time.perf_counter() - start)
    try:
        from ribs.archives import GridArchive as RibsArchive
    except ImportError:
        return statistics.median(mine) * 1e3, None
    ribs = RibsArchive(solution_dim=n, dims=[5] * 6, ranges=[(0.0, 1.0)] * 6)
    theirs = []
    for params, fitness, descriptor in batches:
        p, f, d = params.numpy(), fitness.numpy(), descriptor.numpy()
        start = time.perf_counter()
        ribs.add(p, f, d)
        theirs.append(time.perf_counter() - start)
    return statistics.median(mine) * 1e3, statistics.median(theirs) * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument(
        "--samples", type=int, default=1, help="MAP-Elites' samples per offspring (default 1)"
    )
    parser.add_argument(
        "--controllers",
        nargs="+",
        default=["open_loop", "closed_loop"],
        choices=["open_loop", "closed_loop"],
        help="which to time (default both)",
    )
    parser.add_argument(
        "--collectors",
        nargs="*",
        default=list(COLLECTORS),
        choices=COLLECTORS,
        help="closed loop: the ways of collecting timed alone (default all; none: the step only)",
    )
    args = parser.parse_args()
    torch.set_num_threads(1)  # as `hexrl` does: the physics threads take the cores
    print(f"(1) evaluations/s, one generation of 200 per round, median of {args.rounds} rounds")
    print(f"{'controller':<12}{'a raw':>9}{'m step':>9}{'m/a':>7}{'o/a':>7}   per-round m/a")
    for controller in args.controllers:
        r = evaluations(controller, args.rounds, args.samples, tuple(args.collectors))
        ratio = r["m/a"]
        # Closed loop the step steps the physics rather than calling run_episodes: no o/a.
        outside = f"{statistics.median(r['o']):>7.3f}" if controller == "open_loop" else "      -"
        print(
            f"{controller:<12}{statistics.median(r['a']):>9,.0f}{statistics.median(r['m']):>9,.0f}"
            f"{statistics.median(ratio):>7.3f}{outside}   " + ", ".join(f"{x:.3f}" for x in ratio)
        )
        for name in COLLECTORS:
            if name in r:
                alone = r[f"{name}/a"]
                print(
                    f"  evaluation alone, {name:<19} {statistics.median(r[name]):>6,.0f} "
                    f"evaluations/s, /a {statistics.median(alone):.3f}   "
                    + ", ".join(f"{x:.3f}" for x in alone)
                )
    mine, theirs = insertion()
    print("(2) median ms to insert 200 into 15,625 cells (300 batches, n = 209)")
    print(f"hexrl GridArchive.insert {mine:.3f} ms; ", end="")
    if theirs is None:
        print("pyribs not installed (pip install ribs)")
    else:
        print(f"pyribs GridArchive.add {theirs:.3f} ms; ratio pyribs/hexrl {theirs / mine:.2f}")


if __name__ == "__main__":
    main()
