"""Rendering: scenes, recordings, videos, the gallery, `hexrl render`, the Gymnasium render
mode and the Video hook. Frames are small (64 x 48) to keep the software renderer quick."""

from __future__ import annotations

import io
import os
import subprocess
import sys
from pathlib import Path

import gymnasium
import imageio.v3 as iio
import numpy as np
import pytest
import torch
from PIL import Image

import hexrl
from hexrl.algorithms import evaluate_policy
from hexrl.algorithms.archive import GridArchive
from hexrl.cli import main
from hexrl.policies import MLP, export_policy
from hexrl.render import (
    Scene,
    diverse_cells,
    encode,
    frame_stride,
    load_policy_file,
    record_episodes,
    render_policy,
    tile,
)

SIZE = ["--width", "64", "--height", "48"]
FRAMES = 333 // 2 + 1  # a hexapod episode at 33.3 frames/s: steps 0, 2, ..., 332


def decode(path: Path) -> np.ndarray:
    return iio.imread(path, extension=path.suffix)


def assert_walks(video: np.ndarray, frames: int = FRAMES, shape=(48, 64, 3)) -> None:
    """The video has `frames` frames of `shape`, none blank, and the picture changes."""
    assert video.shape == (frames, *shape)
    assert all(frame.std() > 5 for frame in video)  # not one colour
    moving = [np.abs(video[k].astype(int) - video[k + 1]).mean() for k in range(0, frames - 1, 20)]
    assert np.median(moving) > 0.5


def test_scene_draws_the_robot_where_its_pose_puts_it():
    with Scene("hexapod", width=96, height=72) as scene:
        qpos = scene.model.qpos0.copy()
        still = scene.frame(qpos)
        assert still.shape == (72, 96, 3) and still.dtype == np.uint8 and still.std() > 10
        assert np.array_equal(scene.frame(qpos), still)  # deterministic
        bent = qpos.copy()
        bent[7:] += 0.6  # every joint
        assert np.abs(scene.frame(bent).astype(int) - still).mean() > 1
        with pytest.raises(ValueError, match=r"qpos must have shape \[25\] \(hexapod\), got \[3\]"):
            scene.frame(np.zeros(3))
    with pytest.raises(ValueError, match="width must be an int >= 16 pixels, got 8"):
        Scene("hexapod", width=8)
    with Scene("ant", width=64, height=48) as ant:
        assert ant.frame(ant.model.qpos0).std() > 10


def test_a_recording_is_the_evaluated_episode(make_hexapod):
    mlp = MLP(18, 18, [3])
    policy = mlp.module(torch.rand(mlp.num_params, generator=torch.Generator().manual_seed(0)))
    recorded = record_episodes(make_hexapod(controller="closed_loop", num_envs=3, seed=4), policy)
    evaluated = evaluate_policy(make_hexapod(controller="closed_loop", num_envs=3, seed=4), policy)
    assert torch.equal(recorded.distance[:, -1], evaluated.fitness)
    assert torch.equal(recorded.descriptor, evaluated.descriptor)
    assert recorded.qpos.shape == (3, 334, 25) and recorded.length.tolist() == [333] * 3
    walked = (recorded.qpos[:, -1, 0] - recorded.qpos[:, 0, 0]).float()
    torch.testing.assert_close(walked, evaluated.fitness)
    assert recorded.distance[:, 0].eq(0).all() and recorded.control_dt == 0.015
    with pytest.raises(ValueError, match="env must be a robot's LocomotionEnv"):
        record_episodes(gymnasium.make("hexrl/Hexapod-v0"), policy)


def test_frame_stride_plays_in_real_time():
    assert frame_stride(0.015) == (2, pytest.approx(33.333333))
    assert frame_stride(0.015, fps=100) == (1, pytest.approx(66.666667))
    with pytest.raises(ValueError, match="fps must be > 0, got 0"):
        frame_stride(0.015, fps=0)


def test_tile_lays_videos_out_in_a_grid():
    videos = [np.full((2, 4, 6, 3), k, np.uint8) for k in (1, 2, 3)]
    grid = tile(videos)  # 2 columns, 2 rows, the fourth place black
    assert grid.shape == (2, 8, 12, 3)
    assert grid[0, 0, 0, 0] == 1 and grid[0, 0, 6, 0] == 2 and grid[0, 4, 0, 0] == 3
    assert grid[0, 4, 6, 0] == 0
    with pytest.raises(ValueError, match="videos must share one shape"):
        tile([videos[0], np.zeros((2, 4, 4, 3), np.uint8)])


