"""The paper's claims as tests: one function per claim kind, each reading a study's statistics
(`stats.json`) and returning a `Verdict`.

A verdict is one of four outcomes, each decided by a stated test at `ALPHA`:

- **supported**: the test rejects "no difference" and the effect goes the claim's way;
- **contradicted**: it rejects it and the effect goes the other way;
- **not shown**: it does not reject it (or, for a claim that needs two tests, not both);
- **not testable**: the study has no data for it (no such phase, algorithm or metric, or too
  few runs for any p below `ALPHA`), and the verdict says which.

A new claim kind is one function here, registered with `@kind(...)`, and one entry in a spec.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy import stats as st

from hexrl.study.stats import mann_whitney, spread

if TYPE_CHECKING:
    from hexrl.study.spec import Claim

ALPHA = 0.05
SPREAD_MIN = 3
"""Values per group a spread test needs: with 2, both lie as far from their median, so the
Brown-Forsythe statistic divides by a zero spread of spreads."""
OUTCOMES = ("supported", "contradicted", "not shown", "not testable")


@dataclass(frozen=True)
class Verdict:
    outcome: str
    """One of `OUTCOMES`."""
    text: str
    """The test, its metric, frames, n and numbers."""

    def __str__(self) -> str:
        return f"{self.outcome.capitalize()}: {self.text}"


@dataclass(frozen=True)
class Context:
    """What a claim reads: the study's statistics, the algorithms' labels and the unit of its
    values (the task contract's `fitness_unit`: "m" for the robots, "" for a Gymnasium return)."""

    stats: dict[str, Any]
    labels: dict[str, str]
    unit: str = ""

    @property
    def u(self) -> str:
        return suffix(self.unit)

    def phase(self, name: str) -> dict[str, Any] | None:
        return self.stats["phases"].get(name)

    def label(self, name: str) -> str:
        return self.labels.get(name, name)


@dataclass(frozen=True)
class ClaimKind:
    judge: Callable[[Claim, Context], Verdict]
    needs: tuple[str, ...] = ()
    """Claim fields that must be set."""
    pair: bool = True
    """Whether the claim compares `a` with `b` (or reads `a` alone)."""
    doc: str = ""


KINDS: dict[str, ClaimKind] = {}


def kind(name: str, *, needs: tuple[str, ...] = (), pair: bool = True):
    """Registers a claim kind's judge; its docstring is the kind's reference."""

    def register(judge: Callable[[Claim, Context], Verdict]):
        KINDS[name] = ClaimKind(judge, needs, pair, (judge.__doc__ or "").strip())
        return judge

    return register


def judge(
    claim: Claim, stats: dict[str, Any], labels: dict[str, str], *, unit: str = ""
) -> Verdict:
    """The verdict on `claim` from a study's `stats`, with the claim's `note` after it; `unit`
    follows its numbers (`StudySpec.fitness`'s)."""
    verdict = KINDS[claim.kind].judge(claim, Context(stats, labels, unit))
    if claim.note:
        return Verdict(verdict.outcome, f"{verdict.text} {claim.note.strip()}")
    return verdict


# --- helpers -------------------------------------------------------------------------------


def finite(values: list[float | None]) -> list[float]:
    """The values that are numbers (None and NaN, a run without that value, left out)."""
    return [float(v) for v in values if v is not None and math.isfinite(v)]


def number(x: float | None, digits: int = 3) -> str:
    """`x` with `digits` decimals; "n/a" for None or NaN (as reports print numbers)."""
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def suffix(unit: str) -> str:
    """A unit as it follows a number: " m", or nothing for a unitless value."""
    return f" {unit}" if unit else ""


def p_value(x: float | None) -> str:
    """A p-value to 2 significant digits; "n/a" for None or NaN."""
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.2g}"


def frames_text(f: int) -> str:
    """Frames in millions or billions: "3 M", "1.6 B"."""
    return f"{f / 1e9:g} B" if f >= 1e9 else f"{f / 1e6:g} M"


def _reach(claim: Claim, horizon: int) -> str:
    if claim.paper_frames and horizon < claim.paper_frames:
        return (
            f" The paper's numbers are at {frames_text(claim.paper_frames)} frames, this study's "
            f"at {frames_text(horizon)}: the test is about these frames."
        )
    return ""


