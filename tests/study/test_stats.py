"""The study's statistics against scipy computed directly, and their small-n limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as st

from hexrl.study.plan import Run
from hexrl.study.results import RunRecord
from hexrl.study.stats import frame_grid, mann_whitney, median_difference, summary, wilcoxon

A = [2.1, 2.5, 1.9, 3.0, 2.8, 2.2, 2.6, 2.4]
B = [1.0, 1.6, 1.2, 2.0, 0.9, 1.4, 2.7, 1.1]


def test_wilcoxon_is_scipys_with_the_exact_limit_and_rank_biserial():
    w = wilcoxon(A, B)
    reference = st.wilcoxon(A, B)
    assert (w["n"], w["statistic"], w["p"]) == (8, reference.statistic, reference.pvalue)
    assert w["min_p"] == 2 / 2**8
    d = np.subtract(A, B)
    ranks = st.rankdata(np.abs(d))
    assert w["rank_biserial"] == pytest.approx(
        (ranks[d > 0].sum() - ranks[d < 0].sum()) / ranks.sum()
    )
    # Unpaired (NaN) replications drop out of the pairs.
    assert wilcoxon([*A, math.nan], [*B, 1.0])["n"] == 8
    assert wilcoxon([1.0, 2.0], [1.0, 2.0])["p"] == 1.0  # every pair tied
    # Tied pairs drop out of the test, so they don't lower the smallest p.
    tied = wilcoxon([1.0, 2.0, 3.0, 4.0], [1.0, 2.0, 0.0, 0.0])
    assert (tied["n"], tied["n_nonzero"], tied["min_p"]) == (4, 2, 0.5)


def test_mann_whitney_is_scipys_with_vargha_delaney_a():
    u = mann_whitney(A, B)
    reference = st.mannwhitneyu(A, B, alternative="two-sided")
    assert (u["u"], u["p"]) == (reference.statistic, reference.pvalue)
    assert u["a12"] == reference.statistic / 64
    separated = st.mannwhitneyu(range(8), range(8, 16), alternative="two-sided").pvalue
    assert u["min_p"] == separated and u["p"] >= separated
    assert mann_whitney([3.0, 4.0], [1.0, 2.0])["a12"] == 1.0
    assert mann_whitney([1.0], [])["p"] is not None and math.isnan(mann_whitney([1.0], [])["p"])


def test_median_difference_has_a_reproducible_bootstrap_interval():
    d = median_difference(A, B, seed=3)
    assert d["value"] == pytest.approx(np.median(A) - np.median(B))
    assert d["ci_low"] <= d["value"] <= d["ci_high"]
    assert median_difference(A, B, seed=3) == d
    assert median_difference(A, B, seed=4) != d


def test_summary_and_the_grid():
    s = summary([3.0, math.nan, 1.0, 2.0, 4.0])
    assert (s["median"], s["q1"], s["q3"], s["n"]) == (2.5, 1.75, 3.25, 4)
    assert summary([math.nan])["n"] == 0
    assert frame_grid(300, 1000) == [300, 600, 900, 1000]


def test_a_runs_value_at_f_is_its_last_logged_value_at_or_before_f():
    run = Run("final", "ppo", "base", {}, [], 0, 100, 1)
    record = RunRecord(run, {"m": (np.array([10, 20, 30]), np.array([1.0, 2.0, 3.0]))})
    assert math.isnan(record.value_at("m", 9))
    assert [record.value_at("m", f) for f in (10, 19, 20, 35)] == [1.0, 1.0, 2.0, 3.0]
    assert math.isnan(record.value_at("other", 30))
