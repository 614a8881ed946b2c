"""A study's statistics, with `scipy.stats`: medians and IQRs over replications on a common
frame grid, tests between algorithms at equal frames, and MAP-Elites' elites above another
algorithm's median.

Tests: the Wilcoxon signed-rank test the paper reports (replication i of one algorithm paired
with replication i of the other, by seed order) and the Mann-Whitney U test (the right one for
independent runs; exact where there are no ties), each with n, the statistic, the p-value, the
smallest p that n allows and an effect size (matched-pairs rank-biserial; Vargha-Delaney A),
a bootstrap confidence interval of the difference of medians, and spread tests (Brown-Forsythe,
Fligner-Killeen).

Beside the paper's medians and IQRs, what rliable (Agarwal et al., NeurIPS 2021) recommends,
with scipy: the interquartile mean with a 95% bootstrap CI, the probability of improvement
P(a > b) with its CI, and performance profiles (the fraction of runs above each distance). A
study is one task, so rliable's stratified bootstrap (resampling runs within each task) is the
plain bootstrap over runs here.
"""

from __future__ import annotations

import math
from itertools import combinations
from typing import Any

import numpy as np
from scipy import stats as st

from hexrl.study.results import RunRecord
from hexrl.study.spec import StudySpec

VIEWS = ("paper", "evaluated", "corrected")
BOOTSTRAP_RESAMPLES = 9999
PROFILE_POINTS = 41
"""Distances at which a performance profile is evaluated, evenly over the runs' range."""


def frame_grid(every: int, horizon: int) -> list[int]:
    """Multiples of `every` below `horizon`, then `horizon`."""
    return [*range(every, horizon, every), horizon]


def summary(values: list[float]) -> dict[str, Any]:
    """Median, quartiles and n of the finite values (NaN and n 0 when none)."""
    finite = np.asarray([v for v in values if math.isfinite(v)], dtype=np.float64)
    if not len(finite):
        return {"median": math.nan, "q1": math.nan, "q3": math.nan, "n": 0}
    q1, median, q3 = np.percentile(finite, [25, 50, 75])
    return {"median": float(median), "q1": float(q1), "q3": float(q3), "n": len(finite)}


def wilcoxon(a: list[float], b: list[float]) -> dict[str, Any]:
    """The signed-rank test of pairs (a[i], b[i]) with both finite, two-sided."""
    pairs = [(x, y) for x, y in zip(a, b, strict=False) if math.isfinite(x) and math.isfinite(y)]
    n = len(pairs)
    d = np.asarray([x - y for x, y in pairs])
    nonzero = d[d != 0]
    out: dict[str, Any] = {
        "n": n,
        "n_nonzero": len(nonzero),
        "statistic": math.nan,
        "p": math.nan,
        # scipy drops tied pairs: the smallest p is that of the untied ones, all one way.
        "min_p": min(1.0, 2.0 ** (1 - len(nonzero))) if len(nonzero) else 1.0,
        "rank_biserial": math.nan,
    }
    if n == 0:
        out["min_p"] = math.nan
        return out
    if len(nonzero) == 0:  # every pair tied: no evidence of a difference
        out.update(statistic=0.0, p=1.0, rank_biserial=0.0)
        return out
    result = st.wilcoxon([x for x, _ in pairs], [y for _, y in pairs])
    ranks = st.rankdata(np.abs(nonzero))
    r = (ranks[nonzero > 0].sum() - ranks[nonzero < 0].sum()) / ranks.sum()
    out.update(statistic=float(result.statistic), p=float(result.pvalue), rank_biserial=float(r))
    return out


