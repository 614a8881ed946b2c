"""`GymCollector`: PPO on a Gymnasium env gets TorchRL's `Collector`'s batches, bitwise, from a
loop over the env's arrays; `collector: auto` picks it exactly where it applies."""

from __future__ import annotations

import gymnasium
import pytest
import torch
from torchrl.envs import (
    ClipTransform,
    Compose,
    DoubleToFloat,
    GymEnv,
    GymWrapper,
    RewardSum,
    StepCounter,
    TransformedEnv,
)

import hexrl
from hexrl.algorithms import PPO
from hexrl.algorithms._gym_collector import GymCollector, gym_pipeline
from hexrl.builders import build_env
from hexrl.config import EnvConfig
from hexrl.envs.normalization import RunningMeanStd

SETTINGS = {"hidden": [8], "num_minibatches": 4, "num_epochs": 2}


def _ppo(collector: str, num_envs: int, steps: int = 128, vector: str = "sync") -> PPO:
    # Hopper falls within tens of steps under a fresh policy: batches hold many episode ends.
    if vector == "sync":  # one env, or hexrl's SyncVectorEnv (whose envs GymCollector steps)
        env = build_env(EnvConfig(name="gym:Hopper-v5", num_envs=num_envs))
    else:  # another vector env, which GymCollector steps through its own `step`
        gym = gymnasium.make_vec(
            "Hopper-v5",
            num_envs,
            vectorization_mode=vector,
            vector_kwargs={"autoreset_mode": gymnasium.vector.AutoresetMode.DISABLED},
        )
        clip = ClipTransform(in_keys_inv=["action"], low=-1.0, high=1.0)
        env = TransformedEnv(GymWrapper(gym), Compose(DoubleToFloat(), clip))
    ppo = PPO(env, frames_per_batch=steps * num_envs, collector=collector, **SETTINGS)
    ppo.set_seed(0)
    return ppo


@pytest.mark.parametrize(("num_envs", "vector"), [(1, "sync"), (3, "sync"), (2, "async")])
def test_the_batches_and_the_training_are_the_collectors_bitwise(num_envs, vector):
    torchrl_ppo = _ppo("Collector", num_envs, vector=vector)
    ours = _ppo("gymnasium", num_envs, vector=vector)
    assert isinstance(ours.collector, GymCollector)
    assert not isinstance(torchrl_ppo.collector, GymCollector)
    # A SyncVectorEnv's envs are stepped one by one, any other vector env through its `step`.
    assert (ours.collector._envs is not None) == (num_envs > 1 and vector == "sync")
    batches = {}
    for ppo in (torchrl_ppo, ours):
        torch.manual_seed(0)  # the same draws for both (the trainer seeds torch so)
        batches[ppo] = [next(ppo._batches) for _ in range(2)]
    for expected, got in zip(batches[torchrl_ppo], batches[ours], strict=True):
        assert got.batch_size == expected.batch_size  # [T] for one env, [N, T] for several
        assert got["next", "done"].sum() >= 2  # episodes end (and restart) inside the batch
        keys = sorted(got.keys(True, True), key=str)
        assert len(keys) == 9
        for key in keys:
            assert torch.equal(got[key], expected[key]), key
    torchrl_ppo.set_seed(1)
    ours.set_seed(1)
    torch.manual_seed(1)
    expected = [torchrl_ppo.step() for _ in range(2)]
    torch.manual_seed(1)
    got = [ours.step() for _ in range(2)]
    for a, b in zip(expected, got, strict=True):
        assert {k: v for k, v in a.items() if not k.startswith("time/")} == {
            k: v for k, v in b.items() if not k.startswith("time/")
        }
    # The normalisations' statistics and returns too.
    expected, got = (p.train_env.transform.state_dict() for p in (torchrl_ppo, ours))
    assert got.keys() == expected.keys()
    for name, value in expected.items():
        assert torch.equal(got[name], value), name
    for ppo in (torchrl_ppo, ours):
        ppo.env.close()


def test_auto_picks_the_loop_for_gymnasium_envs_and_the_task_loop_for_task_envs(make_hexapod):
    settings = {**SETTINGS, "frames_per_batch": 64}
    gym = PPO(build_env(EnvConfig(name="gym:Pendulum-v1", num_envs=2)), **settings)
    assert isinstance(gym.collector, GymCollector)
    task = PPO(make_hexapod(num_envs=2), **settings)
    assert type(task.collector).__name__ == "TaskCollector"
    forced = PPO(make_hexapod(num_envs=2), collector="Collector", **settings)
    assert type(forced.collector).__name__ == "TorchRLCollector"  # the adapter, around
    assert type(forced.collector.collector).__name__ == "Collector"  # TorchRL's own
    with pytest.raises(
        ValueError,
        match=r"collector='gymnasium': GymCollector can't step this env: the env is a "
        r"HexapodEnv, not TorchRL's GymWrapper/GymEnv; use collector='Collector'",
    ):
        PPO(make_hexapod(num_envs=2), collector="gymnasium", **settings)
    with pytest.raises(
        ValueError, match=r"collector must be one of .*got 'gymnasiums'; did you mean 'gymnasium'"
    ):
        PPO(make_hexapod(num_envs=2), collector="gymnasiums", **settings)


