"""Builders: a config's env, algorithm, hooks, headline metric and run directory."""

from __future__ import annotations

from pathlib import Path

import pytest

from hexrl import hooks as hk
from hexrl.builders import (
    build_env,
    build_hooks,
    build_run,
    default_run_dir,
    episode_steps,
    fitness_name,
    headline_metric,
    resume,
)
from hexrl.config import ConfigError, load_config
from hexrl.envs import AntEnv, HexapodEnv
from hexrl.trainer import Trainer

CONFIGS = Path(__file__).parents[1] / "configs"


@pytest.mark.parametrize(
    ("path", "headline"),
    [
        ("map_elites/open_loop.yaml", "train/best_distance"),
        ("map_elites/ant.yaml", "train/best_distance"),
        ("random_search/ant.yaml", "train/best_distance"),
        ("ppo/closed_loop.yaml", "train/distance_mean"),
        ("ppo/ant.yaml", "train/distance_mean"),
        ("ppo/gym_mujoco.yaml", "train/return_mean"),
    ],
)
def test_the_headline_metric_is_the_algorithms_for_the_envs_fitness(path, headline):
    config = load_config(CONFIGS / path)
    assert headline_metric(config) == headline
    assert fitness_name(config.env) == ("return" if config.env.is_gym else "distance")


def test_env_names_build_their_envs_with_their_episode_lengths():
    ant = load_config(CONFIGS / "map_elites/ant.yaml", ["env.num_threads=1"])
    env = build_env(ant.env, seed=0, num_envs=3)
    assert isinstance(env, AntEnv) and env.batch_size == (3,) and episode_steps(ant.env) == 250
    hexapod = load_config(CONFIGS / "map_elites/open_loop.yaml", ["env.num_threads=1"])
    assert isinstance(build_env(hexapod.env, num_envs=2), HexapodEnv)
    assert episode_steps(hexapod.env) == 333
    gym = load_config(CONFIGS / "ppo/gym_mujoco.yaml")
    assert episode_steps(gym.env) == 1000


def test_run_directories_name_the_algorithm_robot_and_controller():
    ant = load_config(CONFIGS / "map_elites/ant.yaml", ["seed=4"])
    assert default_run_dir(ant).parts[:4] == ("runs", "map_elites", "ant", "closed_loop")
    assert default_run_dir(ant).name.startswith("seed4-")
    gym = load_config(CONFIGS / "ppo/gym_mujoco.yaml")
    assert default_run_dir(gym).parts[:3] == ("runs", "ppo", "HalfCheetah-v5")


def test_hooks_come_in_their_running_order_and_read_the_contract():
    config = load_config(CONFIGS / "map_elites/ant.yaml", ["log.tensorboard=false"])
    kinds = [type(hook) for hook in build_hooks(config)]
    assert kinds == [hk.Evaluation, hk.MetricsFile, hk.EliteLog, hk.Progress, hk.Checkpoint]
    progress = build_hooks(config)[3]
    assert progress.metric == "train/best_distance"


def test_backend_options_reach_the_backend_and_unknown_ones_are_named():
    with pytest.raises(
        ConfigError, match=r"backend 'mujoco' takes the options \[\], got 'nconmax'"
    ):
        load_config(CONFIGS / "map_elites/ant.yaml", ["env.backend_options.nconmax=96"])
    with pytest.raises(ConfigError, match=r"takes the options \['nconmax', .*'njmx'; did you"):
        load_config(
            CONFIGS / "map_elites/ant.yaml", ["env.backend=warp", "env.backend_options.njmx=1"]
        )
    pytest.importorskip("mujoco_warp", reason="the 'warp' extra is not installed")
    config = load_config(
        CONFIGS / "map_elites/open_loop.yaml",
        ["env.backend=warp", "env.device=cpu", "env.backend_options.nconmax=96"],
    )
    env = build_env(config.env, num_envs=2)
    assert env.backend.nconmax == 96 and env.like(1).backend.nconmax == 96


def test_a_config_run_resumes_through_the_builders_and_not_without_them(tmp_path):
    config = load_config(
        CONFIGS / "random_search/ant.yaml",
        ["total_frames=1000", "algorithm.population_size=4", "env.num_envs=4", "env.num_threads=1"],
    )
    config.run_dir = str(tmp_path)
    algorithm, hooks = build_run(config)
    from hexrl.config import config_to_dict

    Trainer(algorithm, 1000, hooks=hooks, run_dir=tmp_path, config=config_to_dict(config)).train()
    assert isinstance(resume(tmp_path).algorithm.env, AntEnv)
    with pytest.raises(ValueError, match=r"resume it with hexrl.builders.resume\(run_dir\)"):
        Trainer.resume(tmp_path)


def test_collector_options_are_checked_against_the_env_when_the_config_loads():
    config = load_config(CONFIGS / "map_elites/ant.yaml", ["algorithm.collector=rollout"])
    assert config.algorithm.collector == "rollout"
    with pytest.raises(ConfigError, match=r"collector_workers \(3\) must divide env.num_envs"):
        load_config(
            CONFIGS / "map_elites/ant.yaml",
            ["algorithm.collector=MultiSyncCollector", "algorithm.collector_workers=3"],
        )
    with pytest.raises(ConfigError, match=r"algorithm.collector must be one of"):
        load_config(CONFIGS / "random_search/ant.yaml", ["algorithm.collector=Multi"])