def holm(pvalues: list[float]) -> list[float]:
    """Holm's step-down adjusted p-values, in the input's order. By hand: scipy has only the
    false-discovery-rate corrections (`false_discovery_control`)."""
    order = sorted(range(len(pvalues)), key=lambda i: pvalues[i])
    adjusted = [0.0] * len(pvalues)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(pvalues) - rank) * pvalues[i]))
        adjusted[i] = running
    return adjusted


def _view(ctx: Context, phase: str, name: str, view: str) -> dict[str, Any] | None:
    data = ctx.phase(phase)
    if data is None or name not in data["algorithms"]:
        return None
    return data["algorithms"][name]["views"].get(view)


def _missing(claim: Claim, ctx: Context, phase: str = "final") -> Verdict | None:
    """A "not testable" verdict when the phase, an algorithm or its metric is missing."""
    data = ctx.phase(phase)
    if data is None:
        return Verdict("not testable", f"the study has no {phase} phase.")
    names = (claim.a, claim.b) if KINDS[claim.kind].pair else (claim.a,)
    for name in names:
        if name not in data["algorithms"]:
            return Verdict("not testable", f"the study's {phase} phase ran no {ctx.label(name)}.")
        if _view(ctx, phase, name, claim.metric) is None:
            return Verdict("not testable", f"{ctx.label(name)} logged no {claim.metric} metric.")
    return None


def _two_samples(
    claim: Claim, ctx: Context, a: list[float], b: list[float], what: str
) -> tuple[dict[str, Any] | None, Verdict | None]:
    """Mann-Whitney of a against b, or the verdict that says it can't decide."""
    if len(a) < 1 or len(b) < 1:
        return None, Verdict("not testable", f"too few finished runs ({what}).")
    u = mann_whitney(a, b)
    if u["min_p"] >= ALPHA:
        return None, Verdict(
            "not testable",
            f"with n = {len(a)} and {len(b)} no Mann-Whitney p can fall below {ALPHA} (the "
            f"smallest is {u['min_p']:.2g}); {what}.",
        )
    return u, None


def _decide(p: float, effect: float, text: str) -> Verdict:
    """Supported / contradicted by the sign of `effect` (positive: the claim's way) when
    p < ALPHA; not shown otherwise."""
    if not p < ALPHA or effect == 0:  # a NaN p (no spread at all) decides nothing
        return Verdict("not shown", f"no significant difference at alpha = {ALPHA}: {text}")
    return Verdict("supported" if effect > 0 else "contradicted", text)


# --- claim kinds ---------------------------------------------------------------------------


@kind("greater")
def greater(claim: Claim, ctx: Context) -> Verdict:
    """`a` ends above `b`: Mann-Whitney U (two-sided, exact without ties) on the runs' values
    at the final horizon, at alpha = 0.05; the paper's Wilcoxon signed-rank beside it."""
    if (missing := _missing(claim, ctx)) is not None:
        return missing
    final = ctx.phase("final")
    horizon = final["horizon"]
    va, vb = _view(ctx, "final", claim.a, claim.metric), _view(ctx, "final", claim.b, claim.metric)
    a, b = finite(va["horizon"]["values"]), finite(vb["horizon"]["values"])
    ma, mb = float(np.median(a)) if a else math.nan, float(np.median(b)) if b else math.nan
    pairs = [
        (x, y)
        for x, y in zip(va["horizon"]["values"], vb["horizon"]["values"], strict=False)
        if x is not None and y is not None
    ]
    w = st.wilcoxon(*zip(*pairs, strict=True)).pvalue if len(pairs) > 1 else math.nan
    numbers = (
        f"{ctx.label(claim.a)} {number(ma)}{ctx.u} (`{va['metric']}`) vs {ctx.label(claim.b)} "
        f"{number(mb)}{ctx.u} "
        f"(`{vb['metric']}`) at {horizon:,} frames (medians, n = {len(a)} and {len(b)})"
    )
    u, cannot = _two_samples(claim, ctx, a, b, numbers)
    if cannot is not None:
        return cannot
    text = (
        f"{numbers}; Mann-Whitney ({u['method']}) p = {p_value(u['p'])}, A = {u['a12']:.2f}; "
        f"the paper's Wilcoxon p = {p_value(w)}.{_reach(claim, horizon)}"
    )
    return _decide(u["p"], ma - mb, text)


