"""MAP-Elites: its loop, exact resume through the trainer, any env, the archive picture."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase, GymEnv

import hexrl
from hexrl.algorithms import GridArchive, MAPElites, evaluate, evaluate_policy
from hexrl.algorithms.picture import archive_image, save_archive_figure
from hexrl.envs import LocomotionEnv
from hexrl.envs.contract import fitness_unit
from hexrl.hooks import Checkpoint, Hook
from hexrl.policies import MLP
from tests._state import assert_same_state

B = 4  # individuals per generation


@pytest.fixture
def make_me(make_hexapod):
    def make(controller="open_loop", **kwargs):
        kwargs.setdefault("hidden", [2, 2] if controller == "open_loop" else [2])
        kwargs.setdefault("batch_size", B)
        kwargs.setdefault("bins", 2)
        return MAPElites(make_hexapod(controller=controller, num_envs=B), **kwargs)

    return make


def test_random_start_then_one_generation_per_step(make_me):
    me = make_me(seed=0)
    first = me.step()
    assert me.frames == 2 * B * 333 and me.generation == 0 and first["me/generation"] == 0
    bests = [me.step()["train/best_distance"] for _ in range(4)]
    assert me.frames == 6 * B * 333 and me.generation == 4
    assert bests == sorted(bests) and bests[-1] == me.archive.max_fitness
    assert {"archive/coverage", "archive/qd_score", "me/added"} <= set(first)


def test_the_best_elite_replays_its_distance_bitwise(make_me, make_hexapod):
    me = make_me(seed=1)
    me.step(), me.step()
    replay = evaluate_policy(make_hexapod(controller="open_loop"), me.policy())
    assert replay.fitness[0] == me.archive.max_fitness
    cell = int(me.archive.filled.nonzero()[0])
    assert (
        evaluate_policy(make_hexapod(controller="open_loop"), me.policy(cell)).fitness[0]
        == (me.archive.fitness[cell])
    )


@pytest.mark.parametrize("mutation", ["polynomial", "gaussian", "iso_line"])
def test_every_mutation_keeps_parameters_in_range_and_is_seeded(make_me, mutation):
    runs = []
    for _ in range(2):
        me = make_me(mutation=mutation, mutation_rate=0.5, seed=3, param_range=0.5)
        me.step(), me.step(), me.step()
        runs.append(me.archive.params.clone())
    assert torch.equal(runs[0], runs[1]) and runs[0].abs().max() <= 0.5


class Interrupt(Hook):
    def pre_steps_log(self, trainer):
        if trainer.iteration == 3:
            raise KeyboardInterrupt


def test_resume_through_the_trainer_reproduces_the_archive_bitwise(make_me, tmp_path):
    total = 6 * B * 333
    straight = make_me("closed_loop")
    hexrl.Trainer(straight, total, seed=2).train()
    first = hexrl.Trainer(
        make_me("closed_loop"),
        total,
        hooks=[Checkpoint(2 * B * 333), Interrupt()],
        seed=2,
        run_dir=tmp_path,
    )
    with pytest.raises(KeyboardInterrupt):
        first.train()
    resumed = make_me("closed_loop")
    hexrl.Trainer.resume(tmp_path, algorithm=resumed, hooks=[Checkpoint(2 * B * 333)]).train()
    assert_same_state(resumed.state_dict(), straight.state_dict())


def test_bad_arguments_are_named(make_me):
    with pytest.raises(ValueError, match=r"mutation must be one of .* did you mean 'gaussian'"):
        make_me(mutation="gausian")
    with pytest.raises(ValueError, match=r"mutation_rate must be in \[0, 1\], got 1.5"):
        make_me(mutation_rate=1.5)
    with pytest.raises(ValueError, match="eta must be >= 0, got -1"):
        make_me(eta=-1)
    me = make_me()
    with pytest.raises(RuntimeError, match=r"policy\(\) was called before the first step"):
        me.policy()
    me.step()
    empty = int((~me.archive.filled).nonzero()[0])
    with pytest.raises(ValueError, match=f"cell {empty} holds no elite"):
        me.policy(empty)


class Drift(EnvBase):
    """N points that move by the first two action components for 5 steps: not a robot, a
    task env all the same (`hexrl.envs.contract`).

    Reports its fitness (x) as "score" and its descriptor (the squashed position) as "where".
    """

    fitness_key, descriptor_key = "score", "where"
    episode_steps = frames_per_episode = 5

    def fixed_observations(self):
        return None  # what it observes depends on its actions

    def run_fixed(self, action):
        raise NotImplementedError("no fast path: fixed_observations() is None")

    def like(self, num_envs, *, seed=None):
        return Drift(num_envs)

    def get_state(self):
        return {"position": self.position.clone(), "t": self.t}

    def set_state(self, state):
        self.position, self.t = state["position"].clone(), state["t"]

    def __init__(self, n: int) -> None:
        super().__init__(batch_size=torch.Size([n]))
        flag = Categorical(2, shape=(n, 1), dtype=torch.bool)
        self.observation_spec = Composite(
            observation=Unbounded((n, 2)),
            score=Unbounded((n, 1)),
            where=Bounded(0, 1, (n, 2)),
            shape=(n,),
        )
        self.action_spec = Bounded(-1.0, 1.0, (n, 18))
        self.reward_spec = Unbounded((n, 1))
        self.done_spec = Composite(done=flag, terminated=flag.clone(), shape=(n,))

    def _out(self, done: bool) -> TensorDict:
        n = self.batch_size[0]
        flag = torch.full((n, 1), done)
        return TensorDict(
            observation=self.position.clone(),
            score=self.position[:, :1].clone(),
            where=torch.sigmoid(self.position),
            done=flag,
            terminated=flag.clone(),
            reward=torch.zeros(n, 1),
            batch_size=self.batch_size,
        )

    def _reset(self, tensordict, **kwargs):
        self.position, self.t = torch.zeros(self.batch_size[0], 2), 0
        out = self._out(False)
        del out["reward"]
        return out

    def _step(self, tensordict):
        self.position = self.position + tensordict["action"][:, :2]
        self.t += 1
        return self._out(self.t >= 5)

    def _set_seed(self, seed):
        pass


def test_evaluate_takes_any_env_of_the_task_contract_and_refuses_others():
    mlp = MLP(2, 18, [3])
    params = torch.rand(5, mlp.num_params, generator=torch.Generator().manual_seed(0)) - 0.5
    result = evaluate(Drift(3), mlp, params)  # 2 collected batches of 3 slots, the last padded
    position = torch.zeros(5, 2)
    for _ in range(5):  # the same episodes, by hand
        position = position + mlp(params, position[:, None])[:, 0, :2]
    torch.testing.assert_close(result.fitness, position[:, 0])
    torch.testing.assert_close(result.descriptor, torch.sigmoid(position))
    assert not result.diverged.any()
    with pytest.raises(TypeError, match="Evaluator needs an env that implements hexrl's task"):
        evaluate(GymEnv("Pendulum-v1"), MLP(3, 1, [2]), torch.zeros(1, 13))


def test_map_elites_runs_on_a_task_env_that_is_not_a_robot():
    me = MAPElites(Drift(4), hidden=[3], bins=3, batch_size=4, initial_batches=1, seed=0)
    metrics = me.step()
    metrics = me.step()
    assert me.frames == 2 * 4 * 5 and me.archive.descriptor_dim == 2
    assert metrics["train/best_score"] == me.archive.max_fitness > 0
    assert me.archive.num_cells == 9 and me.headline() == "train/best_score"
    # The picture's colour bar is labelled with the contract's fitness key and unit: Drift
    # names no unit, a robot names metres.
    assert fitness_unit(me.env) == "" and _colour_bar(me.figure()) == "score"
    robot = MAPElites(
        LocomotionEnv(controller="open_loop", num_envs=4, num_threads=1),
        hidden=[2], batch_size=4, initial_batches=1, seed=0,
    )  # fmt: skip
    robot.step()
    assert fitness_unit(robot.env) == "m" and _colour_bar(robot.figure()) == "distance (m)"


def _colour_bar(fig) -> str:
    return fig.axes[-1].get_ylabel()


def test_archive_picture_puts_each_cell_in_its_nested_square(tmp_path):
    archive = GridArchive(num_params=1, bins=2)
    legs = torch.tensor([[1.0, 0, 0, 0, 0, 1.0]])  # outer row 1, inner column 1
    archive.insert(torch.zeros(1, 1), torch.tensor([1.0]), legs)
    image = archive_image(archive, cell_pixels=4)  # 8 x 8 cells of 4 pixels
    assert image.shape == (3, 32, 32) and image.min() >= 0 and image.max() <= 1
    coloured = (image != 0.9).any(0) & (image != 1.0).any(0) & (image != 0.6).any(0)
    rows, cols = coloured.nonzero().T
    assert set((rows // 4).tolist()) == {4} and set((cols // 4).tolist()) == {1}
    path = save_archive_figure(archive, tmp_path / "archive.png")
    assert path.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    ("dims", "descriptor", "shape", "cell"),
    [
        (4, [1.0, 0.0, 0.0, 1.0], (9, 9), (6, 2)),  # the Ant: two levels of 3 x 3
        (3, [0.5, 1.0, 1.0], (9, 3), (5, 2)),  # odd: rows split twice, columns once
        (1, [1.0], (3, 1), (2, 0)),
    ],
)
def test_the_archive_picture_draws_any_number_of_dimensions(dims, descriptor, shape, cell):
    archive = GridArchive(num_params=1, bins=3, descriptor_dim=dims)
    archive.insert(torch.zeros(1, 1), torch.tensor([2.0]), torch.tensor([descriptor]))
    image = archive_image(archive, cell_pixels=4)
    assert image.shape == (3, 4 * shape[0], 4 * shape[1])
    coloured = (image != 0.9).any(0) & (image != 1.0).any(0) & (image != 0.6).any(0)
    rows, cols = coloured.nonzero().T
    assert set((rows // 4).tolist()) == {cell[0]} and set((cols // 4).tolist()) == {cell[1]}
