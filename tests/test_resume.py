"""Exact resume after `kill -9` in the middle of a step, from the command line."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest
import torch
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from hexrl import checkpoint
from hexrl.builders import build_trainer
from hexrl.config import load_config

# Closed loop with reset noise, so the env's noise streams must survive the resume too.
CONFIG = """
seed: 5
total_frames: 7992             # 6 steps of 4 policies x 333 frames
env: {controller: closed_loop, num_envs: 4}
algorithm: {name: random_search, hidden: [2], population_size: 4}
checkpoint: {every: 2664, keep: 2}     # every 2 steps
evaluation: {every: 2664, episodes: 2}
log: {progress: false}
"""
STEP = 4 * 333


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
def test_kill_9_mid_step_then_resume_equals_the_uninterrupted_run(tmp_path):
    config_file = tmp_path / "run.yaml"
    config_file.write_text(CONFIG)
    straight_dir, killed_dir = tmp_path / "straight", tmp_path / "killed"
    straight = build_trainer(load_config(config_file, [f"run_dir={straight_dir}"]))
    straight.train()

    command = [sys.executable, "-m", "hexrl", "train", str(config_file), f"run_dir={killed_dir}"]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    # The kill follows the point the run reports: its first checkpoint (after step 2), which
    # it writes atomically and then goes straight into step 3 (about a second long).
    deadline = time.monotonic() + 120
    while not checkpoint.list_checkpoints(killed_dir) and time.monotonic() < deadline:
        time.sleep(0.002)
    assert process.poll() is None, "the run ended before it could be killed"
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
    state = straight.algorithm.state_dict()
    assert final["frames"] == straight.frames
    assert torch.equal(final["algorithm"]["best_params"], state["best_params"])
    assert final["algorithm"]["best_fitness"] == state["best_fitness"]
    assert _records(killed_dir) == _records(straight_dir)
    for tag in ("train/best_distance", "eval/distance"):
        curve = _curve(killed_dir, tag)
        assert [step for step, _ in curve] == [step for step, _ in _curve(straight_dir, tag)]
        assert curve == _curve(straight_dir, tag)
    assert [s for s, _ in _curve(killed_dir, "train/best_distance")] == [
        STEP * k for k in range(1, 7)
    ]
