"""What a study's runs logged, read back from their run directories.

The value of a run at frame F is its last logged value at or before F (NaN before its first).
`results.csv` holds every run's logged values in long form, one row per (run, frames,
metric), so the analysis can be redone with pandas or R.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hexrl.checkpoint import write_atomic
from hexrl.study.plan import BASE, Plan, Run, format_value
from hexrl.study.spec import StudySpec

ARCHIVE_METRICS = (
    "archive/num_elites",
    "archive/mean_fitness",
    "archive/qd_score",
    "corrected/num_elites",
    "corrected/mean_fitness",
    "corrected/qd_score",
    "corrected/qd_score_loss",
    "corrected/frames",
)
"""Archive metrics copied into `results.csv` where a run logs them (`tracked_metrics`)."""
COLUMNS = ("phase", "algorithm", "config_id", "overrides", "seed", "frames", "metric", "value")


@dataclass
class RunRecord:
    """One run's logged series: `series[metric] = (frames [K] int64, values [K] float64)`."""

    run: Run
    series: dict[str, tuple[np.ndarray, np.ndarray]]
    elites: list[tuple[int, np.ndarray]] = field(default_factory=list)
    """`(frames, fitnesses descending)` records of `elites.jsonl`."""
    result: dict | None = None
    """`result.json`: frames, train_seconds, frames_per_second; None if unfinished."""
    metric: str = ""
    """The metric a comparison reads from this run (`hexrl compare`)."""

    def value_at(self, metric: str, frames: int) -> float:
        """The last value of `metric` logged at or before `frames`; NaN if none."""
        if metric not in self.series:
            return math.nan
        at, values = self.series[metric]
        i = int(np.searchsorted(at, frames, side="right"))
        return float(values[i - 1]) if i else math.nan

    def first(self, metric: str) -> tuple[int, float]:
        at, values = self.series.get(metric, (np.zeros(0), np.zeros(0)))
        return (int(at[0]), float(values[0])) if len(at) else (0, math.nan)

    def elites_at(self, frames: int) -> np.ndarray | None:
        """The elite fitnesses recorded last at or before `frames`; None before the first."""
        best = None
        for at, fitness in self.elites:
            if at <= frames:
                best = fitness
        return best

    @property
    def last_frames(self) -> int:
        return max((int(at[-1]) for at, _ in self.series.values() if len(at)), default=0)


def read_jsonl(path: Path) -> list[dict]:
    """The complete lines of a JSON-lines file (a half-written last line is skipped)."""
    if not path.exists():
        return []
    out = []
    for line in path.read_text().splitlines(keepends=True):
        if line.endswith("\n"):
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                continue
    return out


def read_run(run_dir: Path, run: Run, metrics: set[str]) -> RunRecord:
    """The series of `metrics` a run directory logged."""
    columns: dict[str, tuple[list[int], list[float]]] = {}
    for record in read_jsonl(run_dir / "metrics.jsonl"):
        for name in metrics:
            value = record.get(name)
            if value is not None:
                at, values = columns.setdefault(name, ([], []))
                at.append(int(record["frames"]))
                values.append(float(value))
    series = {k: (np.asarray(a, dtype=np.int64), np.asarray(v)) for k, (a, v) in columns.items()}
    elites = [
        (int(r["frames"]), np.asarray(r["fitness"], dtype=np.float64))
        for r in read_jsonl(run_dir / "elites.jsonl")
    ]
    result_path = run_dir / "result.json"
    result = json.loads(result_path.read_text()) if result_path.exists() else None
    return RunRecord(run, series, elites, result)


def tracked_metrics(spec: StudySpec) -> set[str]:
    """The metrics copied into `results.csv` where a run logs them: each algorithm's own,
    its env's fitness as every algorithm logs it (best, training mean, evaluated) and the
    archive's."""
    names = set(ARCHIVE_METRICS)
    for name, entry in spec.algorithms.items():
        fitness, _ = spec.fitness(name)
        names |= {f"train/best_{fitness}", f"train/{fitness}_mean", f"eval/{fitness}"}
        names.add(entry.metrics.paper)
        for tag in (entry.metrics.evaluated, entry.metrics.corrected):
            if tag:
                names.add(tag)
    return names


def read_study(spec: StudySpec, study_dir: Path, plan: Plan) -> list[RunRecord]:
    """Every planned run's record, in plan order."""
    names = tracked_metrics(spec)
    return [read_run(study_dir / run.run_dir, run, names) for run in plan.runs]


def select_configs(spec: StudySpec, study_dir: Path, plan: Plan) -> dict[str, list[str]]:
    """The final phase's config ids per algorithm: the base config (`select: base`), or the
    search's `top` configs by the median of the paper's metric at the search's horizon (ties
    broken by config id)."""
    final = spec.chosen.final
    if final.select == "base":
        return {name: [BASE] for name in spec.algorithms}
    records = read_study(spec, study_dir, Plan(plan.phase("search")))
    horizon = spec.chosen.search.frames
    selected = {}
    for name, entry in spec.algorithms.items():
        medians: dict[str, list[float]] = {}
        for r in records:
            if r.run.algorithm == name:
                medians.setdefault(r.run.config_id, []).append(
                    r.value_at(entry.metrics.paper, horizon)
                )
        ranked = sorted(medians, key=lambda c: (-_nanmedian(medians[c]), c))
        selected[name] = ranked[: final.top]
    return selected


def _nanmedian(values: list[float]) -> float:
    finite = [v for v in values if not math.isnan(v)]
    return float(np.median(finite)) if finite else -math.inf


def param_text(run: Run) -> str:
    """The sampled values as `key=value` pairs separated by spaces ("" for a base config)."""
    return " ".join(f"{k}={format_value(v)}" for k, v in run.params.items())


def write_results_csv(path: Path, records: list[RunRecord]) -> None:
    """`results.csv`: every logged value of every run, and each finished run's
    `run/train_seconds`, `run/frames_per_second` and (final phase) `run/final_up` (its final
    policy's torso up axis, `hexrl.study.poses`) at its last frame."""
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(COLUMNS)
    for r in records:
        head = [r.run.phase, r.run.algorithm, r.run.config_id, param_text(r.run), r.run.seed]
        for metric in sorted(r.series):
            at, values = r.series[metric]
            for f, v in zip(at.tolist(), values.tolist(), strict=True):
                writer.writerow([*head, f, metric, repr(v)])
        if r.result is not None:
            for metric in ("train_seconds", "frames_per_second", "final_up"):
                if metric not in r.result:  # final_up: final-phase runs, once reported
                    continue
                writer.writerow(
                    [
                        *head,
                        r.result["frames"],
                        f"run/{metric}",
                        repr(math.nan if r.result[metric] is None else float(r.result[metric])),
                    ]
                )
    write_atomic(path, lambda f: f.write(buffer.getvalue().encode()))
