"""PPO: one iteration's bookkeeping, seeding, exact resume, GAE's time-limit handling, the
policy it exports, other envs and bad input."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import GymEnv

import hexrl
from hexrl.algorithms import PPO, evaluate_policy
from hexrl.builders import build_env
from hexrl.config import EnvConfig
from hexrl.hooks import Checkpoint, Hook
from hexrl.policies import MLP, MLPPolicy, NormalizedPolicy
from tests._state import assert_same_state

N = 4  # envs, as the make_ppo fixture (tests/conftest.py) builds them
BATCH = 64  # its frames per iteration: 16 steps of each env


def test_an_iteration_collects_a_batch_and_reports_the_papers_diagnostics(make_ppo):
    ppo = make_ppo(seed=0)
    before = [p.detach().clone() for p in ppo.mean.parameters()]
    metrics = ppo.step()
    assert ppo.frames == BATCH and ppo.iterations == 1
    for key in ("policy_loss", "value_loss", "entropy", "kl_approx", "clip_fraction"):
        assert math.isfinite(metrics[f"ppo/{key}"]), key
    assert metrics["ppo/learning_rate"] == 1e-3
    assert 0 <= metrics["ppo/clip_fraction"] <= 1
    # 18 actions with log-std 0 at the start: entropy 18 * 0.5 * (1 + log 2π), nearly.
    assert metrics["ppo/entropy"] == pytest.approx(18 * 0.5 * (1 + math.log(2 * math.pi)), abs=0.1)
    assert any(not torch.equal(a, b) for a, b in zip(before, ppo.mean.parameters(), strict=True))


def test_episode_distances_are_reported_when_episodes_end(make_ppo):
    ppo = make_ppo(controller="open_loop", frames_per_batch=N * 333 + N, num_minibatches=1)
    metrics = ppo.step()  # 334 steps per env: each env finishes one episode
    assert metrics["train/episodes"] == N
    assert -1 < metrics["train/distance_mean"] <= metrics["train/distance_max"] < 5


def test_the_same_seed_gives_bitwise_the_same_run(make_ppo):
    runs = []
    for _ in range(2):
        ppo = make_ppo()
        torch.manual_seed(5)  # the trainer seeds torch's global generator (sampling, shuffles)
        ppo.set_seed(5)
        metrics = [ppo.step() for _ in range(2)]
        runs.append((torch.nn.utils.parameters_to_vector(ppo.loss.parameters()), metrics))
    assert torch.equal(runs[0][0], runs[1][0])
    strip = [{k: v for k, v in m.items() if not k.startswith("time/")} for m in runs[0][1]]
    assert strip == [{k: v for k, v in m.items() if not k.startswith("time/")} for m in runs[1][1]]


class Interrupt(Hook):
    def pre_steps_log(self, trainer):
        if trainer.iteration == 3:
            raise KeyboardInterrupt


def _straight_and_interrupted(make_ppo, run_dir, total: int) -> PPO:
    """Trains one PPO straight to `total` frames, and another into `run_dir` with a checkpoint
    after 2 iterations and a crash in the third; returns the straight one."""
    straight = make_ppo()
    hexrl.Trainer(straight, total, seed=3).train()
    first = hexrl.Trainer(
        make_ppo(), total, hooks=[Checkpoint(2 * BATCH), Interrupt()], seed=3, run_dir=run_dir
    )
    with pytest.raises(KeyboardInterrupt):
        first.train()
    return straight


@pytest.mark.slow
def test_resume_through_the_trainer_is_bitwise_the_uninterrupted_run(make_ppo, tmp_path):
    """Networks, Adam's moments, the normalisers, the envs mid-episode and torch's generator
    all come back: 6 iterations straight equal 2 + 4 across a checkpoint."""
    total = 6 * BATCH
    straight = _straight_and_interrupted(make_ppo, tmp_path, total)
    resumed = make_ppo()
    hexrl.Trainer.resume(tmp_path, algorithm=resumed, hooks=[Checkpoint(2 * BATCH)]).train()
    assert resumed.frames == straight.frames == total
    assert_same_state(resumed.state_dict(), straight.state_dict())


def _truncated_step() -> TensorDict:
    """One transition [1, 1] that hits the time limit (truncated, not terminated)."""
    flag = torch.ones(1, 1, 1, dtype=torch.bool)
    return TensorDict(
        {
            "observation": torch.zeros(1, 1, 18),
            "next": {
                "observation": torch.ones(1, 1, 18),
                "reward": torch.full((1, 1, 1), 0.5),
                "done": flag,
                "truncated": flag,
                "terminated": ~flag,
            },
        },
        batch_size=[1, 1],
    )


@pytest.mark.parametrize("bootstrap", [False, True])
def test_the_time_limit_is_terminal_unless_bootstrap_truncated(make_ppo, bootstrap):
    ppo = make_ppo(bootstrap_truncated=bootstrap, gamma=0.9)
    td = _truncated_step()
    with torch.no_grad():
        ppo.gae(td)
        next_value = ppo.value(torch.ones(18)).item()
    expected = 0.5 + (0.9 * next_value if bootstrap else 0.0)
    assert td["value_target"].item() == pytest.approx(expected, abs=1e-6)


def test_the_policy_is_the_actor_mean_behind_frozen_normalisation(make_ppo):
    ppo = make_ppo(seed=0)
    for _ in range(2):
        ppo.step()
    policy = ppo.policy()
    assert isinstance(policy, NormalizedPolicy) and isinstance(policy.policy, MLPPolicy)
    assert policy.policy.head == "linear"
    obs = torch.randn(7, 18) * 0.3
    norm = ppo.train_env.transform[1]
    with torch.no_grad():
        expected = ppo.mean(norm.stats.normalize(obs, norm.clip))
        got = policy(obs)
    torch.testing.assert_close(got, expected, rtol=1e-5, atol=1e-6)
    # An independent module: later training leaves it alone, and TorchScript compiles it.
    frozen = got.clone()
    ppo.step()
    assert torch.equal(policy(obs), frozen)
    scripted = torch.jit.script(policy)
    assert torch.equal(scripted(obs), frozen)


def test_the_policy_replays_like_an_elite(make_ppo, make_hexapod):
    ppo = make_ppo(controller="open_loop", normalize_observations=False)
    ppo.step()
    policy = ppo.policy()
    params = torch.nn.utils.parameters_to_vector(policy.parameters())
    env = make_hexapod(controller="open_loop", num_envs=2)
    fast = evaluate_policy(env, policy).fitness  # the open-loop fast path
    mlp = MLP(1, 18, ppo.hidden, head="linear")
    stepped = hexrl.algorithms.evaluate(
        make_hexapod(controller="open_loop", num_envs=2, reset_noise_scale=1e-12),
        mlp,
        params[None].repeat(2, 1),
    ).fitness
    assert torch.equal(mlp.module(params)(torch.zeros(1, 1)), policy(torch.zeros(1, 1)))
    torch.testing.assert_close(fast, stepped, atol=1e-4, rtol=0)


def test_a_gymnasium_env_trains_and_evaluates_by_return():
    env = build_env(EnvConfig(name="gym:Pendulum-v1", num_envs=2), seed=0)
    ppo = PPO(env, hidden=[8], frames_per_batch=400, num_minibatches=2, num_epochs=1, seed=0)
    metrics = ppo.step()  # 200-step episodes: each env ends one
    assert metrics["train/episodes"] == 2 and metrics["train/return_mean"] < 0
    eval_env = build_env(EnvConfig(name="gym:Pendulum-v1", num_envs=2))
    from torchrl.envs import RewardSum, TransformedEnv

    scores = evaluate_policy(
        TransformedEnv(eval_env, RewardSum(), auto_unwrap=False),
        ppo.policy(),
        fitness_key="episode_reward",
        max_steps=200,
    )
    assert scores.fitness.shape == (2,) and (scores.fitness < 0).all()


def test_bad_settings_are_named(make_ppo):
    with pytest.raises(ValueError, match=r"frames_per_batch \(64\) must be divisible by num_mini"):
        make_ppo(num_minibatches=3)
    with pytest.raises(
        ValueError, match=r"frames_per_batch \(62\) must be a multiple of the env's N \(4\)"
    ):
        make_ppo(frames_per_batch=62, num_minibatches=2)
    with pytest.raises(ValueError, match="learning_rate must be a number > 0, got 0"):
        make_ppo(learning_rate=0)
    with pytest.raises(ValueError, match=r"clip_epsilon must be a number > 0, got -0.1"):
        make_ppo(clip_epsilon=-0.1)
    with pytest.raises(ValueError, match="gamma must be in"):
        make_ppo(gamma=1.5)


def test_a_discrete_action_env_is_refused():
    env = GymEnv("CartPole-v1")
    with pytest.raises(ValueError, match=r"PPO needs a continuous action spec.*OneHot"):
        PPO(env, frames_per_batch=64, num_minibatches=2)


@pytest.mark.slow
def test_a_checkpoint_from_before_the_task_contract_resumes_bitwise(make_ppo, tmp_path):
    straight = _straight_and_interrupted(make_ppo, tmp_path, 4 * BATCH)
    # Rewrite the checkpoint as the code before wrote it: the networks as nn.Sequential
    # (linear layers at 0, 2, ...), the carrier beside the collector's counters.
    (path,) = (tmp_path / "checkpoints").glob("*.pt")
    payload = torch.load(path, weights_only=True)
    state = payload["algorithm"]

    def old(key: str) -> str:
        for k in range(3):
            key = key.replace(f"layers.{k}.", f"{2 * k}.")
        return key

    state["actor"] = {old(k): v for k, v in state["actor"].items()}
    state["critic"] = {old(k): v for k, v in state["critic"].items()}
    collector = state["collector"]
    state["carrier"] = collector["carrier"]
    state["collector"] = {"frames": collector["frames"], "iter": collector["iter"]}
    assert "module.0.module.0.0.weight" in state["actor"] and "module.2.weight" in state["critic"]
    torch.save(payload, path)
    resumed = make_ppo()
    hexrl.Trainer.resume(tmp_path, algorithm=resumed, hooks=[]).train()
    for a, b in zip(straight.loss.parameters(), resumed.loss.parameters(), strict=True):
        assert torch.equal(a, b)
    assert torch.equal(straight.env.backend.qpos, resumed.env.backend.qpos)
