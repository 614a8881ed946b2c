"""Built-in hooks: TensorBoard read back with TensorBoard's reader, the metrics file,
progress bar, evaluation, early stopping and checkpoint retention."""

from __future__ import annotations

import json

import pytest
import torch
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
from tensorboard.plugins.hparams import plugin_data_pb2

import hexrl
from hexrl import checkpoint
from hexrl.algorithms import RandomSearch
from hexrl.hooks import (
    Checkpoint,
    EarlyStop,
    Evaluation,
    Hook,
    MetricsFile,
    Progress,
    TensorBoard,
)

FRAMES_PER_STEP = 4 * 333


def _scalars(path, tag):
    events = EventAccumulator(str(path))
    events.Reload()
    return [(e.step, e.value) for e in events.Scalars(tag)]


class Picture(RandomSearch):
    def images(self):
        return {"archive/picture": torch.full((3, 4, 5), 0.5)}


def test_tensorboard_logs_every_metric_against_frames_hparams_and_images(make_hexapod, tmp_path):
    env = make_hexapod(controller="open_loop", num_envs=4)
    search = Picture(env, hidden=[2, 2], population_size=4)
    hook = TensorBoard(image_every=2 * FRAMES_PER_STEP)
    config = {"algorithm": {"name": "random_search", "hidden": [2, 2]}, "seed": 0}
    trainer = hexrl.Trainer(
        search, 3 * FRAMES_PER_STEP, hooks=[hook], run_dir=tmp_path, config=config
    )
    trainer.train()
    best = _scalars(tmp_path / "tensorboard", "train/best_distance")
    assert [step for step, _ in best] == [FRAMES_PER_STEP, 2 * FRAMES_PER_STEP, 3 * FRAMES_PER_STEP]
    assert best[-1][1] == pytest.approx(search.best_fitness)
    events = EventAccumulator(str(tmp_path / "tensorboard"))
    events.Reload()
    assert {"train/distance_mean", "time/frames_per_second"} <= set(events.Tags()["scalars"])
    # Once when the step crosses 2 * FRAMES_PER_STEP, once at the end.
    assert [e.step for e in events.Images("archive/picture")] == [
        2 * FRAMES_PER_STEP,
        3 * FRAMES_PER_STEP,
    ]
    hparams = [p for p in (tmp_path / "tensorboard").iterdir() if p.is_dir()]
    assert len(hparams) == 1  # TorchRL's log_hparams writes them to one sub-run
    plugin = EventAccumulator(str(hparams[0]))
    plugin.Reload()
    content = plugin.PluginTagToContent("hparams")["_hparams_/session_start_info"]
    logged = plugin_data_pb2.HParamsPluginData.FromString(content).session_start_info.hparams
    assert logged["algorithm/name"].string_value == "random_search"
    assert logged["algorithm/hidden"].string_value == "[2, 2]"  # lists become strings
    assert logged["seed"].number_value == 0


