"""Short hexapod runs through the configs, against numbers recorded before the task contract:
the contract, the collector-driven evaluation and the algorithm registry changed how the code
is laid out, not one bit of what a run computes."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest
import torch

from hexrl.builders import build_run
from hexrl.config import load_config
from hexrl.trainer import Trainer

RECORDED = json.loads((Path(__file__).parent / "data" / "hexapod_fingerprints.json").read_text())
SMALL = ["env.num_threads=1", "log.tensorboard=false", "log.metrics_file=false"]
SMALL += ["log.progress=false", "evaluation.every=20000", "evaluation.episodes=2"]
ME = ["total_frames=40000", "algorithm.batch_size=20"]
PPO = ["total_frames=4096", "env.num_envs=8", "algorithm.frames_per_batch=2048"]
PPO += ["algorithm.num_minibatches=4", "algorithm.num_epochs=2"]
# The path from before staggered starts and the compiled loss (which the closed-loop config
# now turns on): the lean collection policy and the loss loop change no bit of it.
PPO += ["algorithm.staggered_starts=false", "algorithm.compile=false"]
CASES = {
    "me_open": ("map_elites/open_loop.yaml", [*ME, "env.num_envs=20"]),
    "me_closed": ("map_elites/closed_loop.yaml", [*ME, "env.num_envs=20"]),
    # 16 envs for 20 offspring: the second batch of each generation is padded.
    "me_closed_pad": ("map_elites/closed_loop.yaml", [*ME, "env.num_envs=16"]),
    "rs_closed": (
        "random_search/closed_loop.yaml",
        ["total_frames=20000", "env.num_envs=10", "algorithm.population_size=20"],
    ),
    "ppo_closed": ("ppo/closed_loop.yaml", PPO),
    "ppo_open": ("ppo/open_loop.yaml", PPO),
}
CONFIGS = Path(__file__).parents[1] / "configs"


def _digest(x: torch.Tensor) -> str:
    return hashlib.sha256(x.detach().contiguous().numpy().tobytes()).hexdigest()[:16]


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(CASES))
def test_a_short_run_computes_what_it_did_before_the_task_contract(case):
    path, overrides = CASES[case]
    config = load_config(CONFIGS / path, [*overrides, *SMALL])
    algorithm, hooks = build_run(config)
    hooks = [hook for hook in hooks if type(hook).__name__ == "Evaluation"]
    metrics = Trainer(algorithm, config.total_frames, hooks=hooks, seed=config.seed).train()
    record = {k: v for k, v in metrics.items() if not k.startswith("time/")}
    policy = algorithm.policy()
    record["policy"] = _digest(torch.nn.utils.parameters_to_vector(policy.parameters()))
    if hasattr(algorithm, "archive"):
        record["archive"] = _digest(algorithm.archive.params)
    assert record == RECORDED[case]
