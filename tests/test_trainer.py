"""Trainer: the loop, hook order, budget, seeding and resume from a checkpoint in-process."""

from __future__ import annotations

import random

import numpy as np
import pytest
import torch

import hexrl
from hexrl.hooks import Checkpoint, Hook
from tests._state import assert_same_state

FRAMES_PER_STEP = 4 * 333  # make_search's default: 4 policies of one episode each


class Recorder(Hook):
    """Records the hook points in the order they are called."""

    def __init__(self) -> None:
        self.calls: list[str] = []
        self.logged: list[dict] = []

    def setup(self, trainer):
        self.calls.append("setup")

    def pre_steps_log(self, trainer):
        self.calls.append("pre_steps_log")
        return {"custom/before": 1.0}

    def post_steps(self, trainer):
        assert "train/best_distance" in trainer.metrics  # the step's metrics are visible
        self.calls.append("post_steps")
        return {"custom/after": float(trainer.iteration)}

    def post_steps_log(self, trainer, metrics):
        self.calls.append("post_steps_log")
        self.logged.append(dict(metrics))

    def checkpoint(self, trainer):
        self.calls.append("checkpoint")

    def shutdown(self, trainer):
        self.calls.append("shutdown")


def test_hook_points_run_in_order_and_their_metrics_are_logged(make_search, tmp_path):
    recorder = Recorder()
    trainer = hexrl.Trainer(
        make_search(), 2 * FRAMES_PER_STEP, hooks=[recorder, Checkpoint(None)], run_dir=tmp_path
    )
    trainer.train()
    step = ["pre_steps_log", "post_steps", "post_steps_log"]
    assert recorder.calls == ["setup", *step, *step, "checkpoint", "shutdown"]
    assert [m["custom/after"] for m in recorder.logged] == [1.0, 2.0]
    assert all(
        m["custom/before"] == 1.0 and m["time/frames_per_second"] > 0 for m in recorder.logged
    )


def test_the_budget_stops_at_the_first_step_past_total_frames(make_search):
    trainer = hexrl.Trainer(make_search(), FRAMES_PER_STEP + 1)
    trainer.train()
    assert trainer.frames == 2 * FRAMES_PER_STEP and trainer.iteration == 2 and trainer.finished


def test_same_seed_same_result_bitwise_and_every_global_rng_is_seeded(make_search):
    results = []
    for seed in (3, 3, 4):
        search = make_search()
        hexrl.Trainer(search, 2 * FRAMES_PER_STEP, seed=seed).train()
        results.append((search.best_params, random.random(), np.random.rand(), torch.rand(1)))
    assert torch.equal(results[0][0], results[1][0])
    assert results[0][1:3] == results[1][1:3] and torch.equal(results[0][3], results[1][3])
    assert not torch.equal(results[0][0], results[2][0])


class Interrupt(Hook):
    def __init__(self, at_iteration: int) -> None:
        self.at_iteration = at_iteration

    def pre_steps_log(self, trainer):
        if trainer.iteration == self.at_iteration:
            raise KeyboardInterrupt


# TorchRL's Collector too: its carrier and trajectory-id counter are part of the state.
@pytest.mark.parametrize(
    "controller, collector",
    [("open_loop", "auto"), ("closed_loop", "auto"), ("closed_loop", "Collector")],
)
def test_resume_after_an_interruption_equals_an_uninterrupted_run(
    make_search, tmp_path, controller, collector
):
    def make_search_(controller):
        return make_search(controller, collector=collector)

    total = 5 * FRAMES_PER_STEP
    straight = make_search_(controller)
    hexrl.Trainer(straight, total, seed=1).train()

    every = 2 * FRAMES_PER_STEP  # checkpoints at steps 2 and 4; interrupted during step 4
    first = hexrl.Trainer(
        make_search_(controller),
        total,
        hooks=[Checkpoint(every), Interrupt(3)],
        seed=1,
        run_dir=tmp_path,
    )
    with pytest.raises(KeyboardInterrupt):
        first.train()
    resumed_search = make_search_(controller)
    resumed = hexrl.Trainer.resume(
        tmp_path, algorithm=resumed_search, hooks=[Checkpoint(every), Interrupt(-1)]
    )
    assert resumed.frames == every and resumed.iteration == 2
    resumed.train()
    assert resumed.frames == total
    assert_same_state(resumed_search.state_dict(), straight.state_dict())


def test_a_step_that_spends_no_frames_is_an_error(make_search):
    search = make_search()
    search.step = lambda: {}
    with pytest.raises(RuntimeError, match=r"step\(\) spent no frames"):
        hexrl.Trainer(search, 10).train()


def test_bad_arguments_are_named(make_search):
    search = make_search()
    with pytest.raises(ValueError, match="total_frames must be >= 1, got 0"):
        hexrl.Trainer(search, 0)
    with pytest.raises(TypeError, match=r"algorithm must be a hexrl\.algorithms\.Algorithm"):
        hexrl.Trainer(object(), 10)
    with pytest.raises(TypeError, match=r"hooks\[1\] must be a hexrl.hooks.Hook, got function"):
        hexrl.Trainer(search, 10, hooks=[Hook(), lambda trainer: None])
    with pytest.raises(ValueError, match="seed must be an int >= 0, got -1"):
        hexrl.Trainer(search, 10, seed=-1)
    with pytest.raises(RuntimeError, match="checkpoints need a run_dir"):
        hexrl.Trainer(search, 10, hooks=[Checkpoint(5)]).train()


def test_resume_of_a_python_run_needs_the_algorithm(make_search, tmp_path):
    hexrl.Trainer(make_search(), 10, hooks=[Checkpoint(None)], run_dir=tmp_path).train()
    with pytest.raises(ValueError, match=r"composed in Python\): pass the algorithm"):
        hexrl.Trainer.resume(tmp_path)


class Counter(Hook):
    """A hook with state of its own."""

    def __init__(self) -> None:
        self.count = 0

    def post_steps_log(self, trainer, metrics):
        self.count += 1

    def state_dict(self):
        return {"count": self.count}

    def load_state_dict(self, state):
        self.count = state["count"]


def test_a_hooks_own_state_is_checkpointed_and_restored(make_search, tmp_path):
    hooks = [Counter(), Checkpoint(None)]
    hexrl.Trainer(make_search(), 3 * FRAMES_PER_STEP, hooks=hooks, run_dir=tmp_path).train()
    counter = Counter()
    hexrl.Trainer.resume(tmp_path, algorithm=make_search(), hooks=[counter])
    assert counter.count == 3
    with pytest.raises(ValueError, match=r"hooks\[0\] must be a Counter to take its saved state"):
        hexrl.Trainer.resume(tmp_path, algorithm=make_search(), hooks=[Checkpoint(None)])


def test_a_new_run_refuses_a_run_dir_holding_another_run(make_search, tmp_path):
    hexrl.Trainer(make_search(), 10, hooks=[Checkpoint(None)], run_dir=tmp_path).train()
    with pytest.raises(FileExistsError, match="already holds a run; continue it with Trainer"):
        hexrl.Trainer(make_search(), 10, run_dir=tmp_path).train()