@kind("narrower")
def narrower(claim: Claim, ctx: Context) -> Verdict:
    """`a` is more robust across seeds than `b`: the spread of the runs' values at the final
    horizon, by the Brown-Forsythe test (scipy's `levene(center="median")`) at alpha = 0.05, with
    the Fligner-Killeen test beside it; the direction by the inter-quartile ranges."""
    if (missing := _missing(claim, ctx)) is not None:
        return missing
    horizon = ctx.phase("final")["horizon"]
    va, vb = _view(ctx, "final", claim.a, claim.metric), _view(ctx, "final", claim.b, claim.metric)
    a, b = finite(va["horizon"]["values"]), finite(vb["horizon"]["values"])
    return _spread(
        claim,
        ctx,
        a,
        b,
        f"the runs' `{va['metric']}` / `{vb['metric']}`",
        f"{horizon:,} frames",
        _reach(claim, horizon),
    )


def _spread(
    claim: Claim, ctx: Context, a: list[float], b: list[float], what: str, at: str, reach: str
) -> Verdict:
    if len(a) < SPREAD_MIN or len(b) < SPREAD_MIN:
        return Verdict(
            "not testable",
            f"a spread test needs {SPREAD_MIN} values each, {what} has {len(a)} and {len(b)} "
            f"at {at}.",
        )
    s = spread(a, b)
    iqr_a, iqr_b, bf, fk = s["iqr_a"], s["iqr_b"], s["brown_forsythe_p"], s["fligner_p"]
    rel_a = iqr_a / abs(float(np.median(a)) or 1.0)
    rel_b = iqr_b / abs(float(np.median(b)) or 1.0)
    text = (
        f"inter-quartile ranges of {what} at {at}: {ctx.label(claim.a)} {iqr_a:.3f}{ctx.u}, "
        f"{ctx.label(claim.b)} {iqr_b:.3f}{ctx.u} ({rel_a:.2f} and {rel_b:.2f} of their medians; "
        f"n = {len(a)} and {len(b)}); Brown-Forsythe p = {p_value(bf)}, Fligner-Killeen "
        f"p = {p_value(fk)}.{reach}"
    )
    return _decide(bf, iqr_b - iqr_a, text)


@kind("first_above", needs=("threshold",), pair=False)
def first_above(claim: Claim, ctx: Context) -> Verdict:
    """`a`'s first logged value is above `threshold`: the one-sample Wilcoxon signed-rank test
    of the runs' first values against `threshold` (two-sided) at alpha = 0.05. What the first log
    holds depends on the run config (its random start, its genes' range): `note` says so."""
    if (missing := _missing(claim, ctx)) is not None:
        return missing
    view = _view(ctx, "final", claim.a, claim.metric)
    first = view["first"]
    values = finite(first.get("values", []))
    at = sorted(set(first["frames"]))
    where = (
        f"the first logged `{view['metric']}` of {ctx.label(claim.a)} (at "
        f"{', '.join(f'{f:,}' for f in at)} frames): median {number(first['median'])}{ctx.u}, "
        f"quartiles {number(first['q1'])}-{number(first['q3'])}, n = {first['n']}, against "
        f"{claim.threshold:g}{ctx.u}"
    )
    d = [v - claim.threshold for v in values if v != claim.threshold]
    if 2.0 ** (1 - len(d)) >= ALPHA:
        return Verdict(
            "not testable",
            f"too few runs for a signed-rank p below {ALPHA}; {where}.",
        )
    p = float(st.wilcoxon(d).pvalue)
    return _decide(
        p,
        first["median"] - claim.threshold,
        f"{where}; Wilcoxon signed-rank p = {p_value(p)}.",
    )


