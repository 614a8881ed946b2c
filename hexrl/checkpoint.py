"""Checkpoint files: written atomically, read without unpickling arbitrary objects.

A checkpoint is a `torch.save`d dict of tensors, numbers, strings, lists and dicts, loaded with
`torch.load(weights_only=True)`: opening one from elsewhere cannot run code. It lives in
`RUN_DIR/checkpoints/frames_<frames>.pt`; the frame count in the name orders them.
"""

from __future__ import annotations

import os
import random
import tempfile
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch

FORMAT = 1
"""Bumped when the layout below changes incompatibly."""
_UMASK = os.umask(0)
os.umask(_UMASK)  # read once: os.umask can only be read by setting it
_REQUIRED = ("format", "frames", "trainer", "algorithm", "hooks", "rng", "config")


class CheckpointError(RuntimeError):
    """A checkpoint file is missing, truncated, corrupt or not a hexrl checkpoint."""


def checkpoint_dir(run_dir: str | Path) -> Path:
    """Where a run's checkpoints live."""
    return Path(run_dir) / "checkpoints"


def write_atomic(path: Path, write: Any) -> None:
    """Calls `write(file)` on a temporary file next to `path`, syncs it and renames it over
    `path`, so a crash leaves either the old file or the whole new one."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes it private; give it a normal file's mode
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    directory = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(directory)  # makes the rename itself durable
    finally:
        os.close(directory)


def save(run_dir: str | Path, payload: dict[str, Any], keep: int) -> Path:
    """Writes `payload` as the checkpoint at `payload["frames"]` and keeps the newest `keep`."""
    path = checkpoint_dir(run_dir) / f"frames_{payload['frames']:015d}.pt"
    write_atomic(path, lambda f: torch.save(payload, f))
    for old in list_checkpoints(run_dir)[:-keep]:
        old.unlink(missing_ok=True)
    return path


def list_checkpoints(run_dir: str | Path) -> list[Path]:
    """The run's checkpoint files, oldest first."""
    return sorted(checkpoint_dir(run_dir).glob("frames_*.pt"))


def load(path: str | Path) -> dict[str, Any]:
    """Reads one checkpoint file.

    Raises:
        CheckpointError: the file is missing, cannot be read as a weights-only torch file
            (truncated, corrupt, or holding arbitrary objects), or lacks hexrl's entries.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} does not exist")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:
        reason = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise CheckpointError(f"checkpoint {path} is truncated or corrupt: {reason}") from error
    missing = [k for k in _REQUIRED if not isinstance(payload, dict) or k not in payload]
    if missing:
        raise CheckpointError(f"{path} is not a hexrl checkpoint: it lacks {missing}")
    if payload["format"] != FORMAT:
        raise CheckpointError(
            f"{path} has checkpoint format {payload['format']}, this hexrl reads {FORMAT}"
        )
    return payload


def load_latest(run_dir: str | Path) -> tuple[Path, dict[str, Any]]:
    """The newest readable checkpoint of a run, falling back past unreadable ones.

    Warns (`RuntimeWarning`) for each checkpoint it skips.

    Raises:
        CheckpointError: the run has no readable checkpoint.
    """
    paths = list_checkpoints(run_dir)
    if not paths:
        raise CheckpointError(f"{checkpoint_dir(run_dir)} holds no checkpoint (frames_*.pt)")
    errors = []
    for path in reversed(paths):
        try:
            return path, load(path)
        except CheckpointError as error:
            errors.append(str(error))
            warnings.warn(f"{error}; trying the previous checkpoint", RuntimeWarning, stacklevel=2)
    raise CheckpointError(f"no readable checkpoint in {checkpoint_dir(run_dir)}: {errors}")


def rng_state() -> dict[str, Any]:
    """The global python, numpy and torch generator states, in weights-only types."""
    python_version, python_state, python_gauss = random.getstate()
    numpy_state = np.random.get_state(legacy=False)
    return {
        "python": [python_version, list(python_state), python_gauss],
        "numpy": {
            "key": torch.from_numpy(numpy_state["state"]["key"].astype(np.int64)),
            "pos": int(numpy_state["state"]["pos"]),
            "has_gauss": int(numpy_state["has_gauss"]),
            "gauss": float(numpy_state["gauss"]),
        },
        "torch": torch.get_rng_state(),
    }


def set_rng_state(state: dict[str, Any]) -> None:
    """Restores what `rng_state` returned."""
    version, python_state, gauss = state["python"]
    random.setstate((version, tuple(python_state), gauss))
    numpy = state["numpy"]
    np.random.set_state(
        {
            "bit_generator": "MT19937",
            "state": {"key": numpy["key"].numpy().astype(np.uint32), "pos": numpy["pos"]},
            "has_gauss": numpy["has_gauss"],
            "gauss": numpy["gauss"],
        }
    )
    torch.set_rng_state(state["torch"])
