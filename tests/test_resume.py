"""Exact resume after `kill -9` in the middle of a step, from the command line: the run stops
halfway through its third step (`tests/data/paused_search.py`) and is killed there."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from hexrl import checkpoint
from hexrl.builders import build_trainer
from hexrl.config import load_config
from tests._state import assert_same_state

# Closed loop with reset noise, so the env's noise streams must survive the resume too.
CONFIG = """
plugins: [paused_search]
seed: 5
total_frames: 7992             # 6 steps of 4 policies x 333 frames
env: {controller: closed_loop, num_envs: 4}
algorithm: {name: paused_search, hidden: [2], population_size: 4}
checkpoint: {every: 2664, keep: 2}     # every 2 steps
evaluation: {every: 2664, episodes: 2}
log: {progress: false}
"""
STEP = 4 * 333
PLUGIN = Path(__file__).parent / "data" / "paused_search.py"


def _records(run_dir):
    lines = (run_dir / "metrics.jsonl").read_text().splitlines()
    return [
        {k: v for k, v in json.loads(line).items() if not k.startswith("time/")} for line in lines
    ]


def _last_logged(run_dir) -> int:
    path = run_dir / "metrics.jsonl"
    lines = path.read_text().split("\n")[:-1] if path.exists() else []
    return json.loads(lines[-1])["frames"] if lines else 0


def _curve(run_dir, tag):
    events = EventAccumulator(str(run_dir / "tensorboard"))
    events.Reload()
    return [(e.step, e.value) for e in events.Scalars(tag)]


@pytest.mark.slow
def test_kill_9_mid_step_then_resume_equals_the_uninterrupted_run(tmp_path, monkeypatch):
    shutil.copy(PLUGIN, tmp_path / "paused_search.py")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(tmp_path), *sys.path]))
    config_file = tmp_path / "run.yaml"
    config_file.write_text(CONFIG)
    straight_dir, killed_dir = tmp_path / "straight", tmp_path / "killed"
    straight = build_trainer(load_config(config_file, [f"run_dir={straight_dir}"]))
    straight.train()

    paused = tmp_path / "paused"
    command = [sys.executable, "-m", "hexrl", "train", str(config_file), f"run_dir={killed_dir}"]
    command += [f"algorithm.pause_at={2 * STEP}", f"algorithm.pause_file={paused}"]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    # It stops halfway through step 3 (after the checkpoint of step 2) and says so in a file.
    deadline = time.monotonic() + 300
    while not paused.exists():
        assert process.poll() is None, process.stderr.read()[-3000:]
        assert time.monotonic() < deadline, "the run never reached step 3"
        time.sleep(0.01)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    killed_at = int(
        json.loads((killed_dir / "metrics.jsonl").read_text().splitlines()[-1])["frames"]
    )
    assert killed_at == 2 * STEP  # killed in step 3, before it logged anything

    resumed = subprocess.run(
        [sys.executable, "-m", "hexrl", "train", "--resume", str(killed_dir)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert resumed.returncode == 0, resumed.stderr
    assert "resuming" in resumed.stderr and "7,992 frames" in resumed.stdout

    _, final = checkpoint.load_latest(killed_dir)
    _, expected = checkpoint.load_latest(straight_dir)
    assert final["frames"] == straight.frames == expected["frames"]
    # Every entry of the two final checkpoints, but the wall-clock time the runs took and the
    # config's own run directory and pause.
    for payload in (final, expected):
        payload["trainer"].pop("elapsed")
        payload["config"]["run_dir"] = None
        payload["config"]["algorithm"].update(pause_at=-1, pause_file="")
    assert_same_state(final, expected)
    assert _records(killed_dir) == _records(straight_dir)
    for tag in ("train/best_distance", "eval/distance"):
        curve = _curve(killed_dir, tag)
        assert [step for step, _ in curve] == [step for step, _ in _curve(straight_dir, tag)]
        assert curve == _curve(straight_dir, tag)
    assert [s for s, _ in _curve(killed_dir, "train/best_distance")] == [
        STEP * k for k in range(1, 7)
    ]
