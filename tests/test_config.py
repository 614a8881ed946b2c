"""Run configs: the shipped files load, and every bad file, key, type and value is named."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from hexrl.algorithms import RandomSearchConfig
from hexrl.config import (
    ConfigError,
    RunConfig,
    config_from_dict,
    config_to_dict,
    config_to_yaml,
    load_config,
)

CONFIGS = Path(__file__).parents[1] / "configs"
OPEN_LOOP = CONFIGS / "random_search" / "open_loop.yaml"


@pytest.mark.parametrize(
    "path",
    sorted(p for p in CONFIGS.rglob("*.yaml") if p.parent.name != "study"),
    ids=lambda p: p.stem,
)
def test_every_shipped_config_loads(path):
    config = load_config(path)
    assert isinstance(config, RunConfig)
    if config.env.is_gym:
        assert path.stem.startswith("gym")
    else:  # named after the controller (the hexapod's) or the robot
        assert path.stem in (config.env.controller, config.env.name)


PPO_CLOSED_LOOP = CONFIGS / "ppo" / "closed_loop.yaml"


def test_the_ppo_configs_carry_the_papers_selection_and_env_is_an_override():
    closed = load_config(PPO_CLOSED_LOOP)
    a = closed.algorithm
    assert (a.hidden, a.clip_epsilon, a.learning_rate, a.entropy_coeff) == (
        [5, 5],
        0.27059,
        1.52e-5,
        0,
    )
    assert (a.frames_per_batch, a.num_minibatches, a.num_epochs) == (32768, 32, 10)
    assert not a.bootstrap_truncated  # the paper's time-limit handling by default
    opened = load_config(CONFIGS / "ppo" / "open_loop.yaml").algorithm
    assert (opened.hidden, opened.clip_epsilon, opened.learning_rate) == (
        [3, 4],
        0.08458,
        2.7175e-3,
    )
    assert opened.entropy_coeff == 1.4938e-4
    gym = load_config(
        PPO_CLOSED_LOOP,
        ["env=gym:HalfCheetah-v5", "env.num_envs=1", "algorithm.staggered_starts=false"],
    )
    assert gym.env.name == "gym:HalfCheetah-v5"
    assert gym.algorithm == dataclasses.replace(a, staggered_starts=False)


def test_one_key_moves_a_config_to_the_warp_backend():
    config = load_config(OPEN_LOOP, ["env.backend=warp", "env.device=cuda:1"])
    assert (config.env.backend, config.env.device) == ("warp", "cuda:1")
    assert load_config(OPEN_LOOP).env.device is None  # the backend's own default


def test_overrides_apply_and_floats_like_2e7_become_ints():
    config = load_config(OPEN_LOOP, ["seed=3", "total_frames=2e7", "algorithm.hidden=[3,3]"])
    assert config.seed == 3 and config.total_frames == 20_000_000
    assert isinstance(config.total_frames, int) and config.algorithm.hidden == [3, 3]
    assert (
        isinstance(config.algorithm, RandomSearchConfig)
        and config.algorithm.name == "random_search"
    )


def test_the_resolved_config_round_trips_through_yaml_and_dicts(tmp_path):
    config = load_config(OPEN_LOOP, ["run_dir=somewhere", "evaluation.episodes=3"])
    saved = tmp_path / "config.yaml"
    saved.write_text(config_to_yaml(config))
    assert load_config(saved) == config
    assert config_from_dict(config_to_dict(config)) == config


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (
            ["algorithm.populaton_size=3"],
            r"override 'algorithm.populaton_size=3': unknown key 'algorithm.populaton_size'; "
            r"did you mean 'algorithm.population_size'\?",
        ),
        (
            ["env.controler=open_loop"],
            r"unknown key 'env.controler'; did you mean 'env.controller'",
        ),
        (
            ["colour=red"],
            r"unknown key 'colour' \(valid keys here: \['algorithm', 'plugins', 'seed'",
        ),
        (
            ["algorithm.population_size=abc"],
            r"algorithm.population_size: Value 'abc' of type 'str' could not be converted to Int",
        ),
        (["total_frames=2.5"], r"total_frames: Value '2.5' of type 'float' could not be converted"),
        (["algorithm.population_size=0"], r"algorithm.population_size must be >= 1, got 0"),
        (["env.controller=open_lop"], r"env.controller must be one of .* did you mean 'open_loop'"),
        (
            ["algorithm.name=random_serch"],
            r"algorithm.name must be one of .*; did you mean 'random_search'",
        ),
        (["early_stop.metric=eval/distance"], r"early_stop.metric and threshold go together"),
        (["seed"], r"override 'seed' must look like key=value"),
        (["checkpoint.every=0"], r"checkpoint.every must be >= 1, got 0"),
        (
            ["env=HalfCheetah-v5"],
            r"env.name must be one of \['ant', 'hexapod', 'gym:<gymnasium id>'\]",
        ),
        (
            ["env=gym:HalfCheetah-v5"],
            r"env.name 'gym:HalfCheetah-v5' is not a task env .*: algorithm 'random_search' needs "
            r"one of \['ant', 'hexapod'\]",
        ),
        (["env.backend=wrap"], r"env.backend must be one of \['mujoco', 'warp'\].* 'warp'\?"),
        (
            ["env.backend=warp", "env.num_threads=2"],
            r"env.num_threads is for backend 'mujoco'; backend 'warp' takes none, got 2",
        ),
        (["env.device=gpu"], r"env.device must be 'cpu', 'cuda' or 'cuda:K', got 'gpu'"),
    ],
)
def test_bad_overrides_name_the_key(overrides, message):
    with pytest.raises(ConfigError, match=message):
        load_config(OPEN_LOOP, overrides)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (
            ["algorithm.num_minibatches=30"],
            r"frames_per_batch \(32768\) must be divisible by num_minibatches \(30\)",
        ),
        (["env.num_envs=48"], r"frames_per_batch \(32768\) must be a multiple of env.num_envs"),
        (["algorithm.learning_rate=0"], r"algorithm.learning_rate must be a number > 0, got 0"),
        (["algorithm.clip_epsilon=-0.2"], r"algorithm.clip_epsilon must be a number > 0, got -0.2"),
        (["algorithm.lmbda=1.5"], r"algorithm.lmbda must be in \[0, 1\], got 1.5"),
        (
            ["env=gym:HalfCheetah-v5", "env.num_envs=1"],
            r"algorithm.staggered_starts needs a task env \(episodes of a fixed length\); set "
            r"staggered_starts=false; env.name is 'gym:HalfCheetah-v5'",
        ),
    ],
)
def test_bad_ppo_settings_name_the_setting(overrides, message):
    with pytest.raises(ConfigError, match=message):
        load_config(PPO_CLOSED_LOOP, overrides)


def test_bad_files_name_the_file_and_key(tmp_path):
    with pytest.raises(ConfigError, match=r"config file .*missing.yaml does not exist"):
        load_config(tmp_path / "missing.yaml")
    broken = tmp_path / "broken.yaml"
    broken.write_text("seed: [1,\n")
    with pytest.raises(ConfigError, match=r"broken.yaml is not valid YAML"):
        load_config(broken)
    typo = tmp_path / "typo.yaml"
    typo.write_text("env:\n  num_env: 4\n")
    with pytest.raises(
        ConfigError,
        match=r"typo.yaml: unknown key 'env.num_env'; did you mean "
        r"'env.num_envs'",
    ):
        load_config(typo)
    listing = tmp_path / "list.yaml"
    listing.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match=r"list.yaml must hold a mapping of keys, got list"):
        load_config(listing)
