"""A study's outputs: `results.csv`, `stats.json`, `figures/` and `report.md`.

`write_all` makes them all from the run directories, so `hexrl report STUDY_DIR` can redo
them at any time (after a study finished, or on the finished runs of one still going). It
never drops a run that `results.csv` holds: a study whose run directories are gone (a copy
without them) is refused, not rewritten with less, unless it is told to (`force`).
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from hexrl.checkpoint import write_atomic
from hexrl.study import figures, machine
from hexrl.study.claims import ALPHA, finite, frames_text, judge, number, p_value, suffix
from hexrl.study.plan import Plan
from hexrl.study.results import RunRecord, read_study, write_results_csv
from hexrl.study.spec import Claim, StudySpec
from hexrl.study.stats import study_stats

SEARCH_ROWS = 20  # the search configs a report's tables list per algorithm, best first


def write_all(
    spec: StudySpec, study_dir: Path, plan: Plan, *, force: bool = False
) -> dict[str, Any]:
    """Writes results.csv, stats.json, the figures and report.md; returns the statistics.

    Raises:
        StudyError: `results.csv` holds runs whose directories no longer give their metrics
            (nothing is written), unless `force`.
    """
    records = read_study(spec, study_dir, plan)
    lost = runs_lost(study_dir, records)
    if lost and not force:
        from hexrl.study.state import StudyError

        raise StudyError(
            f"{study_dir}: results.csv holds {len(lost)} runs whose directories have no "
            f"metrics.jsonl (the first: {lost[0]}); rewriting it would lose them, so nothing "
            "was written. Restore the run directories, or pass --force to report on what is left"
        )
    _record_final_poses(study_dir, records)
    write_results_csv(study_dir / "results.csv", records)
    stats = study_stats(spec, records, plan.selected)
    text = json.dumps(stats, indent=1, sort_keys=True)
    write_atomic(study_dir / "stats.json", lambda f: f.write(text.encode()))
    labels = {name: spec.label(name) for name in spec.algorithms}
    out = study_dir / "figures"
    made: dict[str, str] = {}
    quantity = spec.quantity()
    if "final" in stats["phases"]:
        figures.save(figures.curves(stats, labels, quantity=quantity), out / "curves")
        made["curves"] = "figures/curves.png"
        fig = figures.elites_above(stats, labels)
        if fig is not None:
            figures.save(fig, out / "elites_above")
            made["elites"] = "figures/elites_above.png"
        figures.save(figures.profile(stats, labels, quantity=quantity), out / "profile")
        made["profile"] = "figures/profile.png"
        archive = median_archive_figure(spec, stats, records, study_dir)
        if archive is not None:
            figures.save(archive, out / "archive")
            made["archive"] = "figures/archive.png"
    fig = figures.search_boxes(stats, labels)
    if fig is not None:
        figures.save(fig, out / "search")
        made["search"] = "figures/search.png"
    report = render(spec, stats, records, made, study_dir)
    write_atomic(study_dir / "report.md", lambda f: f.write(report.encode()))
    return stats


def _record_final_poses(study_dir: Path, records: list[RunRecord]) -> None:
    """Replays each finished final-phase run without a `final_up` in its `result.json` once,
    and adds it there (`hexrl.study.poses`)."""
    from hexrl.checkpoint import CheckpointError
    from hexrl.study.poses import final_up

    for r in records:
        if r.run.phase != "final" or r.result is None or "final_up" in r.result:
            continue
        try:
            r.result["final_up"] = final_up(study_dir / r.run.run_dir)
        except CheckpointError:  # kept without a policy (neither checkpoints nor final.pt)
            continue
        text = json.dumps(r.result, indent=1)
        write_atomic(
            study_dir / r.run.run_dir / "result.json", lambda f, t=text: f.write(t.encode())
        )


def runs_lost(study_dir: Path, records: list[RunRecord]) -> list[str]:
    """The runs (`phase/algorithm/config/seedN`) `results.csv` holds rows of that `records`
    (read from the run directories) would not write again."""
    path = study_dir / "results.csv"
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        held = {
            f"{r['phase']}/{r['algorithm']}/{r['config_id']}/seed{r['seed']}"
            for r in csv.DictReader(f)
        }
    kept = {r.run.run_dir for r in records if r.series}
    return sorted(held - kept)


def median_archive_figure(
    spec: StudySpec, stats: dict[str, Any], records: list[RunRecord], study_dir: Path
):
    """The archive picture of the final phase's median MAP-Elites run
    (`hexrl.study.archives.median_archive`); None without one."""
    from hexrl.algorithms.picture import archive_figure
    from hexrl.study.archives import median_archive

    found = median_archive(stats, records, study_dir)
    if found is None:
        return None
    archive, median = found
    fitness, unit = spec.fitness("map_elites")
    title = (
        f"median MAP-Elites run (seed {median.run.seed}): {archive.num_elites} elites, "
        f"best {archive.max_fitness:.2f}{' ' + unit if unit else ''} at "
        f"{median.last_frames / 1e6:.2f}M frames"
    )
    return archive_figure(archive, title=title, fitness=fitness, unit=unit)


def render(
    spec: StudySpec,
    stats: dict[str, Any],
    records: list[RunRecord],
    made: dict[str, str],
    study_dir: Path,
) -> str:
    """The report's markdown."""
    labels = {name: spec.label(name) for name in spec.algorithms}
    fitness = spec.fitness(next(iter(spec.algorithms)))[0]
    budget = spec.chosen
    lines = [f"# Study `{spec.name}`, budget `{spec.budget}`", ""]
    if budget.note:
        lines += [budget.note.strip(), ""]
    lines += _budget_lines(spec, records, study_dir)
    final = stats["phases"].get("final")
    if final is not None:
        lines += [
            f"## Results at {final['horizon']:,} frames",
            "",
            "| algorithm | config | value | metric | n | median (m) | IQR (m) |",
            "|---|---|---|---|---:|---:|---|",
        ]
        for name, entry in final["algorithms"].items():
            for view, v in entry["views"].items():
                h = v["horizon"]
                lines.append(
                    f"| {labels[name]} | {entry['config_id']} | {view} | `{v['metric']}` "
                    f"| {h['n']} | {number(h['median'])} | {number(h['q1'])}-{number(h['q3'])} |"
                )
        lines += [
            "",
            "`paper`: what the paper compares (MAP-Elites and random search: the best "
            "distance found, one episode per individual; PPO: the training episodes' "
            "distance, as its code logged it). `evaluated`: the evaluation hook's re-run "
            "of the current policy (the best elite, PPO's mean action) from the same "
            "starts every time.",
            *(
                [
                    "`corrected`: the Reevaluation hook's median over "
                    f"{budget.reevaluation} seeded starts, the same for every run and "
                    "algorithm (MAP-Elites: every elite re-run and the corrected archive's "
                    "best; PPO: its mean action; random search: its best).",
                ]
                if budget.reevaluation is not None
                else []
            ),
            "",
            "### Tests at equal frames",
            "",
            "| a vs b | value | Wilcoxon n, W, p (smallest p at n), r | Mann-Whitney U, p "
            "(smallest p), A | median(a) - median(b) [95% bootstrap CI] |",
            "|---|---|---|---|---|",
        ]
        for t in final["tests"]:
            w, u, d = t["wilcoxon"], t["mann_whitney"], t["median_difference"]
            lines.append(
                f"| {labels[t['a']]} vs {labels[t['b']]} | {t['view']} | {w['n']}, "
                f"{number(w['statistic'], 1)}, {p_value(w['p'])} ({p_value(w['min_p'])}), "
                f"{number(w['rank_biserial'], 2)} | {number(u['u'], 1)}, {p_value(u['p'])} "
                f"({p_value(u['min_p'])}, {u['method']}), {number(u['a12'], 2)} | "
                f"{number(d['value'])} [{number(d['ci_low'])}, {number(d['ci_high'])}] |"
            )
        lines += [
            "",
            "Wilcoxon pairs replication i of a with replication i of b (by seed "
            "order), as the paper reports it; the runs are independent, so Mann-Whitney "
            "is the fitting test (exact where no values tie, else the normal "
            "approximation). r: matched-pairs rank-biserial correlation; A: "
            "Vargha-Delaney A, P(a > b).",
            "",
            "### Aggregates as rliable recommends",
            "",
            "| a vs b | value | IQM(a) [95% CI] | IQM(b) [95% CI] | P(a > b) [95% CI] "
            "| IQR(a), IQR(b); Brown-Forsythe p, Fligner-Killeen p |",
            "|---|---|---|---|---|---|",
        ]
        for t in final["tests"]:
            ia, ib, pi, s = t["iqm_a"], t["iqm_b"], t["improvement"], t["spread"]
            lines.append(
                f"| {labels[t['a']]} vs {labels[t['b']]} | {t['view']} | {_ci(ia)} | "
                f"{_ci(ib)} | {_ci(pi, 2)} | {number(s['iqr_a'])}, {number(s['iqr_b'])}; "
                f"{p_value(s['brown_forsythe_p'])}, {p_value(s['fligner_p'])} |"
            )
        lines += [
            "",
            "IQM: the interquartile mean, the mean of the middle 50% of runs; P(a > b): the "
            "probability that a run of a ends above a run of b (ties count half); both with "
            "percentile bootstrap intervals over runs (rliable's stratified bootstrap, with "
            "one task). The performance profile (figure `profile`) is the fraction of runs "
            f"above each {fitness}.",
            "",
        ]
    if spec.claims:
        lines += [
            "## The paper's claims",
            "",
            "| claim (the paper) | the paper | this study |",
            "|---|---|---|",
        ]
        for claim in spec.claims:
            unit = spec.fitness(claim.a)[1]
            verdict = judge(claim, stats, labels, unit=unit)
            lines.append(f"| {claim.text} | {_paper_numbers(claim, unit)} | {verdict} |")
        lines += [
            "",
            f"Each verdict is decided by the test it names at alpha = {ALPHA}: supported or "
            "contradicted when the test rejects no difference (by the direction of the "
            "effect), not shown when it does not, not testable when the study lacks the data "
            "(the claim kinds are in docs/study.md).",
            "",
        ]
    if made:
        lines += ["## Figures", ""]
        captions = {
            "curves": "Median and inter-quartile range across seeds against frames (the "
            "paper's Fig. 1 left).",
            "elites": "Elites in each archive above the other algorithm's median, median and "
            "IQR across runs (the paper's Fig. 1 right).",
            "archive": "The archive of the median MAP-Elites run (the paper's Fig. 2 right).",
            "search": "Per-config medians of the search at "
            + _marks_text(stats)
            + "; the paper's Fig. 2 left.",
            "profile": "Performance profiles at the final horizon: the fraction of runs above "
            f"each {fitness}, with 95% bootstrap bands "
            "(rliable's; not in the paper).",
        }
        for key, path in made.items():
            lines += [f"![{key}]({path})", "", captions[key], ""]
    lines += _corrected_lines(spec, stats, records, study_dir)
    lines += _table1(spec, stats, labels, records, study_dir)
    lines += _search_lines(stats, labels)
    lines += _environment_lines(spec, records)
    return "\n".join(lines) + "\n"


