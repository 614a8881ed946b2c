"""Each claim kind's verdict from statistics of hand-made runs: every kind is shown supported,
then flipped (contradicted, or not shown) by a case that should flip it."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats as st

from hexrl.config import ConfigError
from hexrl.study.claims import ALPHA, KINDS, holm, judge
from hexrl.study.plan import Run
from hexrl.study.results import RunRecord
from hexrl.study.spec import Claim, load_spec
from hexrl.study.stats import mann_whitney, study_stats

SPECS = Path(__file__).parents[2] / "configs" / "study"
SPEC = load_spec(SPECS / "closed_loop.yaml", ["budget=laptop"])
HORIZON = SPEC.chosen.final.frames  # 1,998,000
EVERY = SPEC.chosen.log_every  # 333,000: a grid of 6 frames
GRID = [*range(EVERY, HORIZON, EVERY), HORIZON]
METRIC = {"map_elites": "train/best_distance", "ppo": "train/distance_mean"}
LABELS = {"map_elites": "MAP-Elites", "ppo": "PPO", "random_search": "random search"}


def _run(
    algorithm: str,
    seed: int,
    curve,
    *,
    phase="final",
    config="base",
    params=None,
    elites=None,
    frames=None,
) -> RunRecord:
    """A finished run whose paper metric is `curve` (one value per grid frame, or per
    `frames`)."""
    frames = GRID if frames is None else frames
    run = Run(phase, algorithm, config, params or {}, [], seed, frames[-1], 1)
    series = {METRIC[algorithm]: (np.asarray(frames, dtype=np.int64), np.asarray(curve, float))}
    return RunRecord(run, series, elites or [], {"frames": frames[-1]})


def _final(me: list[list[float]], ppo: list[list[float]], **kwargs) -> dict:
    records = [_run("map_elites", i, c) for i, c in enumerate(me)]
    records += [_run("ppo", 100 + i, c) for i, c in enumerate(ppo)]
    return study_stats(SPEC, records, {"map_elites": ["base"], "ppo": ["base"]})


def _flat(values: list[float]) -> list[list[float]]:
    return [[v] * len(GRID) for v in values]


def _verdict(kind: str, stats: dict, **fields) -> str:
    claim = Claim(kind=kind, a=fields.pop("a", "map_elites"), b=fields.pop("b", "ppo"), **fields)
    return judge(claim, stats, LABELS).outcome


HIGH = [3.0 + 0.1 * i for i in range(10)]
LOW = [1.0 + 0.1 * i for i in range(10)]


def test_greater_is_decided_by_mann_whitney_at_alpha():
    assert _verdict("greater", _final(_flat(HIGH), _flat(LOW))) == "supported"
    assert _verdict("greater", _final(_flat(LOW), _flat(HIGH))) == "contradicted"
    mixed = [v + (0.05 if i % 2 else 0) for i, v in enumerate(LOW)]
    assert _verdict("greater", _final(_flat(LOW), _flat(mixed))) == "not shown"
    # 3 and 3 runs: no two-sided Mann-Whitney p falls below 0.05 (exact minimum 0.1).
    assert _verdict("greater", _final(_flat(HIGH[:3]), _flat(LOW[:3]))) == "not testable"


def test_narrower_is_a_brown_forsythe_test_not_a_description():
    tight = [2.0 + 0.01 * i for i in range(10)]
    wide = [1.0 + 0.4 * i for i in range(10)]
    assert _verdict("narrower", _final(_flat(tight), _flat(wide))) == "supported"
    assert _verdict("narrower", _final(_flat(wide), _flat(tight))) == "contradicted"
    # The committed open-loop study's case: IQRs of 0.325 vs 0.162 m, but p = 0.11 / 0.16.
    near = [2.0 + 0.05 * i for i in range(10)]
    nearer = [2.0 + 0.04 * i for i in range(10)]
    stats = _final(_flat(near), _flat(nearer))
    assert st.levene(near, nearer, center="median").pvalue >= ALPHA
    assert _verdict("narrower", stats) == "not shown"


def test_first_above_tests_the_first_values_against_the_threshold():
    above = [[v] + [v + 1] * (len(GRID) - 1) for v in HIGH]
    below = [[v] + [v + 3] * (len(GRID) - 1) for v in LOW]
    assert _verdict("first_above", _final(above, _flat(LOW)), threshold=1.5) == "supported"
    assert _verdict("first_above", _final(below, _flat(LOW)), threshold=2.5) == "contradicted"
    # The threshold inside the first values: not shown.
    assert _verdict("first_above", _final(above, _flat(LOW)), threshold=3.45) == "not shown"


def _with_elites(counts: list[int]) -> dict:
    """MAP-Elites runs whose archive holds `counts[i]` elites above 1.5 m at every grid frame,
    against PPO runs of median 1.45 m."""
    records = []
    for i, c in enumerate(counts):
        fitness = np.sort(np.r_[np.full(c, 2.0), np.full(50, 1.0)])[::-1]
        elites = [(f, fitness) for f in GRID]
        records.append(_run("map_elites", i, [2.0] * len(GRID), elites=elites))
    records += [_run("ppo", 100 + i, [v] * len(GRID)) for i, v in enumerate(LOW)]
    return study_stats(SPEC, records, {"map_elites": ["base"], "ppo": ["base"]})


def test_elites_above_needs_the_counts_between_both_bounds():
    inside = [5, 6, 8, 9, 10, 12, 7, 11, 13, 6]
    assert _verdict("elites_above", _with_elites(inside), low=3, high=25) == "supported"
    # The paper's upper bound counts: archives with 40-49 elites above are not 3 to 25.
    many = [40 + i for i in range(10)]
    assert _verdict("elites_above", _with_elites(many), low=3, high=25) == "contradicted"
    assert _verdict("elites_above", _with_elites([0] * 10), low=3, high=25) == "contradicted"


def _ramp(start: float, stop: float, jitter: float) -> list[float]:
    return list(np.linspace(start, stop, len(GRID)) + jitter)


def test_overtakes_needs_b_ahead_early_and_a_ahead_at_the_horizon():
    slow = [_ramp(0.0, 7.0, 0.01 * i) for i in range(10)]
    quick = [[4.0 + 0.01 * i] + [5.0 + 0.01 * i] * (len(GRID) - 1) for i in range(10)]
    stats = _final(slow, quick)
    claim = Claim(kind="overtakes", a="map_elites", b="ppo")
    verdict = judge(claim, stats, LABELS)
    assert verdict.outcome == "supported"
    cross = next(f for f, x in zip(GRID, np.linspace(0.0, 7.0, len(GRID)), strict=True) if x > 5.1)
    assert f"The medians cross at {cross:,} frames." in verdict.text
    # a ahead from the start: b did not ascend quicker.
    assert _verdict("overtakes", _final(_flat(HIGH), _flat(LOW))) == "contradicted"
    assert _verdict("overtakes", _final(quick, slow)) == "contradicted"


def test_improves_longer_compares_the_late_gains():
    late = [_ramp(1.0, 3.0, 0.01 * i) for i in range(10)]
    early = [[1.0 + 0.01 * i] + [2.0 + 0.01 * i] * (len(GRID) - 1) for i in range(10)]
    assert _verdict("improves_longer", _final(late, early)) == "supported"
    assert _verdict("improves_longer", _final(early, late)) == "contradicted"


def test_fewer_drops_counts_falls_larger_than_the_threshold():
    steady = [_ramp(1.0, 2.0, 0.01 * i) for i in range(10)]
    shaky = [[1.0, 1.5, 1.0, 1.6, 1.1 + 0.01 * i, 1.7] for i in range(10)]
    assert _verdict("fewer_drops", _final(steady, shaky), threshold=0.2) == "supported"
    assert _verdict("fewer_drops", _final(shaky, steady), threshold=0.2) == "contradicted"
    # Falls of 0.5 m are not drops of more than 1 m.
    assert _verdict("fewer_drops", _final(steady, shaky), threshold=1.0) == "not shown"


SEARCH = load_spec(SPECS / "closed_loop.yaml", ["budget=paper"])


def _search(medians: dict[str, list[float]], batches: list[int] | None = None) -> dict:
    """Search records: config k of each algorithm has 2 replications at medians[alg][k]."""
    frames = SEARCH.chosen.search.frames
    grid = [*range(SEARCH.chosen.log_every, frames, SEARCH.chosen.log_every), frames]
    records = []
    for name, values in medians.items():
        for k, v in enumerate(values):
            params = {"algorithm.frames_per_batch": batches[k]} if batches and name == "ppo" else {}
            for seed in range(2):
                records.append(
                    _run(
                        name,
                        seed,
                        [v] * len(grid),
                        phase="search",
                        config=f"c{k:03d}",
                        params=params,
                        frames=grid,
                    )
                )
    return study_stats(SEARCH, records, {})


def test_narrower_configs_tests_the_spread_of_the_search_medians():
    tight = [6.0 + 0.01 * k for k in range(12)]
    wide = [1.0 + 0.5 * k for k in range(12)]
    assert _verdict("narrower_configs", _search({"map_elites": tight, "ppo": wide})) == (
        "supported"
    )
    assert _verdict("narrower_configs", _search({"map_elites": wide, "ppo": tight})) == (
        "contradicted"
    )
    # Without a search phase the claim says it can't be tested.
    assert _verdict("narrower_configs", _final(_flat(HIGH), _flat(LOW))) == "not testable"


def test_increases_with_correlates_a_param_with_the_config_medians():
    batches = [16384, 32768, 65536] * 4
    rising = [1.0 + b / 65536 + 0.01 * k for k, b in enumerate(batches)]
    falling = [3.0 - b / 65536 + 0.01 * k for k, b in enumerate(batches)]
    fields = {"a": "ppo", "param": "algorithm.frames_per_batch"}
    assert _verdict("increases_with", _search({"ppo": rising}, batches), **fields) == "supported"
    assert _verdict("increases_with", _search({"ppo": falling}, batches), **fields) == (
        "contradicted"
    )


def test_all_below_corrects_for_every_finalist_with_holm():
    records = [_run("map_elites", i, [v] * len(GRID)) for i, v in enumerate(HIGH)]
    for k, shift in enumerate((0.0, 0.5, 2.5)):
        records += [
            _run("ppo", 100 + 10 * k + i, [v + shift] * len(GRID), config=f"c{k:03d}")
            for i, v in enumerate(LOW)
        ]
    selected = {"map_elites": ["base"], "ppo": ["c000", "c001", "c002"]}
    stats = study_stats(SPEC, records, selected)
    # The third finalist (medians 3.95 vs 3.45) is above MAP-Elites: contradicted.
    assert _verdict("all_below", stats) == "contradicted"
    below = study_stats(SPEC, [r for r in records if r.run.config_id != "c002"], selected)
    assert _verdict("all_below", below) == "supported"
    # One finalist only: the budget takes none from a search.
    assert _verdict("all_below", _final(_flat(HIGH), _flat(LOW))) == "not testable"


def test_holm_is_the_step_down_correction():
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm([0.5, 0.001]) == pytest.approx([0.5, 0.002])


def test_mann_whitney_is_exact_without_ties():
    u = mann_whitney(HIGH, LOW)
    assert u["method"] == "exact"
    assert u["min_p"] == pytest.approx(2 / math.comb(20, 10))  # 1.1e-5, not the normal 1.8e-4
    tied = mann_whitney([1.0, 1.0, 2.0], [0.0, 0.0, 1.0])
    assert tied["method"] == "asymptotic"


def test_every_claim_kind_is_documented_and_checked_by_the_spec(tmp_path):
    assert set(KINDS) >= {
        "greater",
        "narrower",
        "first_above",
        "elites_above",
        "overtakes",
        "improves_longer",
        "fewer_drops",
        "narrower_configs",
        "increases_with",
        "all_below",
        "tips_over_more",
    }
    assert all(k.doc for k in KINDS.values())
    spec = tmp_path / "spec.yaml"
    text = (
        (SPECS / "closed_loop.yaml")
        .read_text()
        .replace("  - kind: narrower\n", "  - kind: fewer_drops\n", 1)
    )
    spec.write_text(text.replace("../", str(SPECS.parent) + "/"))
    with pytest.raises(ConfigError, match=r"claims\[\d\]: kind 'fewer_drops' needs threshold"):
        load_spec(spec)


def test_tips_over_more_compares_the_fractions_upside_down():
    def stats(ppo_up: list[float], me_up: list[float]) -> dict:
        records = [_run("map_elites", i, [2.0] * len(GRID)) for i in range(10)]
        records += [_run("ppo", 100 + i, [1.0] * len(GRID)) for i in range(10)]
        for r, up in zip(records, me_up + ppo_up, strict=True):
            r.result["final_up"] = up
        return study_stats(SPEC, records, {"map_elites": ["base"], "ppo": ["base"]})

    flipped, upright = [-0.9] * 8 + [0.9] * 2, [0.95] * 10
    fields = {"a": "ppo", "b": "map_elites"}
    assert _verdict("tips_over_more", stats(flipped, upright), **fields) == "supported"
    assert _verdict("tips_over_more", stats(upright, flipped), **fields) == "contradicted"
    assert _verdict("tips_over_more", stats([-0.9] + [0.9] * 9, upright), **fields) == "not shown"
    assert _verdict("tips_over_more", _final(_flat(HIGH), _flat(LOW)), **fields) == "not testable"


def test_a_verdict_writes_the_studys_unit_after_its_numbers():
    stats = _final(_flat(HIGH), _flat(LOW))
    claim = Claim(kind="greater", a="map_elites", b="ppo")
    metres = judge(claim, stats, LABELS, unit="m").text
    assert f"MAP-Elites {np.median(HIGH):.3f} m (`" in metres
    # a Gymnasium return has no unit: no stray "m" after its numbers
    bare = judge(claim, stats, LABELS).text
    assert f"MAP-Elites {np.median(HIGH):.3f} (`" in bare
    assert " m " not in bare and " m," not in bare
