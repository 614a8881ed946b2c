"""PPO's speed levers: the collection policy draws what the actor draws, staggered starts
train on the cut episodes but leave them out of the metrics, the compiled update is the
eager update and resumes bitwise, and Gymnasium envs come vectorised."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

import hexrl
from hexrl.algorithms import PPO
from hexrl.hooks import Checkpoint
from tests._state import assert_same_state

N, BATCH = 4, 64  # the make_ppo fixture's (tests/conftest.py) envs and frames per iteration


def test_the_collection_policy_draws_bitwise_what_the_actor_draws(make_ppo):
    ppo = make_ppo(seed=0, log_std_init=-0.5)
    observation = torch.randn(N, 18, generator=torch.Generator().manual_seed(1))
    draws = []
    for module in (ppo.actor, ppo.collector.policy):  # the actor, then TaskCollector's sampler
        torch.manual_seed(7)
        with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
            if module is ppo.actor:
                td = module(TensorDict(observation=observation, batch_size=[N]))
                draws.append((td["action"], td["action_log_prob"]))
            else:
                draws.append(module(observation))
    assert torch.equal(draws[0][0], draws[1][0]) and torch.equal(draws[0][1], draws[1][1])
    assert not torch.equal(draws[0][0], ppo.mean(observation))  # a draw, not the mean


def test_staggered_starts_train_on_cut_episodes_and_count_only_whole_ones(make_ppo):
    ppo = make_ppo(controller="open_loop", staggered_starts=True, frames_per_batch=N * 400)
    ppo.set_seed(0)
    metrics = ppo.step()
    # In 400 steps env 0 ends its whole first episode (333 steps); envs 1-3 are cut after
    # 250, 167 and 84 steps, and their next episodes are still running.
    assert metrics["train/episodes"] == 1
    assert ppo.frames == N * 400
    # Steps 400-799: whole episodes end at 666 (env 0), 583 (env 1), 500 (env 2), 417 and
    # 750 (env 3).
    assert ppo.step()["train/episodes"] == 5


def test_staggered_starts_need_a_task_env():
    env = hexrl.make_env("gym:Pendulum-v1")
    with pytest.raises(
        ValueError,
        match=r"staggered_starts needs a task env \(episodes of a fixed length, `episode_steps`\); "
        r"GymEnv has none",
    ):
        PPO(env, frames_per_batch=64, num_minibatches=2, staggered_starts=True)


def _untimed(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if not k.startswith("time/")}


def _minibatch() -> TensorDict:
    """16 transitions with what `ClipPPOLoss` reads."""
    g = torch.Generator().manual_seed(0)
    return TensorDict(
        observation=torch.randn(16, 18, generator=g),
        action=torch.randn(16, 18, generator=g),
        action_log_prob=torch.randn(16, generator=g) - 20,
        advantage=torch.randn(16, 1, generator=g),
        value_target=torch.randn(16, 1, generator=g),
        state_value=torch.randn(16, 1, generator=g),
        batch_size=[16],
    )


def test_the_compiled_update_is_the_eager_update(make_ppo):
    clip = 1e-3  # below the gradients' norm: the clip binds
    eager, compiled = (make_ppo(seed=0, max_grad_norm=clip, compile=c) for c in (False, True))
    batch = _minibatch()
    for _ in range(3):  # Adam's later steps use its moments: three steps, not one
        logged_e, logged_c = (ppo._update(batch.clone()) for ppo in (eager, compiled))
        torch.testing.assert_close(logged_c, logged_e, rtol=1e-5, atol=1e-6)
    assert isinstance(compiled.loss.clip_value, float)
    moved = 0
    for (name, e), c, p0 in zip(
        eager.loss.named_parameters(),
        compiled.loss.parameters(),
        make_ppo(seed=0).loss.parameters(),
        strict=True,
    ):
        torch.testing.assert_close(c, e, rtol=1e-5, atol=1e-7, msg=name)
        torch.testing.assert_close(c.grad, e.grad, rtol=1e-4, atol=1e-7, msg=name)
        moved += not torch.equal(c, p0)
    assert moved == len(list(eager.loss.parameters()))  # every parameter was updated
    norm = torch.nn.utils.get_total_norm([p.grad for p in compiled.loss.parameters()])
    torch.testing.assert_close(norm, torch.tensor(clip), rtol=1e-4, atol=0)
    states = (ppo.optimizer.state_dict()["state"].values() for ppo in (eager, compiled))
    for e, c in zip(*states, strict=True):
        torch.testing.assert_close(c["exp_avg"], e["exp_avg"], rtol=1e-4, atol=1e-9)
        assert int(c["step"]) == int(e["step"]) == 3


@pytest.mark.slow
def test_ppo_after_ppo_of_other_minibatch_sizes_compiles_each_as_a_fresh_process_would(make_ppo):
    # A study's worker trains PPO after PPO with the search's batch sizes. Dynamo's automatic
    # dynamic shapes would mark the minibatch dimension dynamic at the second size (it keys
    # what it saw by the code's file and line, which every PPO's copy shares), and the entropy
    # bonus's Monte Carlo draw (`randn` of that size) can't be traced with a symbolic size: the
    # closed-loop search's runs with an entropy bonus failed so. Each update is compiled for
    # static shapes: the same graph as in a process of its own. And Dynamo compiles one code
    # object at most `recompile_limit` times (8; fullgraph makes the next an error): with the
    # limit at 1, the second PPO is past it unless its update is a code object of its own.
    import torch._dynamo.config
    from torch._dynamo.utils import counters

    runs = [(64, 4), (128, 4)]  # minibatches of 16 and 32 frames: the second made it dynamic
    fresh = []
    for frames, _ in runs:
        torch._dynamo.reset()  # what a process of its own starts from
        ppo = make_ppo(compile=True, entropy_coeff=0.01, frames_per_batch=frames)
        torch.manual_seed(0)  # as the trainer seeds torch's global generator (sampling, shuffles)
        ppo.set_seed(0)
        fresh.append(ppo.step()["ppo/policy_loss"])
    torch._dynamo.reset()
    before = counters["stats"]["unique_graphs"]
    after = []
    with torch._dynamo.config.patch(recompile_limit=1):
        for frames, minibatches in runs:
            ppo = make_ppo(
                compile=True, entropy_coeff=0.01, frames_per_batch=frames,
                num_minibatches=minibatches,
            )  # fmt: skip
            torch.manual_seed(0)
            ppo.set_seed(0)
            after.append(ppo.step()["ppo/policy_loss"])
    assert after == fresh  # bitwise what each PPO computes alone
    assert counters["stats"]["unique_graphs"] - before == len(runs)


@pytest.mark.slow
def test_a_staggered_compiled_run_resumes_bitwise(make_ppo, tmp_path):
    batch = N * 40  # 40 steps of each env: the first episodes are cut at 84, 167 and 250

    def make():
        # Minibatches of 16 with an entropy bonus: the graph the test above compiled first, which
        # Inductor's cache hands back instead of compiling it again (seconds on a cold machine).
        return make_ppo(
            staggered_starts=True, compile=True, frames_per_batch=batch, num_minibatches=10,
            entropy_coeff=0.01,
        )  # fmt: skip

    class Crash(hexrl.hooks.Hook):
        def pre_steps_log(self, trainer):
            if trainer.iteration == 3:
                raise KeyboardInterrupt

    total = 7 * batch  # 280 steps: the checkpoint at 80, all three cuts after it
    straight = make()
    metrics = hexrl.Trainer(straight, total, seed=3).train()
    checkpoint = Checkpoint(2 * batch)
    first = hexrl.Trainer(make(), total, hooks=[checkpoint, Crash()], seed=3, run_dir=tmp_path)
    with pytest.raises(KeyboardInterrupt):
        first.train()
    resumed = make()
    again = hexrl.Trainer.resume(tmp_path, algorithm=resumed).train()
    assert _untimed(again) == _untimed(metrics)
    assert_same_state(resumed.state_dict(), straight.state_dict())
    assert straight.stagger.shortening.tolist() == [False] * N  # every first episode ended
    assert torch.equal(straight.env.backend.qpos, resumed.env.backend.qpos)


@pytest.mark.gpu
def test_staggered_starts_run_on_a_gpu_env():
    if not torch.cuda.is_available():  # before the import, which takes seconds
        pytest.skip("needs an NVIDIA GPU")
    pytest.importorskip("mujoco_warp")
    from torchrl.envs import TransformedEnv

    from hexrl.envs import StaggeredStarts

    env = hexrl.make_env("hexapod", backend="warp", device="cuda", num_envs=4)
    td = TransformedEnv(env, StaggeredStarts(4, 333)).rollout(100, break_when_any_done=False)
    done = td["next", "done"].squeeze(-1)
    assert done.device.type == "cuda" and done.nonzero()[:, 0].tolist() == [3]  # cut at 84


def test_several_gymnasium_envs_are_one_sync_vector_env():
    import gymnasium

    env = hexrl.make_env("gym:Pendulum-v1", num_envs=3)
    assert env.batch_size == (3,)
    assert isinstance(env._env, gymnasium.vector.SyncVectorEnv)
    env.set_seed(0)
    td = env.rollout(250, break_when_any_done=False)
    done = td["next", "done"].squeeze(-1)
    assert done.sum(-1).tolist() == [1, 1, 1] and done[:, 199].all()  # 200-step time limit
    first = td["observation"][:, 0]
    assert not torch.equal(first[0], first[1])  # each env its own seed
    with pytest.raises(ValueError, match="num_envs must be >= 1, got 0"):
        hexrl.make_env("gym:Pendulum-v1", num_envs=0)


def test_a_vector_env_resets_only_the_envs_whose_episode_ended():
    env = hexrl.make_env("gym:CartPole-v1", num_envs=3)  # random actions end episodes apart
    env.set_seed(0)
    torch.manual_seed(0)  # rollout's random actions come from the global generator
    td = env.rollout(60, break_when_any_done=False)
    done = td["next", "done"].squeeze(-1)
    i, t = done.nonzero()[0].tolist()
    assert done[:, t].sum() == 1  # one env ends here ...
    after = td["observation"][:, t + 1]
    assert after[i].abs().max() < 0.05  # ... and starts afresh (CartPole resets within ±0.05)
    # the others go on from where they were
    others = [k for k in range(3) if k != i]
    assert torch.equal(after[others], td["next", "observation"][others, t])