def mann_whitney(a: list[float], b: list[float]) -> dict[str, Any]:
    """The U test of the finite values of a against b, two-sided; `a12` is P(a > b) + ½P(a = b)."""
    x = [v for v in a if math.isfinite(v)]
    y = [v for v in b if math.isfinite(v)]
    out: dict[str, Any] = {
        "n_a": len(x),
        "n_b": len(y),
        "u": math.nan,
        "p": math.nan,
        "method": None,
        "min_p": math.nan,
        "a12": math.nan,
    }
    if not x or not y:
        return out
    # Exact without ties (scipy's "auto" switches to the normal approximation above n = 8,
    # whose floor for 10 and 10 runs is 1.8e-4 where the exact minimum is 1.1e-5).
    method = "exact" if len(set(x) | set(y)) == len(x) + len(y) else "asymptotic"
    result = st.mannwhitneyu(x, y, alternative="two-sided", method=method)
    separated = range(len(x)), range(len(x), len(x) + len(y))
    out.update(
        u=float(result.statistic),
        p=float(result.pvalue),
        method=method,
        # the p of completely separated samples of these sizes, by the same method
        min_p=float(st.mannwhitneyu(*separated, alternative="two-sided", method=method).pvalue),
        a12=float(result.statistic) / (len(x) * len(y)),
    )
    return out


def median_difference(
    a: list[float], b: list[float], *, seed: int = 0, confidence: float = 0.95
) -> dict[str, Any]:
    """median(a) - median(b) with a percentile bootstrap interval (seeded: reproducible)."""
    x = np.asarray([v for v in a if math.isfinite(v)])
    y = np.asarray([v for v in b if math.isfinite(v)])
    out = {"value": math.nan, "ci_low": math.nan, "ci_high": math.nan, "confidence": confidence}
    if not len(x) or not len(y):
        return out
    out["value"] = float(np.median(x) - np.median(y))
    if len(x) < 2 or len(y) < 2:
        return out

    def difference(p, q, axis):
        return np.median(p, axis=axis) - np.median(q, axis=axis)

    result = st.bootstrap(
        (x, y),
        difference,
        vectorized=True,
        paired=False,
        n_resamples=BOOTSTRAP_RESAMPLES,
        confidence_level=confidence,
        method="percentile",
        rng=np.random.default_rng(seed),
    )
    out.update(
        ci_low=float(result.confidence_interval.low), ci_high=float(result.confidence_interval.high)
    )
    return out


def spread(a: list[float], b: list[float]) -> dict[str, Any]:
    """The spreads of a and b: IQRs, and the Brown-Forsythe (`levene(center="median")`) and
    Fligner-Killeen tests of equal spread (NaN p with fewer than 3 values each)."""
    x, y = _finite(a), _finite(b)
    out = {"iqr_a": _iqr(x), "iqr_b": _iqr(y), "brown_forsythe_p": math.nan, "fligner_p": math.nan}
    if len(x) > 2 and len(y) > 2 and (np.ptp(x) > 0 or np.ptp(y) > 0):  # see claims.SPREAD_MIN
        out["brown_forsythe_p"] = float(st.levene(x, y, center="median").pvalue)
        out["fligner_p"] = float(st.fligner(x, y).pvalue)
    return out


def iqm(values: list[float], *, seed: int = 0, confidence: float = 0.95) -> dict[str, Any]:
    """The interquartile mean (the mean of the middle 50%, `trim_mean(x, 0.25)`) with a
    percentile bootstrap interval over the runs."""
    x = _finite(values)
    out = {"value": math.nan, "ci_low": math.nan, "ci_high": math.nan, "n": len(x)}
    if not len(x):
        return out
    out["value"] = float(st.trim_mean(x, 0.25))
    if len(x) > 1:
        result = st.bootstrap(
            (x,),
            lambda s, axis: st.trim_mean(s, 0.25, axis=axis),
            **_bootstrap_options(seed, confidence),
        )
        out.update(
            ci_low=float(result.confidence_interval.low),
            ci_high=float(result.confidence_interval.high),
        )
    return out


