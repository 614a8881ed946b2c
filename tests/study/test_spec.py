"""Study specs: the shipped ones load at every budget, bad input is a clear error."""

from __future__ import annotations

from pathlib import Path

import pytest

from hexrl.config import ConfigError
from hexrl.study import load_spec

SPECS = Path(__file__).parents[2] / "configs" / "study"
OPEN = SPECS / "open_loop.yaml"


@pytest.mark.parametrize("budget", ["smoke", "laptop", "laptop_search", "paper"])
@pytest.mark.parametrize("name", ["open_loop", "closed_loop"])
def test_shipped_specs_load_at_every_budget(name, budget):
    spec = load_spec(SPECS / f"{name}.yaml", [f"budget={budget}"])
    assert spec.name == name and spec.budget == budget
    assert set(spec.algorithms) == {"map_elites", "ppo", "random_search"}
    for algorithm in spec.algorithms:
        base = spec.base_config(algorithm)
        assert base.is_file() and base.parent.name == algorithm and base.stem == name


def test_overrides_set_seed_budget_and_study_dir(tmp_path):
    spec = load_spec(OPEN, ["budget=laptop", "seed=1", f"study_dir={tmp_path}"])
    assert (spec.budget, spec.seed, spec.resolved_dir()) == ("laptop", 1, tmp_path)
    assert load_spec(OPEN).resolved_dir() == Path("studies/open_loop-smoke")


def _edited(tmp_path, old: str, new: str) -> Path:
    text = OPEN.read_text()
    assert old in text
    path = tmp_path / "spec.yaml"
    # Base configs are relative to the spec file: point them at the shipped ones.
    path.write_text(text.replace(old, new).replace("config: ../", f"config: {SPECS.parent}/"))
    return path


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        (
            "  ppo:\n    config:",
            "  ppo:\n    confg: x\n    config:",
            "unknown key 'algorithms.ppo.confg'; did you mean 'algorithms.ppo.config'?",
        ),
        ("  random_search:\n", "  random_serch:\n", "did you mean 'random_search'?"),
        (
            "{kind: uniform, low: 0.0, high: 0.5}",
            "{kind: uniform, low: 0.5, high: 0.5}",
            "algorithms.map_elites.search.algorithm.mutation_rate: the range [0.5, 0.5] is "
            "empty or inverted",
        ),
        (
            "{kind: log_uniform, low: 0.05, high: 0.4}",
            "{kind: log_uniform, low: 0.4, high: 0.05}",
            "the range [0.4, 0.05] is empty or inverted",
        ),
        (
            "algorithm.bins: {kind: choice, values: [4, 5]}",
            "algorithm.bins: {kind: choice}",
            "algorithms.map_elites.search.algorithm.bins.values must list at least one option",
        ),
        ("{kind: uniform, low: 0.0", "{kind: uniformly, low: 0.0", "did you mean 'uniform'?"),
        (
            "budget: smoke",
            "budget: tiny",
            "budget must be one of ['smoke', 'laptop', 'laptop_search', 'paper']",
        ),
    ],
)
def test_bad_specs_name_the_file_and_the_key(tmp_path, old, new, message):
    path = _edited(tmp_path, old, new)
    with pytest.raises(ConfigError) as error:
        load_spec(path)
    assert str(path) in str(error.value) and message in str(error.value)


def test_a_typo_in_an_override_suggests_the_key():
    with pytest.raises(ConfigError, match=r"override 'budgt=laptop'.*did you mean 'budget'"):
        load_spec(OPEN, ["budgt=laptop"])