@kind("elites_above", needs=("low", "high"))
def elites_above(claim: Claim, ctx: Context) -> Verdict:
    """`a`'s archives hold between `low` and `high` elites above `b`'s median: at the final
    horizon, two one-sided Wilcoxon signed-rank tests of the runs' counts (above `low`,
    below `high`), each at alpha = 0.05. Supported if both reject; contradicted if the counts are
    significantly below `low` or above `high`; the counts across the grid beside it."""
    final = ctx.phase("final")
    if final is None:
        return Verdict("not testable", "the study has no final phase.")
    entry = final["elites_above"].get(f"{claim.a}>{claim.b}")
    if entry is None:
        return Verdict(
            "not testable",
            f"{ctx.label(claim.a)} kept no elites, or {ctx.label(claim.b)} logged no paper metric.",
        )
    medians = [c for c in entry["median"] if c is not None]
    counts = finite((entry.get("runs") or [[]])[-1]) if entry.get("runs") else []
    if not medians or not counts:
        return Verdict(
            "not testable",
            f"no archive record at a grid frame where {ctx.label(claim.b)} has a median.",
        )
    horizon = final["horizon"]
    text = (
        f"at {horizon:,} frames the runs of {ctx.label(claim.a)} hold a median of "
        f"{float(np.median(counts)):g} elites above {ctx.label(claim.b)}'s median "
        f"(`{entry['metric']}`; n = {len(counts)}, quartiles "
        f"{float(np.percentile(counts, 25)):g}-{float(np.percentile(counts, 75)):g}); across "
        f"the grid the median runs from {min(medians):g} to {max(medians):g}; the paper's "
        f"{claim.low:g} to {claim.high:g}."
    )

    def one_sided(bound: float, alternative: str) -> float:
        d = [c - bound for c in counts if c != bound]
        if not d:
            return 1.0
        return float(st.wilcoxon(d, alternative=alternative).pvalue)

    above_low, below_high = one_sided(claim.low, "greater"), one_sided(claim.high, "less")
    under_low, over_high = one_sided(claim.low, "less"), one_sided(claim.high, "greater")
    tests = (
        f" One-sided Wilcoxon signed-rank: above {claim.low:g} p = {p_value(above_low)}, below "
        f"{claim.high:g} p = {p_value(below_high)}.{_reach(claim, horizon)}"
    )
    if above_low < ALPHA and below_high < ALPHA:
        return Verdict("supported", text + tests)
    if under_low < ALPHA or over_high < ALPHA:
        side = (
            f"below {claim.low:g} p = {p_value(under_low)}, above {claim.high:g} "
            f"p = {p_value(over_high)}"
        )
        return Verdict(
            "contradicted",
            f"{text} One-sided Wilcoxon signed-rank: {side}.{_reach(claim, horizon)}",
        )
    return Verdict("not shown", text + tests)


def _marks(grid: list[int], fractions: tuple[float, ...]) -> list[int]:
    return sorted(
        {min(range(len(grid)), key=lambda i, q=q: abs(grid[i] - q * grid[-1])) for q in fractions}
    )


@kind("overtakes")
def overtakes(claim: Claim, ctx: Context) -> Verdict:
    """`b` ascends quicker and `a` overtakes it later: Mann-Whitney of the runs' values at a
    quarter, half and all of the final horizon, Holm-corrected across the marks, alpha = 0.05.
    Supported if `b` is significantly ahead at an earlier mark and `a` at the horizon;
    contradicted if `b` is significantly ahead at the horizon, or `a` at every mark; the frame
    where the medians cross (if they do) beside it."""
    if (missing := _missing(claim, ctx)) is not None:
        return missing
    final = ctx.phase("final")
    grid = final["grid"]
    va, vb = _view(ctx, "final", claim.a, claim.metric), _view(ctx, "final", claim.b, claim.metric)
    marks = _marks(grid, (0.25, 0.5, 1.0))
    rows = []
    for i in marks:
        a, b = finite(va["runs"][i]), finite(vb["runs"][i])
        if len(a) < 1 or len(b) < 1:
            return Verdict("not testable", f"no runs at {grid[i]:,} frames.")
        u = mann_whitney(a, b)
        if u["min_p"] >= ALPHA:
            return Verdict(
                "not testable",
                f"with n = {len(a)} and {len(b)} no Mann-Whitney p can fall below {ALPHA}.",
            )
        rows.append((grid[i], float(np.median(a)), float(np.median(b)), u["p"], len(a), len(b)))
    adjusted = holm([r[3] for r in rows])
    ahead = [
        "a" if p < ALPHA and ma > mb else "b" if p < ALPHA and mb > ma else "-"
        for (_, ma, mb, *_), p in zip(rows, adjusted, strict=True)
    ]
    cross = _crossing(grid, va["median"], vb["median"])
    text = (
        f"medians of `{va['metric']}` / `{vb['metric']}`, Mann-Whitney at each mark, "
        "Holm-corrected across the marks: "
        + "; ".join(
            f"at {f:,} frames {ctx.label(claim.a)} {ma:.3f}{ctx.u} vs {ctx.label(claim.b)} "
            f"{mb:.3f}{ctx.u} (n = {na} and {nb}), p = {p_value(p)}"
            for (f, ma, mb, _, na, nb), p in zip(rows, adjusted, strict=True)
        )
        + ". "
        + (f"The medians cross at {cross:,} frames." if cross else "The medians do not cross.")
        + _reach(claim, grid[-1])
    )
    if ahead[-1] == "a" and "b" in ahead[:-1]:
        return Verdict("supported", text)
    if ahead[-1] == "b" or all(x == "a" for x in ahead):
        return Verdict("contradicted", text)
    return Verdict("not shown", text)


