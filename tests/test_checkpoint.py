"""Checkpoint files: atomic writes, weights-only loading, clear errors and fallback."""

from __future__ import annotations

import os
import pathlib
import random

import numpy as np
import pytest
import torch

import hexrl
from hexrl import checkpoint
from hexrl.checkpoint import CheckpointError
from hexrl.hooks import Checkpoint

FRAMES_PER_STEP = 4 * 333


@pytest.fixture
def run_dir(make_search, tmp_path):
    """A run with checkpoints at 1, 2 and 3 steps."""
    hooks = [Checkpoint(FRAMES_PER_STEP)]
    hexrl.Trainer(make_search(), 3 * FRAMES_PER_STEP, hooks=hooks, run_dir=tmp_path).train()
    return tmp_path


def test_a_checkpoint_holds_state_counters_generators_and_config(run_dir):
    path, payload = checkpoint.load_latest(run_dir)
    assert path.name == f"frames_{3 * FRAMES_PER_STEP:015d}.pt"
    assert payload["frames"] == 3 * FRAMES_PER_STEP
    assert payload["trainer"]["iteration"] == 3 and payload["trainer"]["seed"] == 0
    assert payload["algorithm"]["best_params"].shape == (64,)
    assert set(payload["rng"]) == {"python", "numpy", "torch"} and payload["config"] is None


def test_generator_states_round_trip():
    state = checkpoint.rng_state()
    expected = (random.random(), np.random.rand(), torch.rand(2))
    checkpoint.set_rng_state(state)
    assert (random.random(), np.random.rand()) == expected[:2]
    assert torch.equal(torch.rand(2), expected[2])


def test_truncated_checkpoint_is_a_clear_error_and_resume_falls_back(run_dir, make_search):
    newest = checkpoint.list_checkpoints(run_dir)[-1]
    newest.write_bytes(newest.read_bytes()[: newest.stat().st_size // 2])
    with pytest.raises(CheckpointError, match=rf"checkpoint {newest} is truncated or corrupt"):
        checkpoint.load(newest)
    with pytest.warns(RuntimeWarning, match="trying the previous checkpoint"):
        trainer = hexrl.Trainer.resume(run_dir, algorithm=make_search(), hooks=[])
    assert trainer.frames == 2 * FRAMES_PER_STEP


def test_garbage_and_foreign_files_are_refused(run_dir):
    bad = run_dir / "checkpoints" / "frames_000000000000001.pt"
    bad.write_bytes(b"not a checkpoint at all")
    with pytest.raises(CheckpointError, match="truncated or corrupt"):
        checkpoint.load(bad)
    torch.save({"weights": torch.zeros(2)}, bad)
    with pytest.raises(CheckpointError, match=r"is not a hexrl checkpoint: it lacks \['format'"):
        checkpoint.load(bad)
    with pytest.raises(CheckpointError, match="does not exist"):
        checkpoint.load(run_dir / "nothing.pt")


class _Payload:
    """Unpickling this creates a file: what a malicious checkpoint could do."""

    def __init__(self, marker: pathlib.Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (pathlib.Path.touch, (self.marker,))


def test_loading_never_unpickles_arbitrary_objects(tmp_path):
    marker = tmp_path / "pwned"
    path = tmp_path / "evil.pt"
    torch.save({"format": 1, "x": _Payload(marker)}, path)
    with pytest.raises(CheckpointError, match="truncated or corrupt"):
        checkpoint.load(path)
    assert not marker.exists()


def test_no_readable_checkpoint_is_an_error(tmp_path):
    with pytest.raises(CheckpointError, match="holds no checkpoint"):
        checkpoint.load_latest(tmp_path)
    (tmp_path / "checkpoints").mkdir()
    (tmp_path / "checkpoints" / "frames_000000000000010.pt").write_bytes(b"x")
    with pytest.warns(RuntimeWarning), pytest.raises(CheckpointError, match="no readable"):
        checkpoint.load_latest(tmp_path)


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "file.bin"
    checkpoint.write_atomic(path, lambda f: f.write(b"old"))

    def fail(f):
        f.write(b"half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        checkpoint.write_atomic(path, fail)
    assert path.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["file.bin"]
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask  # not mkstemp's private 0o600
