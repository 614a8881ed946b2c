"""The "warp" backend on the CPU: the `PhysicsBackend` contract, agreement with "mujoco", and
training on it through the config.

MuJoCo Warp compiles its kernels on first use (one to two minutes of one core: 100 s on the
slower of this project's machines) and caches them on disk (`~/.cache/warp`), so only the first
test of a fresh machine pays for it. The tests keep to a handful of worlds: on the CPU every
world of a kernel runs on one core.
"""

from __future__ import annotations

import pytest
import torch

pytest.importorskip("mujoco_warp", reason="the 'warp' extra is not installed")

import hexrl
from hexrl.cli import main
from hexrl.envs import MujocoBackend, WarpBackend, action_to_control, random_gaits
from tests.conftest import step_through

# Full episodes of random periodic gaits on both backends; the tests below read them.
GAITS = 6
STEPS = 333


@pytest.fixture(scope="module")
def episodes():
    target = action_to_control(random_gaits(GAITS, seed=1))  # [6, 333, 18] float64
    zeros = torch.zeros(GAITS, 18, dtype=torch.float64)
    warp = WarpBackend(GAITS, device="cpu").run_episodes(target, zeros, zeros)
    mujoco = MujocoBackend(GAITS, num_threads=1).run_episodes(target, zeros, zeros)
    return warp, mujoco


def zeros(n: int) -> torch.Tensor:
    return torch.zeros(n, 18, dtype=torch.float64)


def test_trajectories_agree_with_mujoco_to_float32_rounding_until_contacts_split_them(episodes):
    warp, mujoco = episodes
    assert warp.qpos.dtype == torch.float32 and warp.qpos.shape == (GAITS, STEPS + 1, 25)
    gap = (warp.qpos.double() - mujoco.qpos).abs().amax(-1)  # [6, 334] worst coordinate
    assert gap[:, 0].max() < 1e-7  # the same initial state, to float32 rounding
    # 1.5 s of walking, contacts coming and going, and still float32 rounding. This needs the
    # box-box routine of the C engine (not GJK) for leg-against-leg contacts.
    assert gap[:, :101].max() < 1e-5
    assert not warp.diverged.any() and not mujoco.diverged.any()


def test_distance_and_descriptor_agree_with_mujoco_over_a_full_episode(episodes):
    warp, mujoco = episodes
    distance = [t.qpos[:, -1, 0].double() - t.qpos[:, 0, 0].double() for t in (warp, mujoco)]
    descriptor = [t.contact.double().mean(1) for t in (warp, mujoco)]
    gap = (distance[0] - distance[1]).abs()
    # The README's tolerance: the median episode within 1 mm; a few split on a contact event
    # late in the episode (chaos, as a 1e-7 rad nudge does to the C engine) but stay close.
    assert gap.median() < 1e-3 and gap.max() < 0.1, gap
    assert (descriptor[0] - descriptor[1]).abs().mean() < 0.01
    # Contacts at every control step: the same in at least 98% of (episode, step, leg).
    assert (warp.contact == mujoco.contact).double().mean() > 0.98


def test_stepping_is_bitwise_run_episodes_and_independent_of_the_number_of_worlds():
    target = action_to_control(random_gaits(5, seed=2)[:, :40])  # [5, 40, 18]
    three = WarpBackend(3, device="cpu")
    three.reset(torch.ones(3, dtype=torch.bool), zeros(3), zeros(3))
    qpos, contact = [three.qpos.clone()], []
    for t in range(40):
        assert not three.step(target[:3, t]).any()
        qpos.append(three.qpos.clone())
        contact.append(three.contact.clone())
    traj = WarpBackend(1, device="cpu").run_episodes(target, zeros(5), zeros(5))
    assert torch.equal(traj.qpos[:3], torch.stack(qpos, 1))
    assert torch.equal(traj.contact[:3], torch.stack(contact, 1))
    assert torch.equal(traj.qvel[:3], three.qvel)


def test_a_bad_target_diverges_only_its_world_which_keeps_its_state():
    backend = WarpBackend(3, device="cpu")
    target = zeros(3)
    for _ in range(20):  # dropped from 15 cm, standing on six feet
        backend.step(target)
    before = backend.qpos.clone()
    target[1, 4] = float("nan")
    assert backend.step(target).tolist() == [False, True, False]
    assert torch.equal(backend.qpos[1], before[1])
    assert not backend.contact[1].any() and backend.contact[[0, 2]].all()
    assert not torch.equal(backend.qpos[0], before[0])