def improvement(a: list[float], b: list[float], *, seed: int = 0) -> dict[str, Any]:
    """rliable's probability of improvement P(a > b) + ½ P(a = b) over pairs of runs, with a
    percentile bootstrap interval (a and b resampled independently)."""
    x, y = _finite(a), _finite(b)
    out = {"value": math.nan, "ci_low": math.nan, "ci_high": math.nan}
    if not len(x) or not len(y):
        return out

    def probability(p, q, axis):
        p, q = np.moveaxis(p, axis, -1), np.moveaxis(q, axis, -1)
        wins = (p[..., :, None] > q[..., None, :]) + 0.5 * (p[..., :, None] == q[..., None, :])
        return wins.mean(axis=(-2, -1))

    out["value"] = float(probability(x, y, -1))
    if len(x) > 1 and len(y) > 1:
        result = st.bootstrap((x, y), probability, paired=False, **_bootstrap_options(seed))
        out.update(
            ci_low=float(result.confidence_interval.low),
            ci_high=float(result.confidence_interval.high),
        )
    return out


def profile(values: dict[str, list[float]], *, seed: int = 0) -> dict[str, Any]:
    """Performance profiles: for each algorithm, the fraction of its runs above each of
    `PROFILE_POINTS` distances spanning every run's value (`tau`), with a 95% bootstrap band."""
    finite = {name: _finite(v) for name, v in values.items()}
    pooled = np.concatenate([v for v in finite.values() if len(v)] or [np.zeros(1)])
    taus = np.linspace(pooled.min(), pooled.max(), PROFILE_POINTS)

    def above(s, axis):  # [..., n] runs -> [tau, ...]: scipy wants the statistic's axes first
        s = np.moveaxis(s, axis, -1)
        return np.moveaxis((s[..., :, None] > taus).mean(axis=-2), -1, 0)

    out: dict[str, Any] = {"tau": taus.tolist(), "algorithms": {}}
    for name, x in finite.items():
        if not len(x):
            continue
        fraction = above(x, -1)
        low, high = fraction, fraction
        if len(x) > 1 and np.ptp(x) > 0:
            ci = st.bootstrap((x,), above, **_bootstrap_options(seed)).confidence_interval
            low, high = ci.low, ci.high
        out["algorithms"][name] = {
            "fraction": fraction.tolist(),
            "ci_low": np.asarray(low).tolist(),
            "ci_high": np.asarray(high).tolist(),
            "n": len(x),
        }
    return out


def _bootstrap_options(seed: int, confidence: float = 0.95) -> dict[str, Any]:
    return {
        "vectorized": True,
        "n_resamples": BOOTSTRAP_RESAMPLES,
        "confidence_level": confidence,
        "method": "percentile",
        "rng": np.random.default_rng(seed),
    }


def _finite(values: list[float]) -> np.ndarray:
    return np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=np.float64)


def _iqr(x: np.ndarray) -> float:
    return float(np.subtract(*np.percentile(x, [75, 25]))) if len(x) else math.nan


def compare(a: list[float], b: list[float], *, seed: int = 0) -> dict[str, Any]:
    """Every test of a against b (values in replication order)."""
    return {
        "summary_a": summary(a),
        "summary_b": summary(b),
        "wilcoxon": wilcoxon(a, b),
        "mann_whitney": mann_whitney(a, b),
        "median_difference": median_difference(a, b, seed=seed),
        "spread": spread(a, b),
        "iqm_a": iqm(a, seed=seed),
        "iqm_b": iqm(b, seed=seed),
        "improvement": improvement(a, b, seed=seed),
    }


def _series(grid: list[int], values: list[list[float]]) -> dict[str, list]:
    """Median, quartiles and n across runs at each grid frame (`values[i]`: the runs' values
    at `grid[i]`)."""
    points = [summary(v) for v in values]
    return {"frames": grid, **{k: [p[k] for p in points] for k in ("median", "q1", "q3", "n")}}


