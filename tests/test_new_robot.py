"""A robot from outside the package, as docs/new_robot.md adds it: its files are that page's
code blocks, and its commands are run as the page gives them. MAP-Elites, PPO, a resume, an
evaluation, a video, a Gymnasium id and a smoke study run on it with no file of hexrl edited."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

PAGE = Path(__file__).parents[1] / "docs" / "new_robot.md"
PAUSED = Path(__file__).parent / "data" / "paused_search.py"


def _blocks() -> dict[str, str]:
    """The page's code blocks by the name after their language (```yaml walker_ppo.yaml)."""
    found = re.findall(r"```\w+ (\S+)\n(.*?)```", PAGE.read_text(), re.S)
    return dict(found)


def _run(line: str, cwd: Path, env: dict[str, str]) -> str:
    """One of the page's command lines, its `PYTHONPATH=. hexrl` as this interpreter's."""
    assert line.startswith("PYTHONPATH=. hexrl "), line
    command = [sys.executable, "-m", "hexrl", *line.split()[2:]]
    out = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, f"{line}:\n{out.stderr[-3000:]}"
    return out.stdout + out.stderr


@pytest.fixture(scope="module")
def walker(tmp_path_factory):
    """The page's files in a directory, and the environment its commands run in."""
    root = tmp_path_factory.mktemp("walker")
    blocks = _blocks()
    for name, text in blocks.items():
        if name not in ("commands", "study"):
            (root / name).write_text(text)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(root), *sys.path])}
    return root, blocks, env


@pytest.mark.slow
def test_the_pages_commands_train_resume_evaluate_and_render_the_new_robot(walker):
    root, blocks, env = walker
    outputs = [_run(line, root, env) for line in blocks["commands"].strip().splitlines()]
    for name, frames in (("walker_me", 20_000), ("walker_ppo", 8_192)):
        last = (root / "runs" / name / "metrics.jsonl").read_text().splitlines()[-1]
        assert json.loads(last)["frames"] == frames
        assert "plugins:\n- walker" in (root / "runs" / name / "config.yaml").read_text()
    assert "has already spent its 8,192 frames" in outputs[2]
    table = outputs[3].splitlines()
    assert any(line.split()[:2] == ["episode", "distance"] for line in table)
    assert "contact fraction of legs 0-3" in outputs[3]  # the walker's 4 legs
    assert (root / "walker.gif").read_bytes()[:6] == b"GIF89a"
    code = (
        "import gymnasium, walker\n"
        "env = gymnasium.make('walker/Walker-v0', controller='open_loop', "
        "render_mode='rgb_array', width=32, height=24)\n"
        "obs, info = env.reset(seed=0)\n"
        "print(obs.shape, env.action_space.shape, env.render().shape, "
        "env.spec.max_episode_steps, info['descriptor'].shape)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=root, env=env, capture_output=True, text=True
    )
    assert out.stdout.split("\n")[0] == "(1,) (4,) (24, 32, 3) 50 (4,)", out.stderr[-2000:]


@pytest.mark.slow
def test_a_run_on_the_new_robot_killed_mid_step_resumes_to_the_same_bits(walker):
    root, _, env = walker
    shutil.copy(PAUSED, root / "paused_search.py")
    config = (root / "walker_random_search.yaml").read_text()
    config = config.replace("plugins: [walker]", "plugins: [walker, paused_search]")
    config = config.replace("name: random_search", "name: paused_search")
    config += "checkpoint: {every: 5_000}\n"
    (root / "paused.yaml").write_text(config)
    step = 50 * 50
    pause = root / "paused"
    hexrl = [sys.executable, "-m", "hexrl", "train", "paused.yaml"]
    straight = subprocess.run([*hexrl, "run_dir=straight"], cwd=root, env=env, capture_output=True)
    assert straight.returncode == 0, straight.stderr[-2000:]
    paused = [f"algorithm.pause_at={2 * step}", f"algorithm.pause_file={pause}"]
    process = subprocess.Popen(
        [*hexrl, "run_dir=killed", *paused], cwd=root, env=env, stderr=subprocess.PIPE
    )
    deadline = time.monotonic() + 300
    while not pause.exists():  # it writes the file halfway through its third step
        assert process.poll() is None, process.stderr.read()[-2000:]
        assert time.monotonic() < deadline, "the run never reached its third step"
        time.sleep(0.01)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    resumed = subprocess.run(
        [sys.executable, "-m", "hexrl", "train", "--resume", "killed"],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
    )
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert "resuming killed at 5,000 frames" in resumed.stderr

    def records(run: str) -> list[dict]:
        lines = (root / run / "metrics.jsonl").read_text().splitlines()
        rows = [json.loads(line) for line in lines]
        return [{k: v for k, v in r.items() if not k.startswith("time/")} for r in rows]

    assert records("killed") == records("straight") and len(records("straight")) == 4


@pytest.mark.slow
def test_a_smoke_study_runs_on_the_new_robot(walker):
    root, blocks, env = walker
    (line,) = blocks["study"].strip().splitlines()
    _run(line, root, env)
    study = root / "studies" / "walker"
    report = (study / "report.md").read_text()
    assert "## Results at 10,000 frames" in report
    assert "| MAP-Elites | base |" in report and "| random search | base |" in report
    rows = (study / "results.csv").read_text().splitlines()
    assert sum(",train/best_distance," in row for row in rows) >= 2 * 2 * 2  # 2 logs x 2 x 2
