"""Learning algorithms, each an `Algorithm` that `hexrl.Trainer` runs.

- `RandomSearch`: random policies, keep the best (a control: the paper runs no random search).
- `MAPElites`: the paper's quality-diversity algorithm, on a `GridArchive` of elites over the
  env's descriptor; `operators` holds its mutations, `picture` draws the archive.
- `PPO`: the paper's reinforcement-learning algorithm, from TorchRL's collector, GAE and
  `ClipPPOLoss`.
- `Evaluator`: one episode for each of a `[P, n]` population of MLP policies, through the env's
  fast path or a TorchRL collector; `evaluate_policy`: N episodes of one policy module.
- `register_algorithm`, `get_algorithm`, `available_algorithms`: the registry that makes a class
  a run config's `algorithm.name`.

All of them read the env through the task contract (`hexrl.envs.contract`), never a robot.
"""

from hexrl.algorithms.archive import GridArchive
from hexrl.algorithms.base import Algorithm
from hexrl.algorithms.evaluation import Evaluation, Evaluator, evaluate, evaluate_policy
from hexrl.algorithms.map_elites import MAPElites, MAPElitesConfig
from hexrl.algorithms.ppo import PPO, PPOConfig
from hexrl.algorithms.random_search import RandomSearch, RandomSearchConfig
from hexrl.algorithms.registry import (
    available_algorithms,
    get_algorithm,
    register_algorithm,
    section_type,
)

register_algorithm("random_search", RandomSearch)
register_algorithm("map_elites", MAPElites)
register_algorithm("ppo", PPO)

__all__ = [
    "PPO",
    "Algorithm",
    "Evaluation",
    "Evaluator",
    "GridArchive",
    "MAPElites",
    "MAPElitesConfig",
    "PPOConfig",
    "RandomSearch",
    "RandomSearchConfig",
    "available_algorithms",
    "evaluate",
    "evaluate_policy",
    "get_algorithm",
    "register_algorithm",
    "section_type",
]
