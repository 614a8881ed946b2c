"""One planned run, trained to its end in a Ray worker: an ordinary trainer run, resumed from
its newest checkpoint when it has one, its `result.json` written last."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import time
from pathlib import Path
from typing import Any

from hexrl.checkpoint import CheckpointError, list_checkpoints, write_atomic
from hexrl.study.plan import Run


def execute_run(study_dir: str, run: dict[str, Any]) -> dict[str, Any]:
    """Trains one planned run to its end (in a Ray worker) and writes its `result.json`.

    Resumes from the newest checkpoint when there is one; a directory with no checkpoint is
    what a run that died early left, and is emptied first.
    """
    import torch

    from hexrl.builders import build_trainer, resume
    from hexrl.final import save_final
    from hexrl.study.machine import machine

    planned = Run(**run)
    run_dir = Path(study_dir) / planned.run_dir
    result_path = run_dir / "result.json"
    if result_path.exists():
        return json.loads(result_path.read_text())
    torch.set_num_threads(1)  # the physics pool has the run's cores
    started = time.time()
    trainer = None
    if list_checkpoints(run_dir):
        with contextlib.suppress(CheckpointError):
            trainer = resume(run_dir)
    if trainer is None:
        if run_dir.exists():
            shutil.rmtree(run_dir)
        trainer = build_trainer(planned.config(Path(study_dir)))
    resumed_at = trainer.frames
    with (
        (run_dir / "log.txt").open("a") as log,
        contextlib.redirect_stdout(log),
        contextlib.redirect_stderr(log),
    ):
        try:
            metrics = trainer.train()
            save_final(run_dir, trainer.algorithm, trainer.config)
        finally:
            trainer.algorithm.close()  # collectors' worker processes: Ray reuses this one
    ended = time.time()
    result = {
        "run": planned.id,
        "frames": trainer.frames,
        "train_seconds": trainer.elapsed,
        "frames_per_second": trainer.frames / trainer.elapsed if trainer.elapsed else None,
        "resumed_at": resumed_at,
        "started": started,
        "ended": ended,
        "session_seconds": ended - started,
        "metrics": metrics,
        "pid": os.getpid(),
        "machine": machine(),
    }
    if planned.phase == "final":
        from hexrl.study.poses import final_up

        # Here, beside the other runs, rather than one after another in the report.
        result["final_up"] = final_up(run_dir)
    write_atomic(result_path, lambda f: f.write(json.dumps(result, indent=1).encode()))
    return result


def frames_so_far(study_dir: Path, run: Run) -> int:
    """The frames of a running run, from the last line of its metrics file."""
    path = study_dir / run.run_dir / "metrics.jsonl"
    try:
        with path.open("rb") as f:
            f.seek(max(0, path.stat().st_size - 4096))
            lines = f.read().splitlines()
        return int(json.loads(lines[-1])["frames"]) if lines else 0
    except (OSError, ValueError, KeyError, IndexError):
        return 0