def test_a_diverged_episode_stays_frozen_and_leaves_the_others_alone():
    target = action_to_control(random_gaits(2, seed=5)[:, :30])
    target[1, 20:] = float("nan")  # from step 20 on: the physics refuses it
    backend = WarpBackend(1, device="cpu")
    traj = backend.run_episodes(target, zeros(2), zeros(2))
    assert traj.diverged[1].nonzero().flatten().tolist() == [20] and not traj.diverged[0].any()
    assert (traj.qpos[1, 21:] == traj.qpos[1, 20]).all() and not traj.contact[1, 20:].any()
    alone = backend.run_episodes(target[:1], zeros(1), zeros(1))
    assert torch.equal(alone.qpos[0], traj.qpos[0])


def test_a_huge_velocity_diverges_as_in_the_c_engine_and_the_state_is_views_of_warp_arrays():
    backend = WarpBackend(3, device="cpu")
    data = backend._worlds.data
    # Zero-copy: the tensors the task reads are Warp's own memory, before and after a step.
    for _ in range(2):
        assert backend.qpos.data_ptr() == data.qpos.ptr
        assert backend.qvel.data_ptr() == data.qvel.ptr
        backend.step(zeros(3))
    state = backend.state_dict()
    state["qvel"][2, 10] = 2e10  # beyond mjMAXVAL, where the C engine warns
    backend.load_state_dict(state)
    assert backend.step(zeros(3)).tolist() == [False, False, True]
    assert backend.qvel[2, 10] == 2e10  # kept from before the step


def test_an_overflowing_contact_buffer_counts_as_a_divergence():
    # Landing, every world gets 6 foot contacts; room for 2 per world overflows.
    backend = WarpBackend(2, device="cpu", nconmax=2)
    for _ in range(20):
        before = backend.qpos.clone()
        bad = backend.step(zeros(2))
        if bad.any():
            break
    assert bad.all() and torch.equal(backend.qpos, before)
    assert torch.equal(backend.step(zeros(2)), bad)  # stuck: the landing overflows again


def test_the_env_runs_on_warp_with_the_same_specs_and_resumes_bitwise():
    from torchrl.envs.utils import check_env_specs

    env = hexrl.make_env(
        "hexapod", backend="warp", device="cpu", controller="closed_loop", num_envs=2, seed=3
    )
    assert env.device == torch.device("cpu") and env.backend_name == "warp"
    check_env_specs(env)
    action = (torch.rand(2, 12, 18, generator=torch.Generator().manual_seed(0)) * 2 - 1) * 0.8
    first = step_through(env, action[:, :6])
    assert first["observation"].dtype == torch.float32 and first["reward"].dtype == torch.float32
    state = env.get_state()

    def go_on() -> torch.Tensor:
        td, out = first[:, -1].clone(), []
        for t in range(6, 12):
            td["action"] = action[:, t]
            td = env.step(td)["next"]
            out.append(td["observation"])
        return torch.stack(out)

    expected = go_on()
    env.set_state(state)
    assert torch.equal(go_on(), expected)
    env.close()


def test_the_ant_runs_on_warp_and_agrees_until_its_feet_first_touch_the_ground():
    from torchrl.envs.utils import check_env_specs

    env = hexrl.make_env("ant", backend="warp", device="cpu", controller="closed_loop", num_envs=2)
    check_env_specs(env)
    assert env.action_spec.shape == (2, 8) and env.observation_spec["descriptor"].shape == (2, 4)
    target = action_to_control(random_gaits(2, seed=0, robot="ant")[:, :6], "ant")
    zeros8 = torch.zeros(2, 8, dtype=torch.float64)
    warp = WarpBackend(2, device="cpu", robot="ant").run_episodes(target, zeros8, zeros8)
    mujoco = MujocoBackend(2, num_threads=1, robot="ant").run_episodes(target, zeros8, zeros8)
    gap = (warp.qpos.to(torch.float64) - mujoco.qpos).abs().amax(-1)  # [2, 7]
    # Falling from 0.75 m for 3 control steps (0.15 s), the two engines agree to float32
    # rounding; from the first ground contact on they part by centimetres, unlike the
    # hexapod's micrometres (README: not the integrator, not the geoms' margins).
    assert (gap[:, :4] < 1e-5).all()


