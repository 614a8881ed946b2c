"""The study plan: seeded sampling from the paper's search spaces, whole steps, fresh seeds."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hexrl.study import load_spec
from hexrl.study.plan import (
    BASE,
    Plan,
    plan_final,
    plan_search,
    sample,
    sample_configs,
    whole_steps,
)
from hexrl.study.spec import SearchParam

SPECS = Path(__file__).parents[2] / "configs" / "study"
OPEN = SPECS / "open_loop.yaml"


def test_a_spec_and_a_seed_give_the_same_configs():
    spec = load_spec(SPECS / "open_loop.yaml", ["budget=paper"])
    first = sample_configs(spec, "ppo", 5)
    assert sample_configs(spec, "ppo", 5) == first
    assert sample_configs(spec, "ppo", 3) == first[:3]  # more samples extend, not reshuffle
    other = load_spec(SPECS / "open_loop.yaml", ["budget=paper", "seed=1"])
    assert sample_configs(other, "ppo", 5) != first
    assert sample_configs(spec, "random_search", 7) == [{}]  # no search space: the base only


def test_ppo_samples_follow_the_papers_distributions():
    spec = load_spec(SPECS / "open_loop.yaml", ["budget=paper"])
    configs = sample_configs(spec, "ppo", 4000)
    lr = np.array([c["algorithm.learning_rate"] for c in configs])
    clip = np.array([c["algorithm.clip_epsilon"] for c in configs])
    entropy = np.array([c["algorithm.entropy_coeff"] for c in configs])
    batch = np.array([c["algorithm.frames_per_batch"] for c in configs])
    assert lr.min() >= 5e-5 and lr.max() <= 1e-2
    # Log-uniform: the median of the logs sits at the middle of the log range.
    assert np.median(np.log(lr)) == pytest.approx((math.log(5e-5) + math.log(1e-2)) / 2, abs=0.1)
    assert clip.min() >= 0.05 and clip.max() <= 0.4
    assert (entropy == 0).mean() == pytest.approx(0.75, abs=0.03)
    nonzero = entropy[entropy > 0]
    assert nonzero.min() >= 1e-4 and nonzero.max() <= 1e-2
    assert set(batch.tolist()) == {k * 1024 for k in range(2, 33)}
    hidden = {tuple(c["algorithm.hidden"]) for c in configs}
    assert len(hidden) == 8


def test_sampled_batches_tie_the_envs_and_make_valid_run_configs():
    spec = load_spec(
        SPECS / "closed_loop.yaml", ["budget=paper", "budgets.paper.search.configs.ppo=6"]
    )
    runs = [r for r in plan_search(spec).runs if r.algorithm == "ppo"]
    assert len(runs) == 6 * 3 and len({r.config_id for r in runs}) == 6
    for run in runs:
        config = run.config(Path("/tmp/study"))
        batch = config.algorithm.frames_per_batch
        assert batch in (16384, 32768, 65536) and config.env.num_envs == batch // 512
        assert config.algorithm.learning_rate == run.params["algorithm.learning_rate"]
        assert config.total_frames == whole_steps(533_000_000, batch, batch)
        assert config.total_frames <= 533_000_000 < config.total_frames + batch
        assert config.run_dir == f"/tmp/study/search/ppo/{run.config_id}/seed{run.seed}"
        assert config.evaluation.every == config.log.elites_every == 19_980_000


def test_the_final_phase_runs_fresh_seeds():
    spec = load_spec(SPECS / "open_loop.yaml")
    search = plan_search(spec)
    plan = plan_final(spec, search, {"ppo": ["c001"], "map_elites": ["c000"]})
    search_seeds = {r.seed for r in plan.phase("search")}
    final = plan.phase("final")
    assert {r.seed for r in final}.isdisjoint(search_seeds) and len(final) == 4
    params = {r.config_id: r.params for r in search.runs if r.algorithm == "ppo"}
    assert all(r.params == params["c001"] for r in final if r.algorithm == "ppo")
    assert Plan.from_json(plan.to_json()).runs == plan.runs


def test_laptop_runs_spend_whole_steps_up_to_the_same_horizon():
    spec = load_spec(SPECS / "open_loop.yaml", ["budget=laptop"])
    plan = plan_final(spec, plan_search(spec), {n: [BASE] for n in spec.algorithms})
    frames = {r.algorithm: r.total_frames for r in plan.runs}
    # MAP-Elites: 2 x 200 random genomes then generations of 200; PPO: batches of 32 Ki.
    assert frames == {"map_elites": 2_997_000, "random_search": 2_997_000, "ppo": 91 * 32768}
    assert sorted(r.seed for r in plan.runs if r.algorithm == "ppo") == list(range(10))


def test_int_uniform_and_zero_probability():
    rng = np.random.default_rng(0)
    param = SearchParam(kind="int_uniform", low=2, high=4, unit=10)
    assert {sample(param, rng) for _ in range(200)} == {20, 30, 40}
    param = SearchParam(kind="uniform", low=1, high=2, zero_probability=1.0)
    assert sample(param, rng) == 0.0


@pytest.mark.parametrize("budget", ["smoke", "laptop"])
def test_the_uncertain_qd_study_re_evaluates_every_run_at_its_end(budget):
    spec = load_spec(SPECS / "closed_loop_uqd.yaml", [f"budget={budget}"])
    assert spec.registered("map_elites_sampling") == "map_elites"
    assert {e.metrics.corrected for e in spec.algorithms.values()} == {"corrected/fitness"}
    plan = plan_final(spec, plan_search(spec), {n: [BASE] for n in spec.algorithms})
    samples = spec.chosen.reevaluation
    for run in plan.runs:
        assert f"reevaluation.every={run.total_frames}" in run.overrides  # once, at the end
        assert f"reevaluation.samples={samples}" in run.overrides
    sampling = [r for r in plan.runs if r.algorithm == "map_elites_sampling"]
    assert all(any(o.startswith("algorithm.samples=") for o in r.overrides) for r in sampling)
    frames = {r.algorithm: r.total_frames for r in plan.runs}
    assert frames["map_elites"] == frames["map_elites_sampling"]  # equal training frames


def test_spec_overrides_reach_every_run_and_no_reevaluation_leaves_no_corrected_view():
    spec = load_spec(
        SPECS / "closed_loop_uqd.yaml", ["budget=smoke", "overrides=[env.reset_noise_scale=0]"]
    )
    plan = plan_final(spec, plan_search(spec), {n: [BASE] for n in spec.algorithms})
    assert all("env.reset_noise_scale=0" in r.overrides for r in plan.runs)
    plain = load_spec(SPECS / "closed_loop.yaml", ["budget=laptop_search"])
    assert {e.metrics.corrected for e in plain.algorithms.values()} == {None}
    plan = plan_final(plain, plan_search(plain), {n: [BASE] for n in plain.algorithms})
    assert not any(o.startswith("reevaluation.") for r in plan.runs for o in r.overrides)


def test_a_grown_final_phase_adds_runs_and_keeps_the_planned_ones(tmp_path):
    import dataclasses

    from hexrl.study.state import StudyError, extend_final

    spec = load_spec(OPEN, ["budget=laptop_search", f"study_dir={tmp_path}"])
    search = plan_search(spec)
    plan = plan_final(spec, search, {"ppo": ["c008"], "map_elites": ["c003"]})
    grown = dataclasses.replace(spec.chosen.final, top=2, replications=11)
    spec2 = dataclasses.replace(
        spec, budgets={**spec.budgets, spec.budget: dataclasses.replace(spec.chosen, final=grown)}
    )
    selected = {"ppo": ["c008", "c006"], "map_elites": ["c003", "c000"]}
    extended = extend_final(spec2, tmp_path, plan, selected)
    assert extended.runs[: len(plan.runs)] == plan.runs
    added = extended.runs[len(plan.runs) :]
    assert len(added) == 2 * 11 + 2 * 1  # two new finalists, and an 11th seed of the first two
    assert {r.config_id for r in added} == {"c008", "c006", "c003", "c000"}
    assert extended.selected == selected
    assert extend_final(spec, tmp_path, plan, {"ppo": ["c008"], "map_elites": ["c003"]}) is plan
    fewer = dataclasses.replace(spec.chosen.final, replications=9)
    spec3 = dataclasses.replace(
        spec, budgets={**spec.budgets, spec.budget: dataclasses.replace(spec.chosen, final=fewer)}
    )
    with pytest.raises(StudyError, match="final run final/ppo/c008/seed11 is not one the spec"):
        extend_final(spec3, tmp_path, plan, {"ppo": ["c008"], "map_elites": ["c003"]})
    # A selection that would change the reported config (the first) is refused.
    with pytest.raises(StudyError, match=r"ranks ppo's configs \['c006', 'c008'\]"):
        extend_final(spec2, tmp_path, plan, {"ppo": ["c006", "c008"], "map_elites": ["c003"]})


def test_a_grown_final_phase_refuses_a_base_config_that_changes_a_finished_run(tmp_path):
    import dataclasses
    import json

    from hexrl.config import config_to_yaml
    from hexrl.study.state import StudyError, extend_final

    specs = tmp_path / "specs"
    (specs / "ppo").mkdir(parents=True)
    base = specs / "ppo" / "open_loop.yaml"
    base.write_text((SPECS.parent / "ppo" / "open_loop.yaml").read_text())
    text = OPEN.read_text().replace("config: ../ppo/", f"config: {specs}/ppo/")
    (specs / "study.yaml").write_text(text.replace("config: ../", f"config: {SPECS.parent}/"))
    spec = load_spec(specs / "study.yaml", ["budget=laptop_search", f"study_dir={tmp_path}"])
    plan = plan_final(spec, plan_search(spec), {"ppo": ["c008"], "map_elites": ["c003"]})
    finished = plan.phase("final")[0]
    (tmp_path / finished.run_dir).mkdir(parents=True)
    (tmp_path / finished.run_dir / "config.yaml").write_text(
        config_to_yaml(finished.config(tmp_path))
    )
    (tmp_path / finished.run_dir / "result.json").write_text(json.dumps({"frames": 0}))
    grown = dataclasses.replace(spec.chosen.final, top=2)
    spec2 = dataclasses.replace(
        spec, budgets={**spec.budgets, spec.budget: dataclasses.replace(spec.chosen, final=grown)}
    )
    selected = {"ppo": ["c008", "c006"], "map_elites": ["c003", "c000"]}
    base.write_text(base.read_text() + "# a comment changes the file, not the runs\n")
    assert len(extend_final(spec2, tmp_path, plan, selected).runs) > len(plan.runs)
    base.write_text(base.read_text().replace("gamma: 0.99", "gamma: 0.98"))
    with pytest.raises(StudyError, match=r"ppo/open_loop.yaml changed since .* gives final/ppo"):
        extend_final(spec2, tmp_path, plan, selected)


@pytest.mark.parametrize("name", sorted(p.stem for p in SPECS.glob("*.yaml")))
def test_every_shipped_budget_plans_runs_whose_configs_validate(name, tmp_path):
    """Each packaged spec at each of its budgets, one sampled config per searched algorithm:
    its search runs and a final phase of it (of the base where nothing is searched) make valid
    run configs, with the budget's overrides applied (few of them run end to end in tests)."""
    budgets = load_spec(SPECS / f"{name}.yaml").budgets
    for budget, entry in budgets.items():
        # One config per searched algorithm: the others differ in sampled values alone.
        one = [
            f"budgets.{budget}.search.configs.{a}=1"
            for a in (entry.search.configs if entry.search else ())
        ]
        spec = load_spec(SPECS / f"{name}.yaml", [f"budget={budget}", *one])
        search = plan_search(spec)
        first = {a: [r.config_id for r in search.runs if r.algorithm == a][:1] or [BASE]
                 for a in spec.algorithms}  # fmt: skip
        plan = plan_final(spec, search, first)
        seen = set()
        for run in plan.runs:
            if (run.phase, run.algorithm) in seen:
                continue  # the seeds of one config differ in the seed alone
            seen.add((run.phase, run.algorithm))
            config = run.config(tmp_path)
            assert config.total_frames == run.total_frames, (budget, run.run_dir)
            name_of = spec.algorithms[run.algorithm].algorithm or run.algorithm
            assert config.algorithm.name == name_of, (budget, run.run_dir)
        assert {a for _, a in seen} == set(spec.algorithms), budget