def test_a_budget_smaller_than_one_step_is_an_error(tmp_path):
    from hexrl.study.plan import plan_search

    spec = load_spec(OPEN, ["budgets.smoke.search.frames=1000"])
    with pytest.raises(
        ConfigError,
        match=r"budgets.smoke.search.frames is 1,000, smaller than "
        r"one step of map_elites config c000 \(13,320 frames",
    ):
        plan_search(spec)
    spec = load_spec(OPEN, ["budget=laptop", "budgets.laptop.final.frames=30000"])
    from hexrl.study.plan import Plan, plan_final

    with pytest.raises(
        ConfigError,
        match=r"smaller than one step of map_elites config base "
        r"\(133,200 frames",
    ):
        plan_final(spec, Plan(), {"map_elites": ["base"]})


def test_a_searched_config_that_fails_the_run_checks_is_an_error(tmp_path):
    from hexrl.study.plan import plan_search

    path = _edited(
        tmp_path, "{kind: uniform, low: 0.0, high: 0.5}", "{kind: uniform, low: 1.5, high: 2.5}"
    )
    with pytest.raises(ConfigError, match=r"mutation_rate must be in \[0, 1\]"):
        plan_search(load_spec(path))


def test_final_best_needs_a_search_and_searchless_algorithms_take_one_config():
    with pytest.raises(
        ConfigError, match=r"final\.select is 'best' but budgets\.laptop has no search"
    ):
        load_spec(OPEN, ["budget=laptop", "budgets.laptop.final.select=best"])
    with pytest.raises(ConfigError, match=r"algorithms\.random_search has no search space"):
        load_spec(OPEN, ["budgets.smoke.search.configs.random_search=3"])


def test_a_base_config_of_the_other_controller_is_an_error(tmp_path):
    from hexrl.study.plan import plan_search

    path = _edited(tmp_path, "config: ../ppo/open_loop.yaml", "config: ../ppo/closed_loop.yaml")
    with pytest.raises(
        ConfigError, match="runs controller 'closed_loop', the study's is 'open_loop'"
    ):
        plan_search(load_spec(path))


def test_claims_need_their_numbers():
    with pytest.raises(ConfigError, match="kind 'first_above' needs threshold"):
        load_spec(OPEN, ["claims=[{kind: first_above, a: map_elites}]"])
    with pytest.raises(ConfigError, match="kind 'elites_above' needs low"):
        load_spec(OPEN, ["claims=[{kind: elites_above, a: map_elites, b: ppo}]"])


def test_log_every_must_fall_on_map_elites_generations():
    from hexrl.study.plan import plan_search

    spec = load_spec(OPEN, ["budgets.smoke.log_every=10000"])
    with pytest.raises(
        ConfigError,
        match=r"log_every \(10,000\) must be a multiple of a "
        r"map_elites generation \(6,660 frames\)",
    ):
        plan_search(spec)


def test_a_restart_refuses_edited_base_configs(tmp_path):
    import shutil

    from hexrl.study.plan import plan_search
    from hexrl.study.state import StudyError, check_base_configs

    shutil.copytree(SPECS.parent, tmp_path / "configs")
    spec_file = tmp_path / "configs" / "study" / "open_loop.yaml"
    spec = load_spec(spec_file, [f"study_dir={tmp_path / 'study'}"])
    plan = plan_search(spec)
    # A base config outside the package is named relative to the study directory.
    assert {r.base_config for r in plan.runs} == {
        "../configs/map_elites/open_loop.yaml", "../configs/ppo/open_loop.yaml",
        "../configs/random_search/open_loop.yaml",
    }  # fmt: skip
    check_base_configs(tmp_path / "study", plan)  # as planned: fine
    ppo = tmp_path / "configs" / "ppo" / "open_loop.yaml"
    ppo.write_text(ppo.read_text().replace("learning_rate: 2.7175e-3", "learning_rate: 1.0e-3"))
    with pytest.raises(StudyError, match=r"the base configs \[.*ppo/open_loop.yaml'\] changed"):
        check_base_configs(tmp_path / "study", plan)


