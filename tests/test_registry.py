"""One record per algorithm: a new algorithm, defined and registered outside the package,
runs through a YAML config and `hexrl train`, with no hexrl file touched."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from hexrl.algorithms import Algorithm, get_algorithm, register_algorithm
from hexrl.cli import main
from hexrl.config import ConfigError, load_config

PLUGIN = Path(__file__).parent / "data" / "hill_climber.py"
CONFIG = """
plugins: [my_hill_climber]
seed: 1
total_frames: 3000             # 3 steps of 4 policies x 250 frames
env: {name: ant, controller: closed_loop, num_envs: 4, num_threads: 1}
algorithm: {name: hill_climber, population_size: 4, sigma: 0.3}
evaluation: {every: 1000}
log: {progress: false, tensorboard: false}
"""


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    shutil.copy(PLUGIN, tmp_path / "my_hill_climber.py")
    monkeypatch.syspath_prepend(str(tmp_path))
    (tmp_path / "run.yaml").write_text(CONFIG)
    return tmp_path / "run.yaml"


def test_a_new_algorithm_in_under_50_lines_trains_through_a_config(plugin, tmp_path, capsys):
    assert sum(bool(line.strip()) for line in PLUGIN.read_text().splitlines()) < 50
    run_dir = tmp_path / "run"
    assert main(["train", str(plugin), f"run_dir={run_dir}"]) == 0
    out = capsys.readouterr().out
    assert "3,000 frames" in out and "train/best_distance" in out and "eval/distance" in out
    assert main(["train", "--resume", str(run_dir)]) == 0  # its checkpoint resumes
    assert "already spent" in capsys.readouterr().out
    assert main(["evaluate", str(run_dir)]) == 0
    assert "mean distance" in capsys.readouterr().out
    assert main(["export", str(run_dir), "--format", "state_dict"]) == 0
    assert (run_dir / "policy.state_dict.pt").exists()


def test_its_parameters_are_checked_once_by_its_config(plugin):
    config = load_config(plugin)
    assert get_algorithm("hill_climber").__name__ == "HillClimber"
    assert config.algorithm.sigma == 0.3 and config.algorithm.name == "hill_climber"
    with pytest.raises(ConfigError, match=r"algorithm.sigma must be > 0, got 0"):
        load_config(plugin, ["algorithm.sigma=0"])
    with pytest.raises(ConfigError, match=r"unknown key 'algorithm.sigm'; did you mean"):
        load_config(plugin, ["algorithm.sigm=1"])
    with pytest.raises(TypeError, match=r"unknown parameter 'sigm'; did you mean 'sigma'"):
        get_algorithm("hill_climber")(None, sigm=1)


def test_bad_registrations_and_plugins_are_clear_errors(tmp_path):
    with pytest.raises(TypeError, match=r"must be a subclass of hexrl\.algorithms\.Algorithm"):
        register_algorithm("nothing", object)
    with pytest.raises(ValueError, match=r"algorithm name 'ppo' is taken by PPO \(replace=True"):
        register_algorithm("ppo", get_algorithm("map_elites"))

    class First(get_algorithm("random_search")):
        pass

    class Edited(First):  # the class again, as a notebook cell run twice defines it
        pass

    register_algorithm("edited_search", First)
    with pytest.raises(ValueError, match="'edited_search' is taken by First"):
        register_algorithm("edited_search", Edited)
    register_algorithm("edited_search", Edited, replace=True)
    assert get_algorithm("edited_search") is Edited

    class NoConfig(Algorithm):
        pass

    with pytest.raises(TypeError, match=r"NoConfig.Config must be a dataclass"):
        register_algorithm("no_config", NoConfig)
    path = tmp_path / "run.yaml"
    path.write_text("plugins: [no_such_module_here]\n")
    with pytest.raises(ConfigError, match=r"plugins: can't import 'no_such_module_here'"):
        load_config(path)