@pytest.mark.parametrize(
    ("make", "reason"),
    [
        (
            lambda: TransformedEnv(GymEnv("Pendulum-v1"), StepCounter()),
            "it has a StepCounter transform, which GymCollector does not apply",
        ),
        (
            lambda: GymWrapper(
                gymnasium.make_vec(
                    "Pendulum-v1",
                    2,
                    vectorization_mode="sync",
                    vector_kwargs={"autoreset_mode": gymnasium.vector.AutoresetMode.SAME_STEP},
                )
            ),
            "its vector env resets by itself (hexrl.make_env turns auto-reset off)",
        ),
        (lambda: GymEnv("Pendulum-v1", frame_skip=2), "repeats each action (frame_skip=2)"),
        (
            lambda: TransformedEnv(
                GymEnv("Pendulum-v1"),
                Compose(
                    ClipTransform(in_keys_inv=["action"], low=-2.0, high=2.0),
                    ClipTransform(in_keys_inv=["action"], low=-1.0, high=1.0),
                ),
            ),
            "it clips the action twice",
        ),
        (lambda: hexrl.make_env("hexapod", num_envs=1, num_threads=1), "is a HexapodEnv"),
    ],
)
def test_an_env_the_loop_cannot_step_is_named_with_the_reason(make, reason):
    env = make()
    answer = gym_pipeline(env)
    assert isinstance(answer, str) and reason in answer
    # ... and PPO's default then collects through TorchRL's Collector, which can.
    ppo = PPO(env, frames_per_batch=32, num_minibatches=2, num_epochs=1, hidden=[4])
    assert not isinstance(ppo.collector, GymCollector)
    assert ppo.step()["ppo/value_loss"] >= 0


def test_a_saved_gymnasium_run_loads_and_trains_on_with_new_episodes():
    first = _ppo("gymnasium", 2, steps=64)
    first.step()
    state = first.state_dict()
    assert state["collector"] == {"frames": 128, "iter": 1}
    second = _ppo("gymnasium", 2, steps=64)
    second.load_state_dict(state)
    assert second.collector.state_dict() == {"frames": 128, "iter": 1}
    assert torch.equal(second.mean.layers[0].weight, first.mean.layers[0].weight)
    with pytest.warns(UserWarning, match="training goes on with new episodes"):
        second.step()
    assert second.frames == 256 and second.collector.frames == 256


def test_one_sample_updates_the_statistics_bitwise_as_chans_formula():
    stats = RunningMeanStd((3,))
    generator = torch.Generator().manual_seed(0)
    for _ in range(5):
        stats.update(torch.randn(4, 3, generator=generator))
    x = torch.randn(1, 3, generator=generator, dtype=torch.float64)
    mean, var, count = stats.mean.clone(), stats.var.clone(), stats.count.clone()
    stats.update(x)
    # The general update with a batch of one: its mean is x, its variance 0.
    delta = x.mean(0) - mean
    total = count + 1
    m2 = var * count + x.var(0, correction=0) * 1 + delta.square() * count * 1 / total
    assert torch.equal(stats.mean, mean + delta * 1 / total)
    assert torch.equal(stats.var, m2 / total) and torch.equal(stats.count, total)


def test_a_transform_the_loops_do_not_apply_is_an_error_naming_it():
    from hexrl.algorithms._loop_collector import LoopCollector

    class Probe(LoopCollector):
        def _collect(self):
            raise NotImplementedError

        def reset(self):
            raise NotImplementedError

    probe = Probe.__new__(Probe)  # the step alone, without an env to take apart
    probe.transforms = [RewardSum(), StepCounter()]
    zero, no = torch.zeros(2, 1), torch.zeros(2, 1, dtype=torch.bool)
    with pytest.raises(TypeError, match="Probe does not apply StepCounter"):
        probe.after_step(torch.zeros(2, 3), zero, no, no, zero)
    probe.transforms = [RewardSum()]
    out = probe.after_step(torch.zeros(2, 3), torch.ones(2, 1), no, no ^ True, torch.ones(2, 1))
    assert out[3].all() and (out[4] == 2).all() and out[5] is None  # done, summed, no cut


def test_a_torchrl_private_that_is_gone_names_the_file_to_follow_it():
    from hexrl.algorithms._collector_state import private

    with pytest.raises(RuntimeError, match="its private '_env', which is missing; hexrl/alg"):
        private(object(), "_env")