def test_an_algorithm_from_a_plugin_can_be_studied(tmp_path, monkeypatch):
    plugin = Path(__file__).parents[1] / "data" / "hill_climber.py"
    (tmp_path / "my_hill_climber.py").write_text(plugin.read_text())
    monkeypatch.syspath_prepend(str(tmp_path))
    base = tmp_path / "hill.yaml"
    base.write_text(
        "plugins: [my_hill_climber]\nenv: {controller: open_loop}\n"
        "algorithm: {name: hill_climber}\n"
    )
    text = OPEN.read_text().replace("config: ../", f"config: {SPECS.parent}/")
    text = text.replace(
        f"config: {SPECS.parent}/random_search/open_loop.yaml", f"config: {base}"
    ).replace("random_search", "hill_climber")
    path = tmp_path / "spec.yaml"
    path.write_text(text)
    spec = load_spec(path)
    assert "hill_climber" in spec.algorithms and spec.base_config("hill_climber") == base


def test_a_continued_study_takes_the_specs_claims_and_refuses_other_changes(tmp_path):
    import dataclasses

    import yaml

    from hexrl.study.state import StudyError, check_spec

    spec = load_spec(OPEN, ["budget=laptop"])
    check_spec(tmp_path, spec, "hexrl study open_loop.yaml budget=laptop")
    claims = [*spec.claims, dataclasses.replace(spec.claims[0], kind="fewer_drops", threshold=0.5)]
    check_spec(tmp_path, dataclasses.replace(spec, claims=claims), "another command")
    recorded = yaml.safe_load((tmp_path / "spec.yaml").read_text())
    assert recorded["claims"][-1]["kind"] == "fewer_drops"
    assert recorded["command"] == "hexrl study open_loop.yaml budget=laptop"
    with pytest.raises(StudyError, match=r"keys that differ: \['seed'\]"):
        check_spec(tmp_path, dataclasses.replace(spec, seed=1), "")


def test_the_custom_study_of_docs_study_md_loads_and_plans(tmp_path):
    from hexrl.study.plan import plan_search

    text = (Path(__file__).parents[2] / "docs" / "study.md").read_text()
    block = text.split("## A custom study", 1)[1].split("```yaml\n", 1)[1].split("```", 1)[0]
    (tmp_path / "ant.yaml").write_text(block)
    for budget, runs in (("smoke", 6), ("laptop", 18)):
        spec = load_spec(tmp_path / "ant.yaml", [f"budget={budget}"])
        assert set(spec.algorithms) == {"map_elites", "random_search"}
        assert spec.base_config("map_elites").name == "ant.yaml"
        assert len(plan_search(spec).runs) == runs


def test_metrics_a_spec_leaves_out_come_from_the_env_and_the_algorithm(tmp_path):
    from hexrl.study.results import tracked_metrics

    text = OPEN.read_text()
    for metrics in (
        "    metrics: {paper: train/best_distance, evaluated: eval/distance}\n",
        "    metrics: {paper: train/distance_mean, evaluated: eval/distance}\n",
    ):
        text = text.replace(metrics, "")
    (tmp_path / "spec.yaml").write_text(text.replace("../", f"{SPECS.parent}/"))
    spec = load_spec(tmp_path / "spec.yaml")
    given = load_spec(OPEN)
    for name in ("map_elites", "ppo", "random_search"):
        assert spec.algorithms[name].metrics == given.algorithms[name].metrics, name
        assert spec.fitness(name) == ("distance", "m")
    assert spec.algorithms["ppo"].metrics.paper == "train/distance_mean"
    assert tracked_metrics(spec) == {
        "train/best_distance", "train/distance_mean", "eval/distance",
        "archive/num_elites", "archive/mean_fitness", "archive/qd_score",
        "corrected/num_elites", "corrected/mean_fitness", "corrected/qd_score",
        "corrected/qd_score_loss", "corrected/frames",
    }  # fmt: skip