def _crossing(grid: list[int], a: list[float | None], b: list[float | None]) -> int | None:
    """The first grid frame from which `a`'s median stays above `b`'s, after having been at or
    below it; None if it never does."""
    last_below = None
    for i, (x, y) in enumerate(zip(a, b, strict=True)):
        if x is None or y is None:
            continue
        if x <= y:
            last_below = i
    if last_below is None or last_below + 1 >= len(grid):
        return None
    return grid[last_below + 1]


@kind("improves_longer")
def improves_longer(claim: Claim, ctx: Context) -> Verdict:
    """`a` keeps improving over a longer horizon than `b`: each run's gain from half the final
    horizon to the horizon, `a`'s against `b`'s by Mann-Whitney at alpha = 0.05; the medians at
    a quarter, half and all of the horizon, and the frame where they cross (if they do), beside
    it."""
    if (missing := _missing(claim, ctx)) is not None:
        return missing
    final = ctx.phase("final")
    grid = final["grid"]
    half = _marks(grid, (0.5,))[0]
    if half == len(grid) - 1:
        return Verdict("not testable", "the final phase logged no value before its horizon.")
    gains = {}
    for side in ("a", "b"):
        view = _view(ctx, "final", getattr(claim, side), claim.metric)
        gains[side] = finite(
            [
                y - x if x is not None and y is not None else None
                for x, y in zip(view["runs"][half], view["runs"][-1], strict=True)
            ]
        )
    ga, gb = gains["a"], gains["b"]
    va, vb = _view(ctx, "final", claim.a, claim.metric), _view(ctx, "final", claim.b, claim.metric)
    what = (
        f"gains of `{va['metric']}` / `{vb['metric']}` from {grid[half]:,} to {grid[-1]:,} "
        f"frames: {ctx.label(claim.a)} median "
        f"{number(float(np.median(ga)) if ga else None)}{ctx.u}, {ctx.label(claim.b)} "
        f"{number(float(np.median(gb)) if gb else None)}{ctx.u} (n = {len(ga)} and {len(gb)})"
    )
    u, cannot = _two_samples(claim, ctx, ga, gb, what)
    if cannot is not None:
        return cannot
    medians = "; ".join(
        f"at {grid[i]:,} frames {number(va['median'][i])} vs {number(vb['median'][i])}{ctx.u}"
        for i in _marks(grid, (0.25, 0.5, 1.0))
    )
    cross = _crossing(grid, va["median"], vb["median"])
    return _decide(
        u["p"],
        float(np.median(ga) - np.median(gb)),
        f"{what}; Mann-Whitney ({u['method']}) p = {p_value(u['p'])}. The medians {medians}; "
        + (f"they cross at {cross:,} frames." if cross else "they do not cross.")
        + _reach(claim, grid[-1]),
    )