def _value(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(list(v)) if not isinstance(v, str | int) and hasattr(v, "__iter__") else str(v)


def _ci(entry: dict[str, Any], digits: int = 3) -> str:
    return (
        f"{number(entry['value'], digits)} [{number(entry['ci_low'], digits)}, "
        f"{number(entry['ci_high'], digits)}]"
    )


def _paper_numbers(claim: Claim, unit: str) -> str:
    u = suffix(unit)
    parts = []
    if claim.paper_a is not None and claim.paper_b is not None:
        parts.append(f"{claim.paper_a:g}{u} vs {claim.paper_b:g}{u}")
    if claim.paper_p is not None:
        parts.append(f"p = {claim.paper_p:g}")
    if claim.paper_n is not None:
        parts.append(f"n = {claim.paper_n}")
    if claim.threshold is not None and claim.kind == "first_above":
        parts.append(f"above {claim.threshold:g}{u}")
    if claim.low is not None:
        parts.append(f"{claim.low:g} to {claim.high:g} elites")
    if claim.paper_frames:
        parts.append(f"at {frames_text(claim.paper_frames)} frames")
    return ", ".join(parts) or "-"


def _budget_lines(spec: StudySpec, records: list[RunRecord], study_dir: Path) -> list[str]:
    finished = [r for r in records if r.result is not None]
    planned = sum(r.run.total_frames for r in records)
    spent = sum(r.result["frames"] for r in finished)
    train = sum(r.result["train_seconds"] for r in finished)
    sessions = _driver_sessions(study_dir)
    wall = sum(end - start for start, end in sessions)
    lines = [
        "## Budget",
        "",
        f"- Runs: {len(finished)} finished of {len(records)} planned; frames: "
        f"{spent:,} spent of {planned:,} planned.",
        f"- Time: the runs' own training time sums to {train / 3600:.2f} h; the driver ran "
        f"{wall / 3600:.2f} h in {len(sessions)} session(s), each run on "
        f"{spec.chosen.threads_per_run} physics thread(s).",
    ]
    if spec.overrides:
        lines.append(
            "- Every run's config with the spec's overrides: "
            + ", ".join(f"`{o}`" for o in spec.overrides)
            + "."
        )
    by_algorithm: dict[str, list[float]] = {}
    for r in finished:
        if r.result["frames_per_second"]:
            by_algorithm.setdefault(r.run.algorithm, []).append(r.result["frames_per_second"])
    for name, fps in by_algorithm.items():
        fps.sort()
        lines.append(
            f"- {spec.label(name)}: {fps[len(fps) // 2]:,.0f} frames/s per run "
            f"(median of {len(fps)}; range {fps[0]:,.0f}-{fps[-1]:,.0f})."
        )
    return [*lines, ""]


def _corrected_lines(
    spec: StudySpec, stats: dict[str, Any], records: list[RunRecord], study_dir: Path
) -> list[str]:
    """The archives as logged against the Reevaluation hook's corrected ones
    (`archives.corrected_archives`): medians over runs, and the test of their losses."""
    from hexrl.study.archives import corrected_archives

    found = corrected_archives(stats, records, study_dir)
    if found is None:
        return []
    unit = suffix(spec.fitness(next(iter(found["algorithms"])))[1])
    anchor, lowest, offsets = found["anchor"], found["lowest"], found["offsets"]
    rows = []
    for name, entry in found["algorithms"].items():
        at, anchored = entry["values"], entry["anchored"]
        rows.append(
            f"| {spec.label(name)} | {len(entry['loss'])} | "
            f"{_median(at['archive/num_elites'], 0)} → {_median(at['corrected/num_elites'], 0)} | "
            f"{_median(at['archive/qd_score'], 1)} → {_median(at['corrected/qd_score'], 1)}, "
            f"{_median(at['corrected/qd_score_loss'], 1)}% | {_median(anchored['archive'], 1)} → "
            f"{_median(anchored['corrected'], 1)}, {_median(entry['loss'], 1)}% | "
            f"{_median(entry['frames'], 0)} |"
        )
    runs_offset = ", ".join(f"{o:g}" for o in offsets)
    return [
        "## Corrected archives",
        "",
        f"At {found['horizon']:,} frames, medians over runs: the archive as logged → the "
        "Reevaluation hook's corrected archive (every elite at its median fitness and descriptor "
        "over the seeded starts); QD scores with their loss, the percent of the logged score the "
        "correction takes away.",
        "",
        f"| algorithm | n | elites | QD score, loss (offset {runs_offset}{unit}, the runs') | "
        f"QD score, loss (offset {anchor:g}{unit}) | re-evaluation frames per run |",
        "|---|---:|---|---|---|---:|",
        *rows,
        "",
        f"The lowest elite of the logged archives is {lowest:.2f}{unit}"
        + (
            f", below the runs' offset: there an elite lowers the QD score, so the scores at "
            f"{anchor:g}{unit}, below every logged elite, are the ones to compare."
            if lowest < offsets[0]
            else ", above the runs' offset."
        )
        + " Re-evaluation frames are not charged to the training budget."
        + _loss_test(spec, found, unit),
        "",
    ]


def _loss_test(spec: StudySpec, found: dict[str, Any], unit: str) -> str:
    test = found["test"]
    if test is None or not math.isfinite(test["p"]):
        return ""
    (a, entry_a), (b, entry_b) = found["algorithms"].items()
    verdict = "they differ" if test["p"] < ALPHA else "no difference shown"
    return (
        f" The losses at {found['anchor']:g}{unit}, {spec.label(a)} against {spec.label(b)}: "
        f"medians {_median(entry_a['loss'], 1)}% and {_median(entry_b['loss'], 1)}% (n = "
        f"{test['n_a']} and {test['n_b']}); Mann-Whitney ({test['method']}) p = "
        f"{p_value(test['p'])}, {verdict} at alpha = {ALPHA:g}."
    )


def _median(values: list[float], digits: int) -> str:
    numbers = finite(values)
    return f"{float(np.median(numbers)):,.{digits}f}" if numbers else "-"


def _driver_sessions(study_dir: Path) -> list[tuple[float, float]]:
    path = study_dir / "sessions.json"
    if not path.exists():
        return []
    return [(s["start"], s["end"]) for s in json.loads(path.read_text())]


def _table1(
    spec: StudySpec,
    stats: dict[str, Any],
    labels: dict[str, str],
    records: list[RunRecord],
    study_dir: Path,
) -> list[str]:
    """The selected configs (the paper's Table 1): the searched keys' values (every
    algorithm key for an algorithm without a search), read from a run's resolved config;
    where the search picked them, the rule that picked them and the base config's values
    (the paper's Table 1) beside them."""
    final = stats["phases"].get("final")
    if final is None:
        return []
    searched = spec.chosen.search is not None and spec.chosen.final.select == "best"
    lines = ["## Selected configs (the paper's Table 1)", ""]
    if searched:
        lines += [*_selection_rule(spec, stats, labels), ""]
        lines += [
            "| algorithm | config | values the search picked | the base config's "
            "(the paper's Table 1) |",
            "|---|---|---|---|",
        ]
    else:
        lines += ["| algorithm | config | base config | values |", "|---|---|---|---|"]
    for name, entry in final["algorithms"].items():
        run = next(
            r
            for r in records
            if r.run.phase == "final"
            and r.run.algorithm == name
            and r.run.config_id == entry["config_id"]
            and r.result is not None
        )
        config = _resolved_config(study_dir / run.run.run_dir / "config.yaml")
        keys = list(spec.algorithms[name].search) or [
            f"algorithm.{k}" for k in config.algorithm if k != "name"
        ]
        values = _values(config, keys)
        if searched:
            base = (
                _values(_base_config(spec, name), keys)
                if spec.algorithms[name].search
                else "(no search: the base config)"
            )
            lines.append(f"| {labels[name]} | {entry['config_id']} | {values} | {base} |")
        else:
            lines.append(
                f"| {labels[name]} | {entry['config_id']} | "
                f"`{spec.algorithms[name].config}` | {values} |"
            )
    return [*lines, ""]


def _selection_rule(spec: StudySpec, stats: dict[str, Any], labels: dict[str, str]) -> list[str]:
    final = spec.chosen.final
    which = "config" if final.top == 1 else f"{final.top} configs"
    text = (
        f"The rule (hexrl's): each algorithm's best {which} by the search's median of the "
        f"paper's metric at the search's horizon ({spec.chosen.search.frames:,} frames), run "
        f"on {final.replications} fresh seeds at {final.frames:,}; the first of them is "
        "reported, so the runs compared did not also choose it. The paper's rule differs by "
        "experiment: open loop (§4.1) it runs its search's best 4 on the long horizon and "
        'reports "the single best performing configuration on the long horizon", chosen by '
        'the runs it reports; closed loop (§4.2) it takes "the best-performing configuration" '
        'of the search, as hexrl does (docs/study.md, "Which config is reported").'
    )
    picks = []
    configs = stats["phases"]["final"].get("configs", {})
    for name, reported in stats["phases"]["final"]["algorithms"].items():
        ours, u = reported["config_id"], suffix(spec.fitness(name)[1])
        values = {c: finite(v) for c, v in configs.get(name, {}).items()}
        n = len(values.get(ours, []))
        # Configs with as many finished runs as the reported one (a growing study's others
        # are partial), each by its median.
        medians = {c: float(np.median(v)) for c, v in values.items() if n and len(v) == n}
        if len(medians) < 2:
            continue
        best = max(sorted(medians), key=lambda c: medians[c])
        picks.append(
            f"{labels[name]} {best} ({medians[best]:.3f}{u}"
            + ("" if best == ours else f"; the reported {ours}: {medians[ours]:.3f}{u}")
            + f"; of {len(medians)}, n = {n} each)"
        )
    if picks:
        text += (
            " By the open-loop rule, the best of these finalists by their medians of the "
            f"paper's metric at {stats['phases']['final']['horizon']:,} frames (chosen by "
            "the runs it then reports) would be: " + "; ".join(picks) + "."
        )
    return [text]


def _resolved_config(path: Path) -> Any:
    import yaml
    from omegaconf import OmegaConf

    return OmegaConf.create(yaml.safe_load(path.read_text()))


def _base_config(spec: StudySpec, name: str) -> Any:
    """An algorithm's base config file as the study's runs resolve it (no overrides)."""
    from dataclasses import asdict

    from omegaconf import OmegaConf

    from hexrl.config import load_config

    return OmegaConf.create(asdict(load_config(spec.base_config(name), [])))


def _values(config: Any, keys: list[str]) -> str:
    from omegaconf import OmegaConf

    return ", ".join(f"`{k}` = {_value(OmegaConf.select(config, k))}" for k in keys)


def _marks_text(stats: dict[str, Any]) -> str:
    """The search's marks, as the figure's caption names them: the logged frames nearest a
    quarter, half and all of its horizon (fewer where the log grid is coarse)."""
    search = stats["phases"].get("search")
    if search is None:
        return ""
    marks = [f"{f:,}" for f in search["configs"]["frames"]]
    listed = ", ".join(marks[:-1]) + " and " + marks[-1] if len(marks) > 1 else marks[0]
    coarse = "" if len(marks) == 3 else f" ({len(marks)} distinct on this log grid)"
    return (
        f"{listed} frames, the logged frames nearest a quarter, half and all of its horizon{coarse}"
    )


def _search_lines(stats: dict[str, Any], labels: dict[str, str]) -> list[str]:
    search = stats["phases"].get("search")
    if search is None:
        return [
            "## Search",
            "",
            "This budget runs no search: the final phase runs the configs the paper selected.",
            "",
        ]
    lines = [
        "## Search",
        "",
        f"Horizon {search['horizon']:,} frames; per-config medians of the "
        "paper's metric at the frames given, best first.",
        "",
    ]
    for name, entry in search["configs"]["algorithms"].items():
        configs = sorted(entry["configs"], key=lambda c: -(c["medians"][-1] or -math.inf))
        shown = (
            ""
            if len(configs) <= SEARCH_ROWS
            else f"; the best {SEARCH_ROWS} shown, stats.json holds every one"
        )
        lines += [
            f"**{labels[name]}** (`{entry['metric']}`, {len(configs)} configs{shown}):",
            "",
            "| config | values | "
            + " | ".join(f"{f:,}" for f in search["configs"]["frames"])
            + " |",
            "|---|---|" + "---:|" * len(search["configs"]["frames"]),
        ]
        for c in configs[:SEARCH_ROWS]:
            values = ", ".join(f"{k}={_value(v)}" for k, v in c["params"].items()) or "(base)"
            lines.append(
                f"| {c['config_id']} | {values} | "
                + " | ".join(number(m) for m in c["medians"])
                + " |"
            )
        lines.append("")
    return lines


def _environment_lines(spec: StudySpec, records: list[RunRecord]) -> list[str]:
    seeds = sorted({r.run.seed for r in records})
    finished = [r.result for r in records if r.result is not None]
    return [
        "## Seeds, versions, hardware",
        "",
        f"- Study seed {spec.seed}; run seeds {seeds[0]}-{seeds[-1]} ({len(seeds)} distinct)."
        if seeds
        else "- No runs.",
        *machine.describe([r.get("machine") for r in finished]),
        "",
    ]
