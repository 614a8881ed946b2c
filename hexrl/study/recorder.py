"""A study's progress: the bar, `study.log` and the driver's sessions."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

from hexrl.checkpoint import write_atomic
from hexrl.study.plan import Run


class Recorder:
    """The study's progress bar (runs done, frames, ETA), the same counts in
    `STUDY_DIR/study.log`, and the driver's sessions (start and latest time alive) in
    `STUDY_DIR/sessions.json`, which the report sums."""

    def __init__(
        self,
        study_dir: Path,
        total_frames: int,
        total_runs: int,
        done_frames: int,
        done_runs: int,
        progress: bool | None,
        started: float,
    ) -> None:
        from tqdm import tqdm  # not tqdm.auto (see hexrl.hooks)

        self._sessions_path = study_dir / "sessions.json"
        self._sessions = (
            json.loads(self._sessions_path.read_text()) if self._sessions_path.exists() else []
        )
        self._sessions.append({"pid": os.getpid(), "start": started, "end": started})
        self.alive()
        self.log = (study_dir / "study.log").open("a")
        self.total_runs, self.done_runs = total_runs, done_runs
        self._started, self._session_frames = time.time(), 0
        self.bar = tqdm(
            total=total_frames,
            initial=done_frames,
            unit="frame",
            unit_scale=True,
            dynamic_ncols=True,
            disable=None if progress is None else not progress,
        )
        self._done_frames = done_frames
        self._postfix()

    def _postfix(self) -> None:
        self.bar.set_postfix_str(f"runs {self.done_runs}/{self.total_runs}", refresh=True)

    def alive(self) -> None:
        """Marks the driver's session alive now (a killed session counts until then)."""
        self._sessions[-1]["end"] = time.time()
        text = json.dumps(self._sessions, indent=1)
        write_atomic(self._sessions_path, lambda f: f.write(text.encode()))

    def write(self, line: str) -> None:
        self.log.write(f"{time.strftime('%Y-%m-%d %H:%M:%S')} {line}\n")
        self.log.flush()

    def grow(self, runs: int, frames: int) -> None:
        """Counts `runs` more planned runs of `frames` in all (a grown final phase)."""
        self.total_runs += runs
        self.bar.total += frames
        self._postfix()

    def running(self, frames_in_progress: int) -> None:
        self.bar.update(max(0, self._done_frames + frames_in_progress - self.bar.n))

    def finished(self, run: Run, result: dict[str, Any]) -> None:
        self.done_runs += 1
        self._done_frames += result["frames"]
        self._session_frames += result["frames"] - result["resumed_at"]
        self._postfix()
        fps = result["frames_per_second"] or 0
        rate = self._session_frames / max(time.time() - self._started, 1e-9)
        left = max(0, self.bar.total - self._done_frames)
        eta = time.strftime("%H:%M:%S", time.gmtime(left / rate)) if rate > 0 else "unknown"
        self.write(
            f"done {self.done_runs}/{self.total_runs} {run.id}: {result['frames']:,} frames, "
            f"{result['train_seconds']:.1f} s training, {fps:,.0f} frames/s; "
            f"study frames {self._done_frames:,}/{self.bar.total:,}, ETA {eta}"
        )

    def close(self) -> None:
        self.bar.close()
        self.log.close()