def _metric(spec: StudySpec, algorithm: str, view: str) -> str | None:
    metrics = spec.algorithms[algorithm].metrics
    return {"paper": metrics.paper, "evaluated": metrics.evaluated}.get(view, metrics.corrected)


def _by_seed(records: list[RunRecord]) -> list[RunRecord]:
    return sorted(records, key=lambda r: r.run.seed)


def _best_config(spec: StudySpec, name: str, records: list[RunRecord], horizon: int) -> str:
    metric = _metric(spec, name, "paper")
    configs = sorted({r.run.config_id for r in records})

    def median(config: str) -> float:
        m = summary([r.value_at(metric, horizon) for r in records if r.run.config_id == config])
        return m["median"] if m["n"] else -math.inf

    return min(configs, key=lambda c: (-median(c), c))  # ties: the lowest id


def phase_stats(
    spec: StudySpec,
    records: list[RunRecord],
    horizon: int,
    selected: dict[str, list[str]] | None = None,
) -> dict[str, Any]:
    """Curves, horizon values, tests and elites above, for one phase's records. Each
    algorithm is represented by one config (the paper's "single best"): the first of
    `selected` (the search's best, so the final runs are not also the ones that chose it), or
    without a selection the best at the horizon."""
    grid = frame_grid(spec.chosen.log_every, horizon)
    algorithms: dict[str, Any] = {}
    chosen: dict[str, list[RunRecord]] = {}
    for name in spec.algorithms:
        mine = [r for r in records if r.run.algorithm == name]
        if not mine:
            continue
        ids = {r.run.config_id for r in mine}
        ranked = [c for c in (selected or {}).get(name, []) if c in ids]
        config = ranked[0] if ranked else _best_config(spec, name, mine, horizon)
        runs = _by_seed([r for r in mine if r.run.config_id == config])
        chosen[name] = runs
        entry: dict[str, Any] = {
            "config_id": config,
            "params": runs[0].run.params,
            "seeds": [r.run.seed for r in runs],
            "views": {},
            # the torso's up axis after one episode of each run's final policy (poses.py)
            "final_up": [(r.result or {}).get("final_up") for r in runs],
        }
        for view in VIEWS:
            metric = _metric(spec, name, view)
            if metric is None or not any(metric in r.series for r in runs):
                continue
            at_first = [r.first(metric) for r in runs]
            values = [[r.value_at(metric, f) for r in runs] for f in grid]
            entry["views"][view] = {
                "metric": metric,
                **_series(grid, values),
                "runs": values,
                "horizon": {
                    **summary([r.value_at(metric, horizon) for r in runs]),
                    "values": [r.value_at(metric, horizon) for r in runs],
                },
                "first": {
                    **summary([v for _, v in at_first]),
                    "frames": [f for f, _ in at_first],
                    "values": [v for _, v in at_first],
                },
                "falls": [_falls(r, metric, horizon) for r in runs],
            }
        algorithms[name] = entry
    tests = []
    for a, b in combinations(chosen, 2):
        for view in VIEWS:
            ma, mb = _metric(spec, a, view), _metric(spec, b, view)
            if view not in algorithms[a]["views"] or view not in algorithms[b]["views"]:
                continue
            values_a = [r.value_at(ma, horizon) for r in chosen[a]]
            values_b = [r.value_at(mb, horizon) for r in chosen[b]]
            tests.append(
                {
                    "a": a,
                    "b": b,
                    "view": view,
                    "metric_a": ma,
                    "metric_b": mb,
                    "frames": horizon,
                    **compare(values_a, values_b, seed=spec.seed),
                }
            )
    elites = {}
    for a, runs in chosen.items():
        if not any(r.elites for r in runs):
            continue
        for b in chosen:
            if b == a or "paper" not in algorithms[b]["views"]:
                continue
            threshold = algorithms[b]["views"]["paper"]["median"]
            counts = []
            for f, t in zip(grid, threshold, strict=True):
                row = []
                for r in runs:
                    fitness = r.elites_at(f)
                    row.append(
                        math.nan if fitness is None or math.isnan(t) else float((fitness > t).sum())
                    )
                counts.append(row)
            elites[f"{a}>{b}"] = {
                "a": a,
                "b": b,
                "metric": algorithms[b]["views"]["paper"]["metric"],
                "threshold": threshold,
                **_series(grid, counts),
                "runs": counts,
            }
    configs = {}  # every config's values at the horizon: the finalists, not only the reported
    for name in chosen:
        metric = _metric(spec, name, "paper")
        mine = [r for r in records if r.run.algorithm == name]
        configs[name] = {
            c: [r.value_at(metric, horizon) for r in _by_seed(mine) if r.run.config_id == c]
            for c in sorted({r.run.config_id for r in mine})
        }
    paper = {
        name: entry["views"]["paper"]["horizon"]["values"]
        for name, entry in algorithms.items()
        if "paper" in entry["views"]
    }
    return {
        "horizon": horizon,
        "grid": grid,
        "algorithms": algorithms,
        "tests": tests,
        "elites_above": elites,
        "configs": configs,
        "profile": profile(paper, seed=spec.seed),
    }