def test_gif_frames_last_whole_ticks_and_mp4_pads_odd_sides():
    frames = np.random.default_rng(0).integers(0, 255, (5, 33, 47, 3), dtype=np.uint8)
    gif = Image.open(io.BytesIO(encode(frames, ".gif", 1 / 0.03)))
    assert gif.n_frames == 5 and gif.info["duration"] == 30 and gif.info["loop"] == 0
    mp4 = iio.imread(encode(frames, ".mp4", 25.0), extension=".mp4")
    assert mp4.shape == (5, 34, 48, 3)  # padded to even sides for H.264
    with pytest.raises(ValueError, match=r"frames must be \[F, H, W, 3\] uint8"):
        encode(frames.astype(np.float32), ".gif", 25.0)


def test_diverse_cells_takes_the_fittest_of_far_apart_groups():
    archive = GridArchive(num_params=1, bins=5, descriptor_dim=2)
    with pytest.raises(ValueError, match="a gallery of 2 needs 2 elites; the archive is empty"):
        diverse_cells(archive, 2)
    low = torch.tensor([[0.0, 0.0], [0.0, 0.25], [0.25, 0.0]])
    high = torch.tensor([[1.0, 1.0], [1.0, 0.75], [0.75, 1.0]])
    fitness = torch.tensor([0.1, 0.3, 0.2, 0.5, 0.4, 0.6])
    archive.insert(torch.zeros(6, 1), fitness, torch.cat([low, high]))
    cells = diverse_cells(archive, 2)
    assert cells == archive.cell_of(torch.tensor([[0.75, 1.0], [0.0, 0.25]])).tolist()
    assert sorted(diverse_cells(archive, 6)) == sorted(archive.filled.nonzero().flatten().tolist())
    with pytest.raises(ValueError, match="a gallery of 7 needs 7 elites; the archive has 6"):
        diverse_cells(archive, 7)