def test_metrics_file_has_a_json_line_per_step(make_search, tmp_path):
    hexrl.Trainer(
        make_search(), 3 * FRAMES_PER_STEP, hooks=[MetricsFile()], run_dir=tmp_path
    ).train()
    records = [json.loads(line) for line in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    assert [r["frames"] for r in records] == [FRAMES_PER_STEP * k for k in (1, 2, 3)]
    assert [r["iteration"] for r in records] == [1, 2, 3]
    assert all(r["train/best_distance"] >= r["train/distance_max"] for r in records)


def test_metrics_file_is_cut_back_to_the_checkpoint_on_resume(tmp_path):
    path = tmp_path / "metrics.jsonl"
    path.write_text('{"frames": 10}\n{"frames": 20}\n{"frames": 30}\n{"frames": 4')
    MetricsFile._truncate(path, 20)
    assert path.read_text() == '{"frames": 10}\n{"frames": 20}\n'


def test_progress_bar_is_silent_off_a_terminal_and_shows_frames_when_forced(make_search, capsys):
    hexrl.Trainer(make_search(), FRAMES_PER_STEP, hooks=[Progress()]).train()
    assert capsys.readouterr().err == ""  # pytest's captured stderr is not a terminal
    hexrl.Trainer(make_search(), 2 * FRAMES_PER_STEP, hooks=[Progress(disable=False)]).train()
    err = capsys.readouterr().err
    assert "2.66k/2.66k" in err and "frame/s" in err and "train/best_distance" in err


def test_evaluation_replays_the_best_policy_and_matches_its_training_distance(make_search):
    search = make_search()
    recorded = []

    class Keep(Hook):
        def post_steps_log(self, trainer, metrics):
            recorded.append(dict(metrics))

    hooks = [Evaluation(2 * FRAMES_PER_STEP, episodes=2), Keep()]
    hexrl.Trainer(search, 3 * FRAMES_PER_STEP, hooks=hooks).train()
    evaluated = [m for m in recorded if "eval/distance" in m]
    assert len(evaluated) == 2  # at 2 steps and at the end
    # Open loop without noise: the replay is bitwise the training episode.
    assert evaluated[-1]["eval/distance"] == search.best_fitness
    assert evaluated[-1]["eval/distance_min"] == search.best_fitness


def test_early_stop_on_a_metric_frames_or_time(make_search):
    trainer = hexrl.Trainer(
        make_search(),
        100 * FRAMES_PER_STEP,
        hooks=[EarlyStop(metric="train/best_distance", threshold=-1e9)],
    )
    trainer.train()
    assert trainer.iteration == 1 and trainer.stop_reason.startswith("train/best_distance")
    trainer = hexrl.Trainer(
        make_search(), 100 * FRAMES_PER_STEP, hooks=[EarlyStop(max_frames=2 * FRAMES_PER_STEP)]
    )
    trainer.train()
    assert trainer.frames == 2 * FRAMES_PER_STEP
    trainer = hexrl.Trainer(
        make_search(), 100 * FRAMES_PER_STEP, hooks=[EarlyStop(max_seconds=1e-9)]
    )
    trainer.train()
    assert trainer.iteration == 1 and trainer.stop_reason.startswith("max_seconds")


def test_checkpoint_keeps_the_newest_files(make_search, tmp_path):
    hooks = [Checkpoint(FRAMES_PER_STEP, keep=2)]
    hexrl.Trainer(make_search(), 4 * FRAMES_PER_STEP, hooks=hooks, run_dir=tmp_path).train()
    names = [p.name for p in checkpoint.list_checkpoints(tmp_path)]
    assert names == [
        f"frames_{3 * FRAMES_PER_STEP:015d}.pt",
        f"frames_{4 * FRAMES_PER_STEP:015d}.pt",
    ]
    assert not list((tmp_path / "checkpoints").glob(".*.tmp"))


def test_bad_hook_arguments_are_named(make_search):
    with pytest.raises(ValueError, match="every must be >= 1, got 0"):
        Checkpoint(0)
    with pytest.raises(ValueError, match="episodes must be >= 1, got 0"):
        Evaluation(10, episodes=0)
    with pytest.raises(ValueError, match="metric and threshold go together"):
        EarlyStop(metric="eval/distance")
    with pytest.raises(ValueError, match="mode must be one of"):
        EarlyStop(metric="eval/distance", threshold=1.0, mode="maximum")
    with pytest.raises(RuntimeError, match="give it a path or the trainer a run_dir"):
        hexrl.Trainer(make_search(), 10, hooks=[MetricsFile()]).train()


def test_elite_log_records_the_archive_fitnesses_and_is_cut_back_on_resume(make_hexapod, tmp_path):
    from hexrl.algorithms import MAPElites
    from hexrl.hooks import EliteLog

    def build():
        env = make_hexapod(controller="open_loop", num_envs=4)
        return MAPElites(env, hidden=[2, 2], batch_size=4, bins=2, seed=0)

    step = 4 * 333
    me = build()
    hooks = [EliteLog(every=2 * step), Checkpoint(every=3 * step)]
    hexrl.Trainer(me, 5 * step, hooks=hooks, run_dir=tmp_path).train()
    path = tmp_path / "elites.jsonl"
    records = [json.loads(line) for line in path.read_text().splitlines()]
    # The random start spends 2 steps' frames: due at 2, 4 (crossed by 4) and at the end (5).
    assert [r["frames"] for r in records] == [2 * step, 4 * step, 5 * step]
    assert records[-1]["fitness"] == me.elite_fitness().tolist()
    assert records[-1]["fitness"] == sorted(records[-1]["fitness"], reverse=True)
    assert len(records[-1]["fitness"]) == me.archive.num_elites
    # Resumed from the checkpoint at 3 steps (the one at the end removed), the records after
    # it are dropped and written again, the same.
    checkpoint.list_checkpoints(tmp_path)[-1].unlink()
    hooks = [EliteLog(every=2 * step), Checkpoint(every=3 * step)]
    resumed = hexrl.Trainer.resume(tmp_path, algorithm=build(), hooks=hooks)
    assert resumed.frames == 3 * step
    resumed.train()
    assert [json.loads(line) for line in path.read_text().splitlines()] == records


def test_elite_log_writes_nothing_for_an_algorithm_without_elites(make_search, tmp_path):
    from hexrl.hooks import EliteLog

    hexrl.Trainer(
        make_search(), 2 * FRAMES_PER_STEP, hooks=[EliteLog(every=1)], run_dir=tmp_path
    ).train()
    assert (tmp_path / "elites.jsonl").read_text() == ""