@kind("fewer_drops", needs=("threshold",))
def fewer_drops(claim: Claim, ctx: Context) -> Verdict:
    """`a`'s curve drops less often than `b`'s: a drop is a fall of more than `threshold`
    metres between two consecutive logs of a run's metric; the runs' drop counts, `a`'s
    against `b`'s, by Mann-Whitney at alpha = 0.05."""
    if (missing := _missing(claim, ctx)) is not None:
        return missing
    counts, metrics = {}, {}
    for side in ("a", "b"):
        view = _view(ctx, "final", getattr(claim, side), claim.metric)
        counts[side] = [float(sum(f > claim.threshold for f in falls)) for falls in view["falls"]]
        metrics[side] = view["metric"]
    ca, cb = counts["a"], counts["b"]
    what = (
        f"drops of more than {claim.threshold:g}{ctx.u} between consecutive logs of "
        f"`{metrics['a']}` / `{metrics['b']}` up to {ctx.phase('final')['horizon']:,} frames: "
        f"{ctx.label(claim.a)} median {number(float(np.median(ca)), 1)} per run (total "
        f"{sum(ca):g}, runs with none {sum(c == 0 for c in ca)} of {len(ca)}), "
        f"{ctx.label(claim.b)} median {number(float(np.median(cb)), 1)} (total {sum(cb):g}, none "
        f"in {sum(c == 0 for c in cb)} of {len(cb)})"
    )
    if not ca or not cb:
        return Verdict("not testable", f"too few finished runs ({what}).")
    if set(ca) == set(cb) and len(set(ca)) == 1:
        return Verdict("not shown", f"{what}; every run has the same count.")
    u = mann_whitney(ca, cb)
    return _decide(
        u["p"],
        float(np.mean(cb) - np.mean(ca)),
        f"{what}; Mann-Whitney ({u['method']}) p = {p_value(u['p'])}.",
    )


@kind("narrower_configs")
def narrower_configs(claim: Claim, ctx: Context) -> Verdict:
    """`a` is more robust across hyper-parameters than `b`: the spread of the search's
    per-config medians at its horizon, by Brown-Forsythe at alpha = 0.05 (the spreads at a
    quarter and half of it beside it)."""
    search = ctx.phase("search")
    if search is None or "configs" not in search:
        return Verdict(
            "not testable",
            "the study has no search phase (this budget runs the selected configs alone).",
        )
    configs = search["configs"]["algorithms"]
    if claim.a not in configs or claim.b not in configs:
        return Verdict("not testable", "the search did not sample both algorithms.")
    marks = search["configs"]["frames"]
    a = finite([c["medians"][-1] for c in configs[claim.a]["configs"]])
    b = finite([c["medians"][-1] for c in configs[claim.b]["configs"]])
    earlier = []
    for i, f in enumerate(marks[:-1]):
        ea = finite([c["medians"][i] for c in configs[claim.a]["configs"]])
        eb = finite([c["medians"][i] for c in configs[claim.b]["configs"]])
        if len(ea) >= SPREAD_MIN and len(eb) >= SPREAD_MIN:
            s = spread(ea, eb)
            earlier.append(
                f"at {f:,} frames IQRs {s['iqr_a']:.3f} vs {s['iqr_b']:.3f}{ctx.u}, "
                f"Brown-Forsythe p = {p_value(s['brown_forsythe_p'])}"
            )
    return _spread(
        claim,
        ctx,
        a,
        b,
        f"the search's per-config medians of `{configs[claim.a]['metric']}` / "
        f"`{configs[claim.b]['metric']}`",
        f"{marks[-1]:,} frames",
        (" Earlier: " + "; ".join(earlier) + ".") if earlier else "",
    )


@kind("increases_with", needs=("param",), pair=False)
def increases_with(claim: Claim, ctx: Context) -> Verdict:
    """`a`'s search configs do better the larger their `param` (e.g. small batches hurt
    PPO): Spearman's rank correlation of `param` with the per-config medians at the search's
    horizon, two-sided at alpha = 0.05; the medians per value of `param` beside it."""
    search = ctx.phase("search")
    if search is None or "configs" not in search:
        return Verdict(
            "not testable",
            "the study has no search phase (this budget runs the selected configs alone).",
        )
    configs = search["configs"]["algorithms"].get(claim.a, {}).get("configs", [])
    pairs = [
        (c["params"][claim.param], c["medians"][-1])
        for c in configs
        if claim.param in c["params"] and c["medians"][-1] is not None
    ]
    if len({x for x, _ in pairs}) < 2 or len(pairs) < 4:
        return Verdict(
            "not testable",
            f"{len(pairs)} of the search's {ctx.label(claim.a)} configs sample {claim.param} "
            f"({len({x for x, _ in pairs})} values): too few to correlate (this budget's "
            "overrides may fix it).",
        )
    metric = search["configs"]["algorithms"][claim.a]["metric"]
    rho, p = st.spearmanr([x for x, _ in pairs], [y for _, y in pairs])
    groups = {}
    for x, y in pairs:
        groups.setdefault(x, []).append(y)
    by = ", ".join(
        f"{x}: {float(np.median(v)):.3f}{ctx.u} (n = {len(v)})" for x, v in sorted(groups.items())
    )
    return _decide(
        float(p),
        float(rho),
        f"Spearman rho = {rho:.2f}, p = {p_value(float(p))} over the per-config medians of "
        f"`{metric}` of {len(pairs)} configs at {search['configs']['frames'][-1]:,} frames; the "
        f"median of the per-config medians by {claim.param}: {by}.",
    )


