"""final.pt: a finished run's policy and archive in a small file, which replays as the run."""

from __future__ import annotations

import shutil

import pytest
import torch

from hexrl.algorithms import MAPElites
from hexrl.builders import build_trainer, load_run
from hexrl.cli import main
from hexrl.config import load_config
from hexrl.final import FINAL, FinalRun, save_final

OBSERVATION = torch.randn(7, 18, generator=torch.Generator().manual_seed(0))


def _same_actions(a: torch.nn.Module, b: torch.nn.Module) -> bool:
    return torch.equal(a(OBSERVATION), b(OBSERVATION))


def test_a_map_elites_archive_and_its_elites_come_back_bitwise(make_hexapod, tmp_path):
    me = MAPElites(make_hexapod(controller="closed_loop", num_envs=8), batch_size=8, seed=0)
    for _ in range(3):
        me.step()
    save_final(tmp_path, me, None)
    run = FinalRun(tmp_path / FINAL)
    assert run.frames == me.frames
    for key in ("params", "fitness", "descriptor", "filled"):
        assert torch.equal(getattr(run.archive, key), getattr(me.archive, key)), key
    assert _same_actions(run.policy(), me.policy())
    cell = int(me.archive.filled.nonzero()[-1])
    assert _same_actions(run.policy(cell), me.policy(cell))
    empty = int((~me.archive.filled).nonzero()[0])
    with pytest.raises(ValueError, match=f"cell {empty} holds no elite"):
        run.policy(empty)
    assert run.figure() is not None
    # sparse: the filled cells only
    assert len(torch.load(tmp_path / FINAL)["archive"]["cells"]) == me.archive.num_elites


def test_a_ppo_policy_comes_back_behind_its_normalisation(make_ppo, tmp_path):
    ppo = make_ppo(seed=0)
    ppo.step()
    save_final(tmp_path, ppo, None)
    run = FinalRun(tmp_path / FINAL)
    assert _same_actions(run.policy(), ppo.policy())
    assert run.archive is None and run.figure() is None
    with pytest.raises(ValueError, match="holds no archive"):
        run.policy(0)


def test_another_format_is_refused(make_search, tmp_path):
    search = make_search()
    search.step()
    path = save_final(tmp_path, search, None)
    payload = torch.load(path)
    payload["format"] = 99
    torch.save(payload, path)
    with pytest.raises(ValueError, match="format 99, expected 1"):
        FinalRun(path)


CONFIG = """
seed: 2
total_frames: 2664
env: {controller: open_loop, num_envs: 4, num_threads: 1}
algorithm: {name: map_elites, hidden: [2], batch_size: 4, initial_batches: 1}
log: {progress: false, tensorboard: false}
"""


@pytest.mark.slow
def test_a_run_kept_without_checkpoints_evaluates_exports_and_renders(tmp_path, capsys):
    (tmp_path / "run.yaml").write_text(CONFIG)
    run_dir = tmp_path / "run"
    trainer = build_trainer(load_config(tmp_path / "run.yaml", [f"run_dir={run_dir}"]))
    trainer.train()
    save_final(run_dir, trainer.algorithm, trainer.config)
    expected = trainer.algorithm.archive.max_fitness
    shutil.rmtree(run_dir / "checkpoints")
    algorithm, config, path = load_run(run_dir)
    assert isinstance(algorithm, FinalRun) and path == run_dir / FINAL
    assert config.algorithm.name == "map_elites"
    assert main(["evaluate", str(run_dir), "--episodes", "1"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert float(out[-1].split()[2]) == pytest.approx(expected, abs=5e-4)  # printed to 3 places
    assert main(["export", str(run_dir), "--format", "picture"]) == 0
    assert (run_dir / "archive.png").stat().st_size > 1000
    assert main(["export", str(run_dir)]) == 0
    assert main(["render", str(run_dir), "--out", str(tmp_path / "g.gif"), "--width", "64",
                 "--height", "48", "--fps", "5"]) == 0  # fmt: skip
    assert (tmp_path / "g.gif").stat().st_size > 1000
    assert (run_dir / "policy.pt").is_file()
