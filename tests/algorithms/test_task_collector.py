"""`TaskCollector`: PPO on hexrl's locomotion env gets TorchRL's `Collector`'s batches, bitwise,
from a loop over the env's task; `collector: auto` picks it exactly where it applies, and
runs resume bitwise through it, from its own checkpoints and from the `Collector`'s."""

from __future__ import annotations

import pytest
import torch
from torchrl.envs import StepCounter, TransformedEnv

import hexrl
from hexrl.algorithms import PPO
from hexrl.algorithms._task_collector import TaskCollector, task_pipeline
from hexrl.envs import StaggeredStarts
from tests._state import assert_same_state

N = 4
SETTINGS = {"hidden": [5], "num_minibatches": 4, "num_epochs": 2, "log_std_init": 0.5}


def _ppo(collector: str, controller: str = "closed_loop", steps: int = 100, **kwargs) -> PPO:
    env = hexrl.make_env("hexapod", controller=controller, num_envs=N, num_threads=1, seed=0)
    ppo = PPO(env, frames_per_batch=steps * N, collector=collector, **{**SETTINGS, **kwargs})
    ppo.set_seed(0)
    return ppo


def _untimed(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if not k.startswith("time/")}


CASES = [("closed_loop", True), ("closed_loop", False), ("open_loop", True)]


@pytest.mark.parametrize(("controller", "staggered"), CASES)
def test_the_batches_and_the_training_are_the_collectors_bitwise(controller, staggered):
    torchrl_ppo = _ppo("Collector", controller, staggered_starts=staggered)
    ours = _ppo("auto", controller, staggered_starts=staggered)
    assert isinstance(ours.collector, TaskCollector)
    assert not isinstance(torchrl_ppo.collector, TaskCollector)
    batches = {}
    for ppo in (torchrl_ppo, ours):
        torch.manual_seed(0)  # the same draws for both (the trainer seeds torch so)
        batches[ppo] = [next(ppo._batches) for _ in range(4)]  # 400 steps: every env ends
    for expected, got in zip(batches[torchrl_ppo], batches[ours], strict=True):
        assert got.batch_size == expected.batch_size == torch.Size([N, 100])
        keys = sorted(got.keys(True, True), key=str)
        assert len(keys) == 10 + staggered  # + ("next", "shortened")
        for key in keys:
            assert torch.equal(got[key], expected[key]), key
    done = torch.cat([b["next", "done"] for b in batches[ours]], 1).squeeze(-1)
    # Each env's first episode ends (env 0's after its 333 steps; staggered ones are cut).
    ends = done.float().argmax(1).tolist()
    assert ends == ([332, 249, 166, 83] if staggered else [332] * N)
    torch.manual_seed(1)
    expected = [torchrl_ppo.step() for _ in range(2)]
    torch.manual_seed(1)
    got = [ours.step() for _ in range(2)]
    assert [_untimed(m) for m in got] == [_untimed(m) for m in expected]
    for a, b in zip(torchrl_ppo.loss.parameters(), ours.loss.parameters(), strict=True):
        assert torch.equal(a, b)
    expected, got = (p.train_env.transform.state_dict() for p in (torchrl_ppo, ours))
    assert got.keys() == expected.keys()
    for name, value in expected.items():
        assert torch.equal(got[name], value), name
    assert torch.equal(ours.env.backend.qpos, torchrl_ppo.env.backend.qpos)


@pytest.mark.parametrize("saved_by", ["task", "Collector"])
def test_a_run_resumes_bitwise_from_either_collectors_state(saved_by):
    straight = _ppo("task", steps=60, staggered_starts=True)
    torch.manual_seed(2)
    for _ in range(2):
        straight.step()
    saver = _ppo(saved_by, steps=60, staggered_starts=True)
    torch.manual_seed(2)
    saver.step()
    state = saver.state_dict()
    rng = torch.get_rng_state()
    resumed = _ppo("task", steps=60, staggered_starts=True)
    resumed.load_state_dict(state)
    torch.set_rng_state(rng)
    resumed.step()
    assert_same_state(resumed.state_dict(), straight.state_dict())


def test_torchrls_collector_refuses_a_task_collectors_state():
    state = _ppo("task", steps=20).state_dict()
    with pytest.raises(ValueError, match=r"collected by TaskCollector.*collector: auto"):
        _ppo("Collector", steps=20).load_state_dict(state)


def test_auto_takes_torchrls_collector_where_the_loop_does_not_apply():
    env = hexrl.make_env("hexapod", num_envs=N, num_threads=1, seed=0)
    counted = TransformedEnv(env, StepCounter())
    assert task_pipeline(counted) == (
        "it has a StepCounter transform, which TaskCollector does not apply"
    )
    ppo = PPO(counted, frames_per_batch=8 * N, num_minibatches=2, num_epochs=1)
    assert not isinstance(ppo.collector, TaskCollector)
    assert ppo.step()["ppo/learning_rate"] > 0
    assert task_pipeline(hexrl.make_env("gym:Pendulum-v1")) == (
        "the env is a GymEnv, which does not offer the task contract's direct step "
        "(hexrl.envs.contract)"
    )
    twice = TransformedEnv(env, StaggeredStarts(N, 333))
    twice = TransformedEnv(twice, StaggeredStarts(N, 333))
    assert task_pipeline(twice).startswith("its transforms are not in the order StaggeredStarts")
    with pytest.raises(ValueError, match=r"collector='task': TaskCollector can't step this env"):
        PPO(counted, frames_per_batch=8 * N, num_minibatches=2, collector="task")