def test_a_variant_names_its_registered_algorithm_and_its_config_must_run_it(tmp_path):
    spec = SPECS / "closed_loop_uqd.yaml"
    text = spec.read_text().replace("config: ../", f"config: {SPECS.parent}/")
    path = tmp_path / "spec.yaml"
    path.write_text(text.replace("algorithm: map_elites\n", "algorithm: map_elite\n"))
    with pytest.raises(ConfigError, match=r"algorithms.map_elites_sampling.algorithm must be"):
        load_spec(path)
    path.write_text(text.replace("    algorithm: map_elites\n", ""))
    with pytest.raises(ConfigError, match=r"algorithms key must be one of"):
        load_spec(path)
    path.write_text(text.replace("    reevaluation: 2\n", "    reevaluation: 0\n"))
    with pytest.raises(ConfigError, match=r"budgets.smoke.reevaluation must be >= 1 or null"):
        load_spec(path)
    path.write_text(
        text.replace("  map_elites_sampling:\n    algorithm: map_elites\n    config: "
                     f"{SPECS.parent}/map_elites/closed_loop.yaml",
                     "  map_elites_sampling:\n    algorithm: map_elites\n    config: "
                     f"{SPECS.parent}/random_search/closed_loop.yaml")
    )  # fmt: skip
    from hexrl.study.plan import BASE, plan_final, plan_search

    wrong = load_spec(path)
    with pytest.raises(ConfigError, match=r"runs algorithm 'random_search', the entry's is"):
        plan_final(wrong, plan_search(wrong), {n: [BASE] for n in wrong.algorithms})


def test_a_continued_study_may_raise_its_final_top_and_replications_only(tmp_path):
    import dataclasses

    import yaml

    from hexrl.study.spec import spec_to_dict
    from hexrl.study.state import StudyError, check_spec, record_budget

    spec = load_spec(OPEN, ["budget=laptop_search"])
    check_spec(tmp_path, spec, "hexrl study open_loop.yaml budget=laptop_search")

    def final(**changes):
        budget = dataclasses.replace(
            spec.chosen, final=dataclasses.replace(spec.chosen.final, **changes)
        )
        return dataclasses.replace(spec, budgets={**spec.budgets, spec.budget: budget})

    grown = final(top=4, replications=12)
    check_spec(tmp_path, grown, "hexrl study ... (again)")
    recorded = yaml.safe_load((tmp_path / "spec.yaml").read_text())
    assert recorded["budgets"]["laptop_search"]["final"]["top"] == 3  # until its runs are planned
    record_budget(tmp_path, grown)
    recorded = yaml.safe_load((tmp_path / "spec.yaml").read_text())
    assert recorded["budgets"]["smoke"] == spec_to_dict(spec)["budgets"]["smoke"]
    assert recorded["budgets"]["laptop_search"]["final"]["top"] == 4
    assert recorded["budgets"]["laptop_search"]["final"]["replications"] == 12
    assert recorded["command"] == "hexrl study open_loop.yaml budget=laptop_search"
    with pytest.raises(
        StudyError, match=r"keys that differ: \['budgets.laptop_search.final.top'\]"
    ):
        check_spec(tmp_path, final(top=2, replications=12), "")
    with pytest.raises(StudyError, match=r"differ: \['budgets.laptop_search.final.frames'\]"):
        check_spec(tmp_path, final(top=4, replications=12, frames=999_000), "")


def test_a_study_recorded_before_a_spec_key_existed_continues(tmp_path):
    import yaml

    from hexrl.study.state import check_spec

    spec = load_spec(OPEN, ["budget=laptop"])
    check_spec(tmp_path, spec, "hexrl study open_loop.yaml budget=laptop")
    path = tmp_path / "spec.yaml"
    recorded = yaml.safe_load(path.read_text())
    del recorded["overrides"]  # as a spec.yaml written before these keys were added
    for entry in recorded["algorithms"].values():
        del entry["algorithm"]
        del entry["metrics"]["corrected"]
    path.write_text(yaml.safe_dump(recorded, sort_keys=False))
    check_spec(tmp_path, spec, "")  # raises if the defaults did not fill in