@kind("all_below")
def all_below(claim: Claim, ctx: Context) -> Verdict:
    """No finalist of `b` is competitive with `a`: each of `b`'s final-phase configs against
    `a`'s reported one, Mann-Whitney at the horizon, Holm-corrected across the finalists at
    alpha = 0.05. Supported if every finalist is significantly below; contradicted if one is
    significantly above."""
    if (missing := _missing(claim, ctx)) is not None:
        return missing
    final = ctx.phase("final")
    horizon = final["horizon"]
    finalists = final.get("configs", {}).get(claim.b, {})
    if len(finalists) < 2:
        return Verdict(
            "not testable",
            f"the final phase ran {len(finalists)} config of {ctx.label(claim.b)}; the "
            "claim needs 2 or more finalists (a budget with a search and `top` of 2 or more).",
        )
    a = finite(_view(ctx, "final", claim.a, claim.metric)["horizon"]["values"])
    rows = []
    for config, values in sorted(finalists.items()):
        b = finite(values)
        u, cannot = _two_samples(claim, ctx, a, b, f"finalist {config}")
        if cannot is not None:
            return cannot
        rows.append((config, float(np.median(b)), u["p"]))
    adjusted = holm([p for _, _, p in rows])
    ma = float(np.median(a))
    text = (
        f"{ctx.label(claim.a)} {ma:.3f}{ctx.u} against {ctx.label(claim.b)}'s finalists at "
        f"{horizon:,} frames: "
        + "; ".join(
            f"{c} {m:.3f}{ctx.u}, Holm p = {p_value(p)}"
            for (c, m, _), p in zip(rows, adjusted, strict=True)
        )
        + "."
    )
    if any(p < ALPHA and m > ma for (_, m, _), p in zip(rows, adjusted, strict=True)):
        return Verdict("contradicted", text)
    if all(p < ALPHA and m < ma for (_, m, _), p in zip(rows, adjusted, strict=True)):
        return Verdict("supported", text)
    return Verdict("not shown", text)


@kind("tips_over_more")
def tips_over_more(claim: Claim, ctx: Context) -> Verdict:
    """`a`'s final policies end upside down more often than `b`'s (the paper's "tip-over"
    gait): each final-phase run's final policy replayed for one episode
    (`hexrl.study.poses`), upside down if its torso's up axis ends pointing below the
    horizontal; the two fractions by Fisher's exact test (two-sided) at alpha = 0.05."""
    from hexrl.study.poses import UPSIDE_DOWN

    final = ctx.phase("final")
    if final is None:
        return Verdict("not testable", "the study has no final phase.")
    counts = {}
    for side in ("a", "b"):
        name = getattr(claim, side)
        if name not in final["algorithms"]:
            return Verdict("not testable", f"the study's final phase ran no {ctx.label(name)}.")
        ups = finite(final["algorithms"][name].get("final_up", []))
        if not ups:
            return Verdict(
                "not testable",
                f"no final pose of {ctx.label(name)}'s runs "
                "(its env reports no up axis, or the runs are not reported yet).",
            )
        counts[side] = (sum(u < UPSIDE_DOWN for u in ups), len(ups))
    (ka, na), (kb, nb) = counts["a"], counts["b"]
    p = float(st.fisher_exact([[ka, na - ka], [kb, nb - kb]]).pvalue)
    text = (
        f"final policies upside down after one episode (torso's up axis below the "
        f"horizontal): {ctx.label(claim.a)} {ka} of {na}, {ctx.label(claim.b)} {kb} of {nb} at "
        f"{final['horizon']:,} frames; Fisher's exact p = {p_value(p)}."
        f"{_reach(claim, final['horizon'])}"
    )
    return _decide(p, ka / na - kb / nb, text)
