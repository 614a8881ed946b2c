"""`Evaluator`: populations through the env's fast path or a TorchRL collector, one whole
episode per slot and batch, and an exact resume."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from hexrl.algorithms import Evaluator
from hexrl.algorithms.evaluation import distinct_rows
from hexrl.envs import HexapodEnv
from hexrl.envs.contract import has_direct_lanes
from hexrl.policies import MLP


def _params(mlp: MLP, p: int, seed: int = 0) -> torch.Tensor:
    return torch.rand(p, mlp.num_params, generator=torch.Generator().manual_seed(seed)) * 2 - 1


class NoFastPath(HexapodEnv):
    """The open-loop hexapod with its fast path switched off: the collector steps it."""

    def fixed_observations(self):
        return None


def test_the_collector_steps_the_episodes_the_fast_path_runs_whole():
    mlp = MLP(1, 18, [3])
    params = _params(mlp, 5)
    fast = Evaluator(HexapodEnv(controller="open_loop", num_envs=3, num_threads=1), mlp)(params)
    stepped = Evaluator(NoFastPath(controller="open_loop", num_envs=3, num_threads=1), mlp)(params)
    for a, b in zip(fast, stepped, strict=True):
        assert torch.equal(a, b)


def test_a_population_is_what_each_policy_does_alone_and_the_collector_resumes_exactly():
    mlp = MLP(18, 18, [4])
    first, second = _params(mlp, 4, seed=1), _params(mlp, 4, seed=2)
    env = HexapodEnv(controller="closed_loop", num_envs=4, num_threads=1, seed=3)
    evaluator = Evaluator(env, mlp)
    evaluator(first)
    env_state, state = env.get_state(), evaluator.state_dict()
    straight = evaluator(second)

    other = HexapodEnv(controller="closed_loop", num_envs=4, num_threads=1, seed=99)
    resumed = Evaluator(other, mlp)
    other.set_state(env_state)
    resumed.load_state_dict(state, env_state)
    for a, b in zip(straight, resumed(second), strict=True):
        assert torch.equal(a, b)

    # Policy 2 of `second`, alone in env slot 2 from the same reset noise, walks as far.
    # (The state is the one the collector's reset left: episodes at their first step.)
    alone = HexapodEnv(controller="closed_loop", num_envs=4, num_threads=1)
    alone.set_state(env_state)
    observation = alone.task.observation()
    for _ in range(333):
        action = mlp(second[2:3], observation[2:3, None])[0].expand(4, -1).clone()
        td = alone.step(TensorDict(action=action, batch_size=[4]))["next"]
        observation = td["observation"]
    assert td["distance"][2, 0] == straight.fitness[2]


class Uneven(EnvBase):
    """Slot i's episode ends after 5 steps, slot 0's after 3 (as a divergence would): each
    slot counts its episode's steps, fitness is the sum of its first action component."""

    fitness_key, descriptor_key = "score", "where"
    episode_steps = frames_per_episode = 5

    def __init__(self, n: int) -> None:
        super().__init__(batch_size=torch.Size([n]))
        flag = Categorical(2, shape=(n, 1), dtype=torch.bool)
        self.observation_spec = Composite(
            observation=Unbounded((n, 1)),
            score=Unbounded((n, 1)),
            where=Bounded(0, 1, (n, 1)),
            shape=(n,),
        )
        self.action_spec = Bounded(-1.0, 1.0, (n, 1))
        self.reward_spec = Unbounded((n, 1))
        self.done_spec = Composite(done=flag, terminated=flag.clone(), shape=(n,))
        self.steps, self.score = torch.zeros(n, dtype=torch.int64), torch.zeros(n)
        self.length = torch.full((n,), 5)
        self.length[0] = 3

    def _out(self) -> TensorDict:
        done = (self.steps >= self.length)[:, None]
        return TensorDict(
            observation=self.steps[:, None].float(),
            score=self.score[:, None].clone(),
            where=torch.zeros(self.batch_size[0], 1),
            done=done,
            terminated=done.clone(),
            batch_size=self.batch_size,
        )

    def _reset(self, tensordict, **kwargs):
        mask = torch.ones(self.batch_size[0], dtype=torch.bool)
        if tensordict is not None and tensordict.get("_reset", None) is not None:
            mask = tensordict["_reset"].reshape(-1)
        self.steps[mask], self.score[mask] = 0, 0.0
        return self._out()

    def _step(self, tensordict):
        self.steps += 1
        self.score += tensordict["action"][:, 0]
        return self._out().set("reward", torch.zeros(self.batch_size[0], 1))

    def _set_seed(self, seed):
        pass

    def fixed_observations(self):
        return None

    def run_fixed(self, action):
        raise NotImplementedError

    def like(self, num_envs, *, seed=None):
        return Uneven(num_envs)

    def get_state(self):
        return {"steps": self.steps.clone(), "score": self.score.clone()}

    def set_state(self, state):
        self.steps, self.score = state["steps"].clone(), state["score"].clone()


