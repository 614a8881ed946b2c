"""`hexrl study --dry-run`: the plan's runs and frames, and the hours they take at the speed
each algorithm's base config is measured to run at here."""

from __future__ import annotations

import time
from pathlib import Path

from hexrl.study.plan import planned_frames
from hexrl.study.spec import StudySpec

PROBE_SECONDS = 3.0


def measure_speed(spec: StudySpec, algorithm: str, threads: int) -> float:
    """Frames/s of an algorithm's base config (with the budget's overrides) on `threads`
    physics threads: one step to warm up (buffers, the random start), then whole steps until
    `PROBE_SECONDS` have passed. Early steps: later ones may run slower or faster as the
    gaits change their contacts."""
    import torch

    from hexrl.builders import build_algorithm
    from hexrl.config import load_config

    overrides = [*spec.chosen.overrides.get(algorithm, []), "evaluation.every=null"]
    config = load_config(spec.base_config(algorithm), overrides)
    if config.env.backend == "mujoco":
        config.env.num_threads = threads
    torch.set_num_threads(1)
    algo = build_algorithm(config)
    algo.set_seed(spec.seed)
    algo.step()
    warm = algo.frames
    start = time.perf_counter()
    while time.perf_counter() - start < PROBE_SECONDS:
        algo.step()
    seconds = time.perf_counter() - start
    algo.env.close(raise_if_closed=False)
    return (algo.frames - warm) / seconds


def format_plan(spec: StudySpec, *, cores: int | None = None) -> str:
    """The plan as text: per phase and algorithm, runs, frames and hours."""
    from hexrl.envs.mujoco_backend import available_cores

    budget = spec.chosen
    cores = cores or available_cores()
    parallel = max(1, cores // budget.threads_per_run)
    counts = planned_frames(spec)
    speed = {name: measure_speed(spec, name, budget.threads_per_run) for name in spec.algorithms}
    width = max(14, *(len(name) for name in spec.algorithms))
    lines = [
        f"study {spec.name!r}, budget {spec.budget!r} ({Path(spec.source).name}), "
        f"seed {spec.seed}, into {spec.resolved_dir()}",
        f"{parallel} runs at once ({cores} cores, {budget.threads_per_run} thread(s) per "
        "run); speeds: each base config's first steps, measured now",
        f"{'phase':<8} {'algorithm':<{width}} {'runs':>6} {'frames':>17} {'frames/s':>9} "
        f"{'run-hours':>10}",
    ]
    total_runs = total_frames = 0
    run_hours = 0.0
    for phase in ("search", "final"):
        for name in spec.algorithms:
            runs, frames = counts[phase][name], counts[f"{phase}_frames"][name]
            if not runs:
                continue
            hours = frames / speed[name] / 3600
            total_runs, total_frames, run_hours = (
                total_runs + runs,
                total_frames + frames,
                run_hours + hours,
            )
            lines.append(
                f"{phase:<8} {name:<{width}} {runs:>6,} {frames:>17,} {speed[name]:>9,.0f} "
                f"{hours:>10,.2f}"
            )
    if budget.reevaluation is not None:
        lines.append(
            f"(not counted: each run's re-evaluation from {budget.reevaluation} starts, "
            f"{budget.reevaluation} episodes per elite of an archive)"
        )
    if budget.search is not None and budget.final.select == "best":
        lines.append(
            f"(final: the search's best {budget.final.top} config(s) per algorithm, "
            f"{budget.final.replications} seeds each)"
        )
    lines.append(
        f"total: {total_runs:,} runs, {total_frames:,} frames, {run_hours:,.2f} run-hours: "
        f"about {run_hours / parallel:,.2f} hours on {cores} cores"
    )
    return "\n".join(lines)
