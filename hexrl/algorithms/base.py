"""The interface every hexrl algorithm implements for `hexrl.Trainer`."""

from __future__ import annotations

import abc
import dataclasses
import difflib
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import torch
from torch import nn

from hexrl._checks import check_hidden

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from hexrl.algorithms.evaluation import Evaluator


@dataclass
class NetOptions:
    """The policy's net: a field of every hexrl algorithm's config, its default, doc and check
    written once."""

    hidden: list[int] = field(default_factory=lambda: [4, 5])
    """The hidden layers' widths of the policy's MLP (and of PPO's value MLP); [4, 5] is the
    paper's closed-loop net."""

    def __post_init__(self) -> None:
        check_hidden(self.hidden)


class Algorithm(abc.ABC):
    """Owns its state and spends frames (simulated control steps) one `step()` at a time.

    The trainer reads `frames` after each step to charge the budget, seeds the algorithm with
    `set_seed` before the first step, and checkpoints it through `state_dict`. Subclasses set
    `env`, keep `frames` up to date and implement the abstract methods.

    An algorithm's parameters are defined once, as the fields of its `Config` dataclass (with
    their defaults, docs and checks in `__post_init__`): the constructor takes them as keyword
    arguments (`self.config = self.configure(params)`), and a run config's `algorithm:`
    section holds the same fields; a `Config` may define `check_num_envs(num_envs, label)`,
    which a run config's validation calls with `env.num_envs`, and `check_env(task_env)`,
    called with whether the env is a task env.
    `hexrl.algorithms.register_algorithm` makes the class a run config's `algorithm.name`.
    """

    Config: ClassVar[type]
    """The dataclass of the algorithm's parameters."""
    needs_task_env: ClassVar[bool] = True
    """Whether it reads the env's fitness and descriptor (`hexrl.envs.contract`); False for
    one that needs only the specs and rewards (PPO), which then also trains on Gymnasium envs."""
    env: Any
    """The training environment; evaluation hooks copy its settings (`env.like`)."""
    frames: int = 0
    """Frames spent so far, the one cost unit shared by all algorithms."""

    @classmethod
    def configure(cls, params: dict[str, Any]) -> Any:
        """`cls.Config(**params)`, with an unknown name an error that lists the valid ones.

        Raises:
            TypeError: a name that is not a field of `Config`.
            ValueError: a value its checks refuse.
        """
        fields = [f.name for f in dataclasses.fields(cls.Config)]
        for name in params:
            if name not in fields:
                hint = difflib.get_close_matches(name, fields, n=1)
                suggestion = f"; did you mean {hint[0]!r}?" if hint else ""
                raise TypeError(
                    f"{cls.__name__} got an unknown parameter {name!r}{suggestion} "
                    f"(its parameters: {fields})"
                )
        return cls.Config(**params)

    @classmethod
    def headline_metric(cls, fitness: str) -> str:
        """The metric a run of it is judged by (the progress bar's, and a comparison's),
        given the env's fitness name (e.g. "distance", or "return" off the task contract):
        by default the best fitness found, `train/best_<fitness>`."""
        return f"train/best_{fitness}"

    def headline(self) -> str:
        """`headline_metric` for this algorithm's env: its fitness key if it is a task env,
        "return" otherwise."""
        from hexrl.envs.contract import is_task_env

        fitness = self.env.fitness_key if is_task_env(self.env) else "return"
        return type(self).headline_metric(fitness)

    @abc.abstractmethod
    def step(self) -> dict[str, float]:
        """Spends some frames and returns this step's metrics, tagged `group/name`."""

    @abc.abstractmethod
    def policy(self, cell: int | None = None) -> nn.Module:
        """The current best policy (or, for an algorithm that keeps many, the one of `cell`):
        a module from observations `[..., O]` to actions `[..., A]`, independent of the
        algorithm's later steps.

        Raises:
            RuntimeError: there is no policy yet (before the first step).
            ValueError: a `cell` for an algorithm that keeps one policy, or an empty cell.
        """

    @abc.abstractmethod
    def set_seed(self, seed: int) -> None:
        """Seeds the algorithm's own generators and its env."""

    @abc.abstractmethod
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue bitwise, as tensors, numbers, strings, lists and
        dicts (what `torch.load(weights_only=True)` accepts); the env's state included."""

    @abc.abstractmethod
    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restores what `state_dict` returned into an algorithm built the same way."""

    def elite_fitness(self) -> torch.Tensor | None:
        """`[E]` float32 fitnesses of the solutions the algorithm keeps, descending (MAP-Elites:
        its archive's elites); None for an algorithm that keeps one policy (the default)."""
        return None

    def images(self) -> dict[str, torch.Tensor]:
        """Pictures worth logging now, as `[3, H, W]` float tensors in [0, 1]; none by default."""
        return {}

    def figure(self, *, title: str = "") -> Figure | None:
        """A picture of what the algorithm keeps, as a matplotlib `Figure` (MAP-Elites: its
        archive), for `hexrl export --format picture`; None by default."""
        return None

    def close(self) -> None:  # noqa: B027 (optional hook: most algorithms hold nothing to free)
        """Frees what the algorithm holds beside its env (collectors, worker processes)."""

    def _one_policy(self, cell: int | None) -> None:
        if cell is not None:
            raise ValueError(
                f"{type(self).__name__} keeps one policy: it has no cells, got cell={cell}"
            )


class PopulationAlgorithm(Algorithm):
    """An algorithm that evaluates populations through `evaluator` and draws its samples from
    a generator of its own (MAP-Elites, random search). A subclass builds `evaluator` and calls
    `_start_generator(seed)` in its `__init__`."""

    evaluator: Evaluator
    _generator: torch.Generator

    def _start_generator(self, seed: int | None) -> None:
        self._generator = torch.Generator()
        if seed is not None:
            self._generator.manual_seed(seed)

    def set_seed(self, seed: int) -> None:
        self._generator.manual_seed(seed)
        self.env.set_seed(seed)
        self.evaluator.set_seed(seed)