def test_a_slot_whose_episode_ended_early_starts_the_next_batch_afresh():
    mlp = MLP(1, 1, [1])
    env = Uneven(3)
    evaluator = Evaluator(env, mlp)
    params = torch.zeros(3, mlp.num_params)
    params[:, -1] = 0.5  # the output bias: every action is tanh(0.5)
    for _ in range(3):
        result = evaluator(params)
        assert env.steps.tolist() == [0, 0, 0]  # every slot starts the next batch at step 0
        expected = torch.tanh(torch.tensor(0.5)) * torch.tensor([3.0, 5.0, 5.0])
        torch.testing.assert_close(result.fitness, expected)


def test_rollout_and_the_collector_give_bitwise_the_same_episodes_with_reset_noise():
    mlp = MLP(18, 18, [3])
    results = []
    for collector in ("Collector", "rollout"):
        env = HexapodEnv(controller="closed_loop", num_envs=3, num_threads=1, seed=5)
        evaluator = Evaluator(env, mlp, collector=collector)
        results.append([evaluator(_params(mlp, 5, seed=k)) for k in range(2)])
    for a, b in zip(*results, strict=True):
        assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))


@pytest.mark.slow
def test_worker_processes_collect_the_same_episodes_and_resume_from_their_seed():
    mlp = MLP(18, 18, [3])
    params = [_params(mlp, 4, seed=k) for k in range(3)]

    def env(noise: float) -> HexapodEnv:
        return HexapodEnv(
            controller="closed_loop", num_envs=4, num_threads=1, reset_noise_scale=noise
        )

    # Without reset noise the workers' episodes are the N slots' own, bitwise.
    here = Evaluator(env(0.0), mlp)(params[0])
    workers = Evaluator(env(0.0), mlp, collector="MultiSyncCollector", workers=2)
    try:
        assert all(torch.equal(a, b) for a, b in zip(here, workers(params[0]), strict=True))
    finally:
        workers.close()
    # With it, a batch's noise follows from the seed and the batch's number.
    straight = Evaluator(env(0.1), mlp, collector="MultiSyncCollector", workers=2, seed=7)
    try:
        first = straight(params[0])
        state = straight.state_dict()
        rest = [straight(p) for p in params[1:]]
    finally:
        straight.close()
    resumed = Evaluator(env(0.1), mlp, collector="MultiSyncCollector", workers=2)
    resumed.load_state_dict(state, env_state={})
    try:
        again = [resumed(p) for p in params[1:]]
    finally:
        resumed.close()
    assert state == {"seed": 7, "batch": 1} and not torch.equal(first.fitness, here.fitness)
    for a, b in zip(rest, again, strict=True):
        assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))


def test_bad_collector_settings_name_them():
    env = HexapodEnv(controller="closed_loop", num_envs=3, num_threads=1)
    choices = r"\['auto', 'task', 'Collector', 'Multi"
    with pytest.raises(ValueError, match=rf"collector must be one of {choices}"):
        Evaluator(env, MLP(18, 18, [2]), collector="collector")
    with pytest.raises(ValueError, match=r"collector_workers \(2\) must divide the env's N \(3\)"):
        Evaluator(env, MLP(18, 18, [2]), collector="MultiSyncCollector", workers=2)
    with pytest.raises(ValueError, match=r"MultiSyncCollector builds the env .* Uneven has none"):
        Evaluator(Uneven(2), MLP(1, 1, [1]), collector="MultiSyncCollector", workers=2)


def test_an_unbatched_env_is_one_episode():
    from torchrl.envs import GymEnv, RewardSum, TransformedEnv

    from hexrl.algorithms import evaluate_policy

    env = TransformedEnv(GymEnv("Pendulum-v1"), RewardSum(), auto_unwrap=False)
    env.set_seed(0)
    result = evaluate_policy(
        env,
        lambda obs: torch.zeros(*obs.shape[:-1], 1),
        fitness_key="episode_reward",
        max_steps=200,
    )
    assert result.fitness.shape == (1,) and result.fitness.item() < 0


def test_the_fast_path_computes_each_distinct_observation_once_with_the_same_actions():
    env = HexapodEnv(controller="open_loop", num_envs=4, num_threads=1, seed=0)
    clock = env.fixed_observations()  # [333, 1]: 200 distinct times, each 15 ms apart mod 1 s
    distinct, index = distinct_rows(clock)
    assert distinct.shape == (200, 1) and torch.equal(distinct[index], clock)
    mlp = MLP(1, 18, [4, 4])
    params = _params(mlp, 7) * 5
    whole = mlp(params, clock.expand(7, *clock.shape))
    assert torch.equal(mlp(params, distinct.expand(7, *distinct.shape))[:, index], whole)
    # Equal as bits: 0.0 and -0.0 stay two rows (a net may tell them apart).
    signed = torch.tensor([[0.0, 1.0], [-0.0, 1.0], [0.0, 1.0]])
    distinct, index = distinct_rows(signed)
    assert len(distinct) == 2
    assert torch.equal(distinct[index].view(torch.int32), signed.view(torch.int32))


