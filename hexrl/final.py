"""A finished run's final policy, and its archive, as one small file: `RUN_DIR/final.pt`.

A study writes it when a run ends. A committed study keeps each run's `metrics.jsonl`,
`elites.jsonl`, `result.json`, `config.yaml` and this file, and leaves out the checkpoints and
TensorBoard logs (megabytes a run); `hexrl evaluate`, `export`, `render` and `report` read it
where a run has no checkpoint (`hexrl.builders.load_run`). The archive is kept sparse: the
filled cells only, with their parameters, fitnesses and descriptors.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torch import nn

from hexrl.checkpoint import write_atomic
from hexrl.envs.contract import fitness_unit
from hexrl.policies import MLP, MLPPolicy, NormalizedPolicy

FINAL = "final.pt"
FORMAT = 1


def _policy_state(policy: nn.Module) -> dict[str, Any]:
    net = policy.policy if isinstance(policy, NormalizedPolicy) else policy
    if not isinstance(net, MLPPolicy):
        raise ValueError(f"a final policy must be an (optionally normalised) MLPPolicy: {policy!r}")
    sizes = [net.layers[0].in_features, *(layer.out_features for layer in net.layers)]
    return {
        "sizes": sizes,
        "head": net.head,
        "clip": policy.clip if isinstance(policy, NormalizedPolicy) else None,
        "state_dict": {k: v.detach().clone() for k, v in policy.state_dict().items()},
    }


def _policy_from(state: dict[str, Any]) -> nn.Module:
    net = MLPPolicy(state["sizes"], state["head"])
    policy: nn.Module = net
    if state["clip"] is not None:
        zeros = torch.zeros(state["sizes"][0], dtype=torch.float64)
        policy = NormalizedPolicy(net, zeros, zeros, state["clip"])
    policy.load_state_dict(state["state_dict"])
    return policy.requires_grad_(False)


def save_final(run_dir: str | Path, algorithm: Any, config: dict[str, Any] | None) -> Path:
    """Writes `RUN_DIR/final.pt` (atomically): the algorithm's `policy()`, its archive if it
    keeps one (sparse), its frames, the run's config and the env's observation name."""
    from hexrl.algorithms.archive import GridArchive

    archive = getattr(algorithm, "archive", None)
    payload: dict[str, Any] = {
        "format": FORMAT,
        "frames": int(algorithm.frames),
        "config": config,
        "observation": getattr(getattr(algorithm, "env", None), "observation_name", "observation"),
        "policy": _policy_state(algorithm.policy()),
        "archive": None,
    }
    if isinstance(archive, GridArchive):
        cells = archive.filled.nonzero().flatten()
        mlp = algorithm.mlp
        payload["archive"] = {
            "bins": archive.bins,
            "low": archive.low.clone(),
            "high": archive.high.clone(),
            "qd_offset": archive.qd_offset,
            "num_rejected": archive.num_rejected,
            "cells": cells.clone(),
            "params": archive.params[cells].clone(),
            "fitness": archive.fitness[cells].clone(),
            "descriptor": archive.descriptor[cells].clone(),
            "mlp": [mlp.observation_dim, mlp.action_dim, mlp.hidden, mlp.head],
            "fitness_name": getattr(algorithm, "fitness_name", "fitness"),
            "fitness_unit": fitness_unit(algorithm.env),
        }
    path = Path(run_dir) / FINAL
    write_atomic(path, lambda f: torch.save(payload, f))
    return path


class FinalRun:
    """What `final.pt` holds, with the parts of an `Algorithm` that replaying needs:
    `policy(cell)`, `archive`, `mlp`, `frames`, `figure()` and `close()`.

    Args:
        path: a `final.pt`.
    """

    def __init__(self, path: str | Path) -> None:
        from hexrl.algorithms.archive import GridArchive

        self.path = Path(path)
        payload = torch.load(self.path, weights_only=True)
        if payload.get("format") != FORMAT:
            raise ValueError(f"{path}: format {payload.get('format')!r}, expected {FORMAT}")
        self.config: dict[str, Any] | None = payload["config"]
        self.frames: int = payload["frames"]
        self.observation_name: str = payload["observation"]
        self._policy = payload["policy"]
        self.archive: GridArchive | None = None
        self.mlp: MLP | None = None
        state = payload["archive"]
        if state is not None:
            self.mlp = MLP(*state["mlp"])
            self.fitness_name = state["fitness_name"]
            self.fitness_unit = state.get("fitness_unit", "")  # final.pt files before it: none
            self.archive = GridArchive(
                num_params=self.mlp.num_params,
                bins=state["bins"],
                descriptor_dim=len(state["low"]),
                qd_offset=state["qd_offset"],
                low=state["low"],
                high=state["high"],
            )
            cells = state["cells"]
            self.archive.params[cells] = state["params"]
            self.archive.fitness[cells] = state["fitness"]
            self.archive.descriptor[cells] = state["descriptor"]
            self.archive.filled[cells] = True
            self.archive.num_rejected = state["num_rejected"]

    def policy(self, cell: int | None = None) -> nn.Module:
        """The run's final policy, or cell `cell`'s elite (a run with an archive).

        Raises:
            ValueError: a cell of a run without an archive, or an empty cell.
        """
        if cell is None:
            return _policy_from(self._policy)
        if self.archive is None or self.mlp is None:
            raise ValueError(f"cell {cell}: {self.path} holds no archive")
        if not 0 <= cell < self.archive.num_cells or not self.archive.filled[cell]:
            raise ValueError(f"cell {cell} holds no elite in {self.path}")
        return self.mlp.module(self.archive.params[cell])

    def figure(self, *, title: str = ""):
        """The archive's picture (`hexrl.algorithms.picture`); None without an archive."""
        if self.archive is None:
            return None
        from hexrl.algorithms.picture import archive_figure

        return archive_figure(
            self.archive, title=title, fitness=self.fitness_name, unit=self.fitness_unit
        )

    def close(self) -> None:
        """Nothing to release (no env, no collector): for callers that close an algorithm."""
