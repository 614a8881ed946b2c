"""The `hexrl` command."""

from __future__ import annotations

import contextlib
import io
import subprocess
import sys

import pytest
import torch

from hexrl import checkpoint
from hexrl.cli import main


def test_demo_prints_a_distance_and_descriptor_per_episode(capsys):
    assert main(["demo", "--num-envs", "3", "--seed", "1"]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = [line.split() for line in lines[2:5]]
    assert [int(r[0]) for r in rows] == [0, 1, 2]
    for r in rows:
        descriptor = [float(x) for x in r[2:]]
        assert len(descriptor) == 6 and all(0 <= x <= 1 for x in descriptor)
    assert lines[-1].startswith("best: env ")


def test_demo_is_deterministic_for_a_seed(capsys):
    main(["demo", "--controller", "closed_loop", "--num-envs", "2", "--seed", "4"])
    first = capsys.readouterr().out.splitlines()[:-1]  # the last line has the timing
    main(["demo", "--controller", "closed_loop", "--num-envs", "2", "--seed", "4"])
    assert capsys.readouterr().out.splitlines()[:-1] == first


def test_bad_arguments_exit_non_zero_with_a_message():
    out = subprocess.run(
        [sys.executable, "-m", "hexrl", "demo", "--num-envs", "0"], capture_output=True, text=True
    )
    assert out.returncode == 2 and "--num-envs must be >= 1, got 0" in out.stderr
    out = subprocess.run(
        [sys.executable, "-m", "hexrl", "demo", "--controller", "x"], capture_output=True, text=True
    )
    assert out.returncode == 2 and "invalid choice: 'x'" in out.stderr


COMMANDS = ("demo", "train", "evaluate", "export", "info", "configs", "study", "report", "compare")


@pytest.mark.parametrize(
    "argv",
    [
        ["--help"],
        *([c, "--help"] for c in COMMANDS),
    ],
)
def test_help_exits_zero(argv):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 0


TINY = """
seed: 2
total_frames: 2000
env: {controller: open_loop, num_envs: 3, num_threads: 1}
algorithm: {name: random_search, hidden: [2, 2], population_size: 3}
checkpoint: {every: 1000}
evaluation: {every: 1000}
"""


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A finished 3-step random-search run from the command line; returns its directory.

    Shared by the module's tests, which only read it."""
    tmp_path = tmp_path_factory.mktemp("cli")
    config = tmp_path / "tiny.yaml"
    config.write_text(TINY)
    run_dir = tmp_path / "run"
    with contextlib.redirect_stdout(io.StringIO()) as stdout:
        assert main(["train", str(config), f"run_dir={run_dir}"]) == 0
    out = stdout.getvalue()
    assert out.startswith("2,997 frames in ") and f"run in {run_dir}" in out
    return run_dir


def test_train_writes_config_checkpoints_metrics_and_tensorboard(tiny_run):
    assert sorted(p.name for p in tiny_run.iterdir()) == [
        "checkpoints",
        "config.yaml",
        "metrics.jsonl",
        "tensorboard",
    ]
    assert "population_size: 3" in (tiny_run / "config.yaml").read_text()


def test_evaluate_replays_the_best_distance(tiny_run, capsys):
    _, payload = checkpoint.load_latest(tiny_run)
    best = payload["algorithm"]["best_fitness"]
    assert main(["evaluate", str(tiny_run), "--episodes", "2"]) == 0
    lines = capsys.readouterr().out.splitlines()
    distances = [float(line.split()[1]) for line in lines[2:4]]
    assert distances == [round(best, 3)] * 2
    assert all(0 <= float(x) <= 1 for x in lines[2].split()[2:])


def test_export_files_load_with_torch_alone(tiny_run, capsys, tmp_path):
    from hexrl.builders import load_run

    policy = load_run(str(tiny_run))[0].policy()
    observation = torch.linspace(0, 0.99, 7)[:, None]
    assert main(["export", str(tiny_run)]) == 0
    scripted = capsys.readouterr().out.strip()
    plain = ["export", str(tiny_run), "--format", "state_dict", "-o", str(tmp_path / "p.pt")]
    assert main(plain) == 0
    capsys.readouterr()
    # A fresh interpreter where importing hexrl fails: the files need torch only.
    code = f"""
import sys, torch
sys.modules["hexrl"] = None
m = torch.jit.load({scripted!r})
x = torch.linspace(0, 0.99, 7)[:, None]
torch.save(m(x), {str(tmp_path / "scripted_out.pt")!r})
saved = torch.load({str(tmp_path / "p.pt")!r}, weights_only=True)
layers = []
for i, o in saved["layers"]:
    layers += [torch.nn.Linear(i, o), torch.nn.Tanh()]
net = torch.nn.Sequential(*layers)
net.load_state_dict(saved["state_dict"])
torch.save(net(x), {str(tmp_path / "plain_out.pt")!r})
"""
    subprocess.run([sys.executable, "-c", code], check=True)
    assert torch.equal(torch.load(tmp_path / "scripted_out.pt"), policy(observation))
    torch.testing.assert_close(torch.load(tmp_path / "plain_out.pt"), policy(observation))


def test_info_lists_versions_backends_and_cores(capsys):
    assert main(["info"]) == 0
    out = capsys.readouterr().out
    assert "torchrl 0.14" in out and "backends: mujoco" in out and "cores available: " in out


def test_train_errors_exit_2_with_the_reason(tmp_path, capsys, tiny_run):
    config = tiny_run.parent / "tiny.yaml"
    assert main(["train"]) == 2
    assert "needs either CONFIG or --resume" in capsys.readouterr().err
    assert main(["train", str(config), "algorithm.hiden=[2]"]) == 2
    assert (
        "unknown key 'algorithm.hiden'; did you mean 'algorithm.hidden'" in capsys.readouterr().err
    )
    assert main(["train", str(tmp_path / "nope.yaml")]) == 2
    assert "nope.yaml does not exist" in capsys.readouterr().err
    assert main(["train", "--resume", str(tmp_path / "nowhere")]) == 2
    assert "holds no checkpoint" in capsys.readouterr().err
    assert main(["train", str(config), f"run_dir={tiny_run}"]) == 2
    assert "already holds a run; continue it with `hexrl train --resume" in capsys.readouterr().err
    assert main(["evaluate", str(tiny_run), "--episodes", "0"]) == 2
    assert "--episodes must be >= 1, got 0" in capsys.readouterr().err
    assert main(["train", str(config), "--resume", str(tiny_run)]) == 2
    assert "either CONFIG or --resume RUN_DIR (not both)" in capsys.readouterr().err
    assert main(["train", "--resume", str(tiny_run), "seed=3"]) == 2
    assert "--resume takes no key=value overrides, got ['seed=3']" in capsys.readouterr().err
    assert main(["evaluate", str(tmp_path)]) == 2
    assert "holds no checkpoint" in capsys.readouterr().err


def test_resume_of_a_finished_run_changes_nothing(tiny_run, capsys):
    before = (tiny_run / "metrics.jsonl").read_text()
    assert main(["train", "--resume", str(tiny_run)]) == 0
    assert "has already spent its 2,000 frames" in capsys.readouterr().out
    assert (tiny_run / "metrics.jsonl").read_text() == before


TINY_ME = """
seed: 1
total_frames: 4000
env: {controller: open_loop, num_envs: 4, num_threads: 1}
algorithm: {name: map_elites, hidden: [2, 2], batch_size: 4, bins: 2}
checkpoint: {every: null}
log: {image_every: 2000}
"""


def test_map_elites_runs_and_exports_cells_and_its_picture(tmp_path, capsys, tiny_run):
    config = tmp_path / "me.yaml"
    config.write_text(TINY_ME)
    run_dir = tmp_path / "me"
    assert main(["train", str(config), f"run_dir={run_dir}"]) == 0
    _, payload = checkpoint.load_latest(run_dir)
    fitness = payload["algorithm"]["archive"]["fitness"]
    cell = int(torch.isfinite(fitness).nonzero()[0])
    capsys.readouterr()
    assert main(["evaluate", str(run_dir), "--cell", str(cell)]) == 0
    assert float(capsys.readouterr().out.splitlines()[2].split()[1]) == round(
        float(fitness[cell]), 3
    )
    assert main(["export", str(run_dir), "--format", "picture"]) == 0
    assert (run_dir / "archive.png").read_bytes()[:4] == b"\x89PNG"
    assert main(["export", str(run_dir), "--cell", str(cell), "-o", str(tmp_path / "c.pt")]) == 0
    capsys.readouterr()
    assert main(["export", str(tiny_run), "--format", "picture"]) == 2
    assert "--format picture needs an algorithm that keeps a picture" in capsys.readouterr().err
    empty = int((~torch.isfinite(fitness)).nonzero()[0])
    assert main(["evaluate", str(run_dir), "--cell", str(empty)]) == 2
    assert f"cell {empty} holds no elite" in capsys.readouterr().err


TINY_PPO = """
seed: 1
total_frames: 512
env: {controller: closed_loop, num_envs: 4, num_threads: 1}
algorithm: {name: ppo, hidden: [3, 4], frames_per_batch: 256, num_minibatches: 4, num_epochs: 1}
checkpoint: {every: 256}
evaluation: {every: 256, episodes: 2}
"""


def _train(tmp_path, text: str, capsys):
    """Trains the config `text` from the command line; returns the run and the summary line."""
    config = tmp_path / "run.yaml"
    config.write_text(text)
    run_dir = tmp_path / "run"
    assert main(["train", str(config), f"run_dir={run_dir}"]) == 0
    return run_dir, capsys.readouterr().out.strip().splitlines()[-1]


@pytest.mark.slow
def test_ppo_runs_and_its_policy_replays_and_exports_like_an_elite(tmp_path, capsys):
    run_dir, last = _train(tmp_path, TINY_PPO, capsys)
    reported = float(last.split("eval/distance ")[1].split()[0])  # the evaluation hook's mean
    assert main(["evaluate", str(run_dir), "--episodes", "2", "--seed", "0"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert float(out[-1].split()[2]) == pytest.approx(reported, abs=1e-3)
    assert (
        main(["export", str(run_dir), "--format", "state_dict", "-o", str(tmp_path / "p.pt")]) == 0
    )
    saved = torch.load(tmp_path / "p.pt", weights_only=True)
    assert saved["head"] == "linear" and saved["layers"] == [[18, 3], [3, 4], [4, 18]]
    norm = saved["observation_norm"]
    layers = []
    for i, o in saved["layers"]:
        layers += [torch.nn.Linear(i, o), torch.nn.Tanh()]
    net = torch.nn.Sequential(*layers[:-1])  # the linear head
    net.load_state_dict(saved["state_dict"])
    from hexrl.builders import load_run

    policy = load_run(str(run_dir))[0].policy()
    obs = torch.randn(5, 18) * 0.2
    scaled = ((obs.double() - norm["mean"]) / norm["std"]).clamp(-norm["clip"], norm["clip"])
    torch.testing.assert_close(net(scaled.float()), policy(obs))
    capsys.readouterr()
    assert main(["export", str(run_dir)]) == 0
    scripted = torch.jit.load(capsys.readouterr().out.strip())
    assert torch.equal(scripted(obs), policy(obs))


TINY_GYM = """
seed: 0
total_frames: 400
env: {name: "gym:Pendulum-v1", num_envs: 2}
algorithm: {name: ppo, hidden: [8], frames_per_batch: 400, num_minibatches: 2, num_epochs: 1}
evaluation: {every: 400, episodes: 2}
"""


@pytest.mark.slow
def test_ppo_trains_evaluates_and_exports_on_a_gymnasium_env(tmp_path, capsys):
    run_dir, last = _train(tmp_path, TINY_GYM, capsys)
    assert "train/return_mean -" in last and "eval/return -" in last
    reported = float(last.split("eval/return ")[1].split(";")[0])
    assert main(["evaluate", str(run_dir), "--episodes", "2", "--seed", "0"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].endswith("2 episodes (gym:Pendulum-v1, seed 0)")
    assert float(out[-1].split()[2]) == pytest.approx(reported, abs=0.1)
    assert main(["evaluate", str(run_dir)]) == 0  # one episode: an unbatched GymEnv
    assert "1 episodes (gym:Pendulum-v1, seed 0)" in capsys.readouterr().out
    assert main(["export", str(run_dir), "--format", "state_dict"]) == 0
    saved = torch.load(capsys.readouterr().out.strip(), weights_only=True)
    assert saved["observation"] == "observation" and saved["layers"] == [[3, 8], [8, 1]]