def test_worker_copies_share_the_envs_cores_as_the_env_says():
    from hexrl.envs.contract import worker_settings

    env = HexapodEnv(controller="open_loop", num_envs=4, num_threads=3, seed=7)
    settings = worker_settings(env, 2, 2)
    assert (settings["num_envs"], settings["seed"], settings["num_threads"]) == (2, None, 1)
    assert {k: v for k, v in settings.items() if k not in ("num_envs", "seed", "num_threads")} == {
        k: v for k, v in env.settings.items() if k not in ("num_envs", "seed", "num_threads")
    }

    class Plain:  # an env of the contract without worker_settings: its settings, N, no seed
        def __init__(self):
            self.settings = {"num_envs": 8, "seed": 3, "speed": 2}

    assert worker_settings(Plain(), 4, 2) == {"num_envs": 4, "seed": None, "speed": 2}


class EndsEarly(HexapodEnv):
    """The closed-loop hexapod whose slot 0 reports a divergence at the 100th step of each of
    its episodes, so that its episodes end early and restart mid-batch."""

    def _step_task(self, action, task=None):
        t = super()._step_task(action, task)
        task = self.task if task is None else task
        if task.rows.start > 0:  # a lane without env 0
            return t
        flag = t.diverged.clone()
        flag[0] |= task.steps[0] == 100
        return t._replace(diverged=flag)


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("kind", [HexapodEnv, EndsEarly])
def test_the_task_loop_gives_the_collectors_episodes_and_resumes_from_either(kind, threads):
    """With 2 physics threads the task loop steps 2 lanes (rows 0-1 and 2) in 2 threads,
    TorchRL's `Collector` the 3 envs through the physics' thread pool: the same bits."""
    mlp = MLP(18, 18, [3])
    batches = [_params(mlp, 5, seed=k) for k in range(3)]  # 2 batches of 3 each, padded
    results, states = {}, {}
    for collector in ("Collector", "task"):
        env = kind(controller="closed_loop", num_envs=3, num_threads=threads, seed=5)
        assert len(env.direct_lanes()) == threads
        evaluator = Evaluator(env, mlp, collector=collector)
        results[collector] = [evaluator(batches[0])]
        states[collector] = (env.get_state(), evaluator.state_dict())
        results[collector] += [evaluator(p) for p in batches[1:]]
    for a, b in zip(results["Collector"], results["task"], strict=True):
        assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))
    if kind is EndsEarly:
        # Rows 0 and 3 ran in slot 0, whose episodes end at their 100th step.
        flags = [True, False, False, True, False]
        assert all(r.diverged.tolist() == flags for r in results["task"])
    # Each resumes from the other's state (the task loop from TorchRL's carrier too).
    for saved, loader in (("Collector", "task"), ("task", "task")):
        env = kind(controller="closed_loop", num_envs=3, num_threads=3 - threads, seed=99)
        evaluator = Evaluator(env, mlp, collector=loader)
        env_state, state = states[saved]
        env.set_state(env_state)
        evaluator.load_state_dict(state, env_state)
        again = [evaluator(p) for p in batches[1:]]
        for a, b in zip(again, results["Collector"][1:], strict=True):
            assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))
    env = kind(controller="closed_loop", num_envs=3, num_threads=1)
    with pytest.raises(ValueError, match="collected by EpisodeCollector"):
        torchrl = Evaluator(env, mlp, collector="Collector")
        torchrl.load_state_dict(states["task"][1], env.get_state())


def test_auto_takes_the_task_loop_where_the_env_has_a_direct_step():
    mlp = MLP(1, 1, [1])
    assert Evaluator(Uneven(3), mlp).collector_name == "Collector"
    env = HexapodEnv(controller="closed_loop", num_envs=2, num_threads=1)
    assert Evaluator(env, MLP(18, 18, [2])).collector_name == "task"
    assert has_direct_lanes(env) and not has_direct_lanes(Uneven(3))
    with pytest.raises(ValueError, match="collector 'task' steps the task contract's direct"):
        Evaluator(Uneven(3), mlp, collector="task")


def test_an_evaluator_built_in_inference_mode_evaluates_as_one_built_outside_it():
    """Its population's parameters are then inference tensors, which have no version for the
    numpy weights' cache to key on; its lanes' threads run outside inference mode."""
    mlp = MLP(18, 18, [3])
    params = _params(mlp, 3)
    results = []
    for threads, inference in ((1, False), (2, True)):
        env = HexapodEnv(controller="closed_loop", num_envs=3, num_threads=threads, seed=0)
        with torch.inference_mode(inference):
            results.append(Evaluator(env, mlp)(params))
    assert all(torch.equal(a, b) for a, b in zip(*results, strict=True))