def test_bad_arguments_are_errors_that_name_them():
    with pytest.raises(ValueError, match="num_threads must be None for backend 'warp'"):
        WarpBackend(2, device="cpu", num_threads=2)
    with pytest.raises(ValueError, match="device must be 'cuda', 'cuda:K' or 'cpu', got 'mps'"):
        WarpBackend(2, device="mps")
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="device 'cuda' needs an NVIDIA GPU"):
            WarpBackend(2)
    backend = WarpBackend(2, device="cpu")
    mujoco_state = MujocoBackend(2, num_threads=1).state_dict()
    with pytest.raises(ValueError, match="state has no 'qpos' entry: it is not a 'warp'"):
        backend.load_state_dict(mujoco_state)
    three = WarpBackend(3, device="cpu").state_dict()
    with pytest.raises(
        ValueError, match=r"state\['qpos'\] must have shape \[2, 25\], got \[3, 25\]"
    ):
        backend.load_state_dict(three)


# A Warp episode on the CPU takes about 12 s (some 36 ms a control step, whatever the number
# of worlds), so each case plays two batches of episodes. MAP-Elites: no evaluation hook (its
# best is an elite's own episode), and `hexrl evaluate` replays it from the checkpoint.
# PPO: the Evaluation hook scores its mean action (`evaluate_policy`, `hexrl evaluate`'s too).
TINY_MAP_ELITES = """
seed: 0
total_frames: 1332
env: {controller: open_loop, num_envs: 4, backend: warp, device: cpu}
algorithm: {name: map_elites, hidden: [2, 2], batch_size: 4, initial_batches: 1}
"""
TINY_PPO = """
seed: 0
total_frames: 256
env: {controller: closed_loop, num_envs: 4, backend: warp, device: cpu}
algorithm: {name: ppo, hidden: [3], frames_per_batch: 256, num_minibatches: 4, num_epochs: 1}
evaluation: {every: 256, episodes: 2}
"""


@pytest.mark.slow
@pytest.mark.parametrize(
    ("text", "metric", "replay"),
    [(TINY_MAP_ELITES, "train/best_distance", True), (TINY_PPO, "eval/distance", False)],
    ids=["map_elites", "ppo"],
)
def test_map_elites_and_ppo_train_on_warp_through_the_config(
    tmp_path, capsys, text, metric, replay
):
    config = tmp_path / "run.yaml"
    config.write_text(text)
    assert main(["train", str(config), f"run_dir={tmp_path / 'run'}"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    frames = int(last.split()[0].replace(",", ""))
    distance = float(last.split(f"{metric} ")[1].split()[0])
    assert frames >= int(text.split("total_frames: ")[1].split()[0])
    assert abs(distance) < 5  # metres in 5 s: a real evaluation, not a sentinel
    if replay:
        assert main(["evaluate", str(tmp_path / "run"), "--episodes", "2"]) == 0
        replayed = float(capsys.readouterr().out.splitlines()[-1].split()[2])
        assert replayed == pytest.approx(distance, abs=1e-3)


@pytest.mark.gpu
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs an NVIDIA GPU")
def test_on_cuda_the_graph_replays_the_uncaptured_step_and_the_state_stays_on_the_gpu():
    target = action_to_control(random_gaits(4, seed=4)[:, :30]).cuda()
    runs = []
    for use_graph in (True, False):
        backend = WarpBackend(4, device="cuda", use_graph=use_graph)
        for t in range(30):
            backend.step(target[:, t])
        assert backend.qpos.device.type == "cuda"
        runs.append(backend.qpos.clone())
    torch.testing.assert_close(runs[0], runs[1], rtol=0, atol=1e-5)
    cpu = WarpBackend(4, device="cpu")
    for t in range(30):
        cpu.step(target[:, t].cpu())
    torch.testing.assert_close(runs[0].cpu(), cpu.qpos, rtol=0, atol=1e-4)
