"""`hexrl compare`: the study's statistics between groups of run directories, no spec needed.

Runs are grouped by algorithm (from each run's `config.yaml`), or by `NAME=GLOB` patterns;
each group's value is its paper metric (MAP-Elites and random search: `train/best_distance`;
PPO: `train/distance_mean`, `train/return_mean` on a Gymnasium env) unless `metric` names one.
"""

from __future__ import annotations

import fnmatch
from itertools import combinations
from pathlib import Path
from typing import Any

import yaml

from hexrl.builders import headline_metric
from hexrl.config import config_from_dict
from hexrl.study.plan import Run
from hexrl.study.results import RunRecord, read_run
from hexrl.study.stats import compare, summary


def _record(run_dir: Path, group: str, metric: str | None) -> RunRecord:
    path = run_dir / "config.yaml"
    if not path.is_file():
        raise ValueError(f"{run_dir} is not a run directory: it has no config.yaml")
    config = yaml.safe_load(path.read_text())
    name = metric or headline_metric(config_from_dict(config, source=str(path)))
    run = Run(
        "",
        config["algorithm"]["name"],
        group,
        {},
        [],
        int(config["seed"]),
        int(config["total_frames"]),
        1,
        run_dir=str(run_dir),
    )
    record = read_run(run_dir, run, {name})
    if name not in record.series:
        raise ValueError(f"{run_dir} logged no {name!r} (metrics.jsonl)")
    record.metric = name
    return record


def compare_runs(
    run_dirs: list[str], *, groups: list[str] = (), at: int | None = None, metric: str | None = None
) -> dict[str, Any]:
    """The groups' summaries and pairwise tests at frame `at` (default: the last frame every
    run reached).

    Raises:
        ValueError: a path is not a run, a `groups` entry is not NAME=GLOB, a run matches no
            group, fewer than two groups, or the runs share no frame.
    """
    patterns = []
    for g in groups:
        name, sep, pattern = g.partition("=")
        if not sep or not name or not pattern:
            raise ValueError(f"--group {g!r} must look like NAME=GLOB, e.g. me='runs/me/*'")
        patterns.append((name, pattern))
    records: dict[str, list[RunRecord]] = {}
    for d in run_dirs:
        path = Path(d)
        group = None
        for name, pattern in patterns:
            if fnmatch.fnmatch(str(path), pattern) or fnmatch.fnmatch(str(path.resolve()), pattern):
                group = name
                break
        if patterns and group is None:
            raise ValueError(f"{d} matches no --group pattern ({[p for _, p in patterns]})")
        record = _record(path, group or "", metric)
        records.setdefault(group or record.run.algorithm, []).append(record)
    if len(records) < 2:
        raise ValueError(f"compare needs runs of two groups at least, got {list(records)}")
    first = max(int(r.series[r.metric][0][0]) for rs in records.values() for r in rs)
    last = min(int(r.series[r.metric][0][-1]) for rs in records.values() for r in rs)
    if at is None:
        at = last
    if at > last:
        early = min(
            (r for rs in records.values() for r in rs), key=lambda r: int(r.series[r.metric][0][-1])
        )
        raise ValueError(
            f"--at {at:,} is past the end of {early.run.run_dir}, which logs {early.metric} up "
            f"to {last:,} frames; the runs share frames up to {last:,}"
        )
    if at < first:
        late = max(
            (r for rs in records.values() for r in rs), key=lambda r: int(r.series[r.metric][0][0])
        )
        raise ValueError(
            f"the runs have no common frames at {at:,}: {late.run.run_dir} logs its first "
            f"{late.metric} at {int(late.series[late.metric][0][0]):,} frames"
            + (f", and another run ends at {last:,}" if at == last else "")
        )
    out: dict[str, Any] = {"frames": at, "groups": {}, "tests": []}
    values = {}
    for name, rs in records.items():
        rs.sort(key=lambda r: r.run.seed)
        values[name] = [r.value_at(r.metric, at) for r in rs]
        out["groups"][name] = {"metric": sorted({r.metric for r in rs}), **summary(values[name])}
    for a, b in combinations(records, 2):
        out["tests"].append({"a": a, "b": b, **compare(values[a], values[b])})
    return out


def format_comparison(result: dict[str, Any]) -> str:
    """The comparison as a plain-text table."""
    lines = [
        f"at {result['frames']:,} frames",
        f"{'group':<16} {'metric':<22} {'n':>3} {'median':>9} {'q1':>9} {'q3':>9}",
    ]
    for name, g in result["groups"].items():
        lines.append(
            f"{name:<16} {','.join(g['metric']):<22} {g['n']:>3} {g['median']:>9.3f} "
            f"{g['q1']:>9.3f} {g['q3']:>9.3f}"
        )
    for t in result["tests"]:
        w, u, d = t["wilcoxon"], t["mann_whitney"], t["median_difference"]
        lines.append(
            f"{t['a']} vs {t['b']}: Wilcoxon n={w['n']} W={w['statistic']:.1f} p={w['p']:.3g} "
            f"(smallest {w['min_p']:.2g}) r={w['rank_biserial']:.2f}; Mann-Whitney "
            f"U={u['u']:.1f} p={u['p']:.3g} (smallest {u['min_p']:.2g}) A={u['a12']:.2f}; "
            f"median difference {d['value']:.3f} [{d['ci_low']:.3f}, {d['ci_high']:.3f}]"
        )
    return "\n".join(lines)
