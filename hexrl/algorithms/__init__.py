"""Learning algorithms, each an `Algorithm` that `hexrl.Trainer` runs.

- `RandomSearch`: random policies, keep the best (a control: the paper runs no random search).
- `MAPElites`: the paper's quality-diversity algorithm, on a `GridArchive` of elites over
  the 6-D contact descriptor; `operators` holds its mutations, `picture` draws the archive.
- `PPO`: the paper's reinforcement-learning algorithm, from TorchRL's collector, GAE and
  `ClipPPOLoss`.
- `evaluate`: one episode for each of a `[P, n]` population of MLP policies;
  `evaluate_policy`: N episodes of one policy module.
"""

from hexrl.algorithms.archive import GridArchive
from hexrl.algorithms.base import Algorithm
from hexrl.algorithms.evaluation import Evaluation, evaluate, evaluate_policy
from hexrl.algorithms.map_elites import MAPElites
from hexrl.algorithms.ppo import PPO
from hexrl.algorithms.random_search import RandomSearch

__all__ = [
    "PPO",
    "Algorithm",
    "Evaluation",
    "GridArchive",
    "MAPElites",
    "RandomSearch",
    "evaluate",
    "evaluate_policy",
]
