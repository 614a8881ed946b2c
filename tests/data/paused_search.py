"""Random search that stops once, halfway through a step, until it is killed: the resume test
kills it at a point it knows, however slow or loaded the machine."""

import os
import time
from dataclasses import dataclass
from pathlib import Path

import torch

from hexrl.algorithms import RandomSearch, register_algorithm
from hexrl.algorithms.random_search import RandomSearchConfig


@dataclass
class PausedSearchConfig(RandomSearchConfig):
    pause_at: int = -1
    """The frame count at whose step it stops (-1: never)."""
    pause_file: str = ""
    """Written (with the process id) when it stops; once it exists, it never stops again."""


class PausedSearch(RandomSearch):
    Config = PausedSearchConfig

    def step(self):
        c = self.config
        if self.frames == c.pause_at and not Path(c.pause_file).exists():
            # Half a step: the generator has drawn and the envs have run a population; a
            # checkpoint taken now would hold neither, so a resume that got this far is wrong.
            uniform = torch.rand(
                self.population_size, self.mlp.num_params, generator=self._generator
            )
            self.evaluator((2 * uniform - 1) * self.param_range)
            Path(c.pause_file).write_text(str(os.getpid()))
            while True:
                time.sleep(60)
        return super().step()


register_algorithm("paused_search", PausedSearch)