RUNS = {
    "map_elites_open": """
seed: 1
total_frames: 8000
env: {controller: open_loop, num_envs: 8, num_threads: 1}
algorithm: {name: map_elites, hidden: [2, 2], batch_size: 8, bins: 3, param_range: 5.0}
checkpoint: {every: null}
log: {tensorboard: false, progress: false}
""",
    "ppo_closed": """
seed: 1
total_frames: 512
env: {controller: closed_loop, num_envs: 4, num_threads: 1}
algorithm: {name: ppo, hidden: [3, 4], frames_per_batch: 256, num_minibatches: 4, num_epochs: 1}
checkpoint: {every: null}
log: {tensorboard: false, progress: false}
""",
    "random_search_closed": """
seed: 2
total_frames: 2000
env: {controller: closed_loop, num_envs: 3, num_threads: 1}
algorithm: {name: random_search, hidden: [2, 2], population_size: 3}
checkpoint: {every: null}
log: {tensorboard: false, progress: false}
""",
}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Finished tiny runs of each algorithm, by name."""
    root = tmp_path_factory.mktemp("render")
    out = {}
    for name, text in RUNS.items():
        (root / f"{name}.yaml").write_text(text)
        assert main(["train", str(root / f"{name}.yaml"), f"run_dir={root / name}"]) == 0
        out[name] = root / name
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", list(RUNS))
def test_hexrl_render_draws_each_algorithms_policy(runs, name, tmp_path, capsys):
    out = tmp_path / "gait.mp4"
    assert main(["render", str(runs[name]), "--out", str(out), *SIZE]) == 0
    assert capsys.readouterr().out.strip() == str(out)
    video = decode(out)
    assert_walks(video)
    meta = iio.immeta(out, extension=".mp4")
    assert meta["fps"] == pytest.approx(33.33) and meta["duration"] == pytest.approx(5.01)


@pytest.mark.slow
def test_render_of_several_episodes_a_cell_and_an_exported_policy(runs, tmp_path, capsys):
    run = runs["map_elites_open"]
    assert main(["render", str(run), "--episodes", "2", "--out", str(tmp_path / "two.gif"),
                 *SIZE]) == 0  # fmt: skip
    assert_walks(decode(tmp_path / "two.gif"), frames=2 * FRAMES)
    algorithm, _, _ = hexrl.builders.load_run(run)
    cell = int(algorithm.archive.filled.nonzero()[-1])
    assert main(["export", str(run), "--cell", str(cell), "-o", str(tmp_path / "policy.pt")]) == 0
    capsys.readouterr()
    policy, drives = load_policy_file(tmp_path / "policy.pt")
    assert drives == {"robot": "hexapod", "controller": "open_loop"}
    env = hexrl.make_env("hexapod", controller="open_loop", num_envs=1, num_threads=1)
    from_file = record_episodes(env, policy)
    from_cell = record_episodes(env, algorithm.policy(cell))
    assert torch.equal(from_file.qpos, from_cell.qpos)
    assert from_file.distance[0, -1] == algorithm.archive.fitness[cell]
    assert main(["render", str(tmp_path / "policy.pt"), *SIZE]) == 0
    assert_walks(decode(tmp_path / "gait.mp4"))
    # A file exported without what it drives needs --robot and --controller.
    export_policy(algorithm.policy(cell), tmp_path / "bare.pt")
    with pytest.raises(ValueError, match="does not say which robot and controller it drives"):
        render_policy(tmp_path / "bare.pt", tmp_path / "bare.mp4")
    assert main(["render", str(tmp_path / "bare.pt"), "--robot", "hexapod", "--controller",
                 "open_loop", "--out", str(tmp_path / "bare.gif"), *SIZE]) == 0  # fmt: skip
    assert_walks(decode(tmp_path / "bare.gif"))


@pytest.mark.slow
def test_the_gallery_tiles_far_apart_elites(runs, tmp_path, capsys):
    run = runs["map_elites_open"]
    out = tmp_path / "gallery.mp4"
    assert main(["render", str(run), "--gallery", "4", "--out", str(out), *SIZE]) == 0
    printed = capsys.readouterr().out.strip()
    cells = [int(c) for c in printed.split("cells ")[1].split(", ")]
    algorithm, _, _ = hexrl.builders.load_run(run)
    assert cells == diverse_cells(algorithm.archive, 4) and len(set(cells)) == 4
    assert algorithm.archive.filled[cells].all()
    fitness = algorithm.archive.fitness[cells]
    assert (fitness[:-1] >= fitness[1:]).all()  # fittest first
    assert_walks(decode(out), shape=(96, 128, 3))


@pytest.mark.slow
def test_render_errors_name_the_problem(runs, tmp_path, capsys):
    me = str(runs["map_elites_open"])
    algorithm, _, _ = hexrl.builders.load_run(me)
    empty = int((~algorithm.archive.filled).nonzero()[0])
    (tmp_path / "file").write_text("")
    cases = [
        ([me, "--cell", str(empty)], f"cell {empty} holds no elite"),
        ([me, "--out", str(tmp_path / "file" / "gait.mp4")], "cannot create its folder"),
        ([me, "--out", str(tmp_path / "gait.avi")], "out must end in .mp4 or .gif"),
        ([me, "--gallery", "1000"], "a gallery of 1000 needs 1000 elites; the archive has"),
        ([me, "--gallery", "2", "--cell", "3"], "no --cell or --episodes"),
        ([str(runs["random_search_closed"]), "--gallery", "2"], "ran random_search"),
        ([str(tmp_path / "nothing")], "holds no checkpoint"),
        ([str(tmp_path / "file")], "is not a TorchScript policy"),
        ([me, "--episodes", "0"], "--episodes must be >= 1, got 0"),
    ]
    for argv, message in cases:
        assert main(["render", *argv]) == 2, argv
        assert message in capsys.readouterr().err, argv
    assert not list(tmp_path.glob("*.mp4")) and not list(
        tmp_path.glob(".*")
    )  # nothing half-written


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="EGL is the Linux default")
def test_import_hexrl_picks_egl_without_a_display_and_keeps_a_choice():
    code = "import os, hexrl; print(os.environ.get('MUJOCO_GL'))"
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env.pop("MUJOCO_GL", None)
    run = [sys.executable, "-c", code]
    assert subprocess.run(run, env=env, capture_output=True, text=True).stdout.strip() == "egl"
    kept = subprocess.run(run, env={**env, "MUJOCO_GL": "osmesa"}, capture_output=True, text=True)
    assert kept.stdout.strip() == "osmesa"
    shown = subprocess.run(run, env={**env, "DISPLAY": ":0"}, capture_output=True, text=True)
    assert shown.stdout.strip() == "None"  # with a display, MuJoCo's own default


@pytest.mark.skipif(bool(os.environ.get("DISPLAY")), reason="GLFW works where a display exists")
def test_a_missing_opengl_context_is_a_clear_error():
    code = "import hexrl.render as r; r.Scene('hexapod')"
    env = {**os.environ, "MUJOCO_GL": "glfw"}  # GLFW needs a display, and there is none
    result = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert result.returncode != 0
    assert "MuJoCo's renderer has no OpenGL context (MUJOCO_GL='glfw'" in result.stderr
    assert "set MUJOCO_GL=egl" in result.stderr and "MUJOCO_GL=osmesa" in result.stderr


def test_the_gymnasium_env_renders_for_gymnasiums_and_torchrls_recorders(tmp_path):
    env = gymnasium.make("hexrl/Hexapod-v0", render_mode="rgb_array", width=64, height=48)
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (48, 64, 3) and first.dtype == np.uint8 and first.std() > 5
    for _ in range(20):
        env.step(env.action_space.sample())
    assert np.abs(env.render().astype(int) - first).mean() > 0.5
    env.close()
    plain = gymnasium.make("hexrl/Hexapod-v0")
    plain.reset(seed=0)
    assert plain.render() is None  # no render mode
    with pytest.raises(
        ValueError, match=r"render_mode must be None or one of \['human', 'rgb_array'\], got 'rgb'"
    ):
        gymnasium.make("hexrl/Hexapod-v0", render_mode="rgb")
    # Gymnasium's recorder: one video per episode, at the env's real-time frame rate.
    recorded = gymnasium.wrappers.RecordVideo(
        gymnasium.make("hexrl/Hexapod-v0", render_mode="rgb_array", width=64, height=48),
        str(tmp_path / "videos"),
        episode_trigger=lambda episode: True,
    )
    recorded.reset(seed=0)
    done = False
    while not done:
        *_, terminated, truncated, _ = recorded.step(recorded.action_space.sample())
        done = terminated or truncated
    recorded.close()
    (path,) = (tmp_path / "videos").glob("*.mp4")
    assert decode(path).shape == (333, 48, 64, 3)  # a frame a step of the 333
    assert iio.immeta(path, extension=".mp4")["fps"] == pytest.approx(66.67)
    # TorchRL's pixel observations (what its VideoRecorder reads).
    from torchrl.envs import GymEnv, TransformedEnv
    from torchrl.record import VideoRecorder
    from torchrl.record.loggers import CSVLogger

    env = GymEnv("hexrl/Hexapod-v0", from_pixels=True, pixels_only=False, width=64, height=48)
    pixels = env.rollout(3)["next", "pixels"]
    assert pixels.shape == (3, 48, 64, 3) and pixels.dtype == torch.uint8
    logger = CSVLogger("gaits", log_dir=str(tmp_path / "csv"), video_format="pt")
    recorder = VideoRecorder(logger, tag="gait", skip=1)
    TransformedEnv(env, recorder).rollout(5)
    recorder.dump()
    video = torch.load(tmp_path / "csv" / "gaits" / "videos" / "gait_0.pt")
    assert video.shape == (1, 6, 3, 48, 64)  # the reset and 5 steps, channels first


@pytest.mark.slow
def test_the_video_hook_logs_an_episode_gif_to_tensorboard(make_search, tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from hexrl.hooks import TensorBoard, Video

    search = make_search(controller="closed_loop")
    hooks = [TensorBoard(), Video(every=2 * 4 * 333, width=64, height=48)]
    hexrl.Trainer(search, 3 * 4 * 333, hooks=hooks, seed=0, run_dir=tmp_path).train()
    events = EventAccumulator(str(tmp_path / "tensorboard"), size_guidance={"images": 0})
    images = events.Reload().Images("eval/video")
    assert [image.step for image in images] == [2 * 4 * 333, 3 * 4 * 333]  # due, and the end
    video = iio.imread(images[-1].encoded_image_string, extension=".gif")
    assert_walks(video)
    with pytest.raises(ValueError, match="the Video hook logs to TensorBoard"):
        hexrl.Trainer(search, 1, hooks=[Video(every=1)], seed=0, run_dir=tmp_path / "b").train()


def test_log_video_every_adds_the_hook_where_it_can_draw():
    from hexrl.builders import build_hooks
    from hexrl.config import load_config
    from hexrl.hooks import Video

    config = load_config("random_search/open_loop", ["log.video_every=100000"])
    (video,) = [h for h in build_hooks(config) if isinstance(h, Video)]
    assert video.schedule.every == 100_000
    with pytest.raises(ValueError, match=r"video_every \(5\) logs to TensorBoard"):
        load_config("random_search/open_loop", ["log.video_every=5", "log.tensorboard=false"])
    with pytest.raises(ValueError, match=r"log\.video_every draws hexrl's robots"):
        load_config("ppo/gym_mujoco", ["log.video_every=5"])