def _falls(record: RunRecord, metric: str, horizon: int) -> list[float]:
    """How far each logged value of `metric` fell below the one before it (up to `horizon`),
    for every fall."""
    at, values = record.series.get(metric, (np.zeros(0), np.zeros(0)))
    kept = values[at <= horizon]
    return [float(d) for d in -np.diff(kept) if d > 0]


def search_stats(spec: StudySpec, records: list[RunRecord], horizon: int) -> dict[str, Any]:
    """Per algorithm and config, the median of the paper's metric over its replications at a
    quarter, half and all of the search's horizon (the paper's Fig. 2 left)."""
    grid = frame_grid(spec.chosen.log_every, horizon)
    marks = sorted({min(grid, key=lambda f, q=q: abs(f - q * horizon)) for q in (0.25, 0.5, 1)})
    out: dict[str, Any] = {"frames": marks, "algorithms": {}}
    for name in spec.algorithms:
        metric = _metric(spec, name, "paper")
        mine = [r for r in records if r.run.algorithm == name]
        configs = []
        for config in sorted({r.run.config_id for r in mine}):
            runs = [r for r in mine if r.run.config_id == config]
            configs.append(
                {
                    "config_id": config,
                    "params": runs[0].run.params,
                    "medians": [
                        summary([r.value_at(metric, f) for r in runs])["median"] for f in marks
                    ],
                    "n": len(runs),
                }
            )
        out["algorithms"][name] = {"metric": metric, "configs": configs}
    return out


def study_stats(
    spec: StudySpec, records: list[RunRecord], selected: dict[str, list[str]]
) -> dict[str, Any]:
    """Everything `stats.json` holds (no timings: a restarted study's equals an
    uninterrupted one's)."""
    budget = spec.chosen
    records = [r for r in records if r.result is not None]  # a running study: finished runs
    out: dict[str, Any] = {
        "study": spec.name,
        "budget": spec.budget,
        "seed": spec.seed,
        "selected": selected,
        "phases": {},
    }
    search = [r for r in records if r.run.phase == "search"]
    if budget.search is not None and search:
        out["phases"]["search"] = {
            **phase_stats(spec, search, budget.search.frames),
            "configs": search_stats(spec, search, budget.search.frames),
        }
    final = [r for r in records if r.run.phase == "final"]
    if final:
        out["phases"]["final"] = phase_stats(spec, final, budget.final.frames, selected)
    return clean(out)


def clean(data: Any) -> Any:
    """NaN and infinities to None (JSON has neither)."""
    if isinstance(data, dict):
        return {k: clean(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return [clean(v) for v in data]
    if isinstance(data, float) and not math.isfinite(data):
        return None
    if isinstance(data, np.generic):
        return clean(data.item())
    return data
