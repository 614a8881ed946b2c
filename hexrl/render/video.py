"""Videos of recorded episodes: frames with captions, side-by-side tiles, MP4 and GIF files."""

from __future__ import annotations

import functools
import math
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from hexrl.render.recording import Recording
from hexrl.render.scene import Scene

VIDEO_SUFFIXES = (".mp4", ".gif")
"""The video files `write_video` encodes."""


def frame_stride(control_dt: float, fps: float = 30.0) -> tuple[int, float]:
    """Steps between drawn frames and the video's frame rate for real-time playback near `fps`.

    Every k-th step is drawn, k = round(1 / (fps * control_dt)) and at least 1, so a video of
    an episode lasts as long as the episode: the hexapod's 15 ms steps give k = 2 at
    33.3 frames/s (and GIF frames of 30 ms, a whole number of GIF's 10 ms ticks).

    Examples:
        >>> frame_stride(0.015)
        (2, 33.333333333333336)
        >>> frame_stride(0.05)  # the Ant: every step, 20 frames/s
        (1, 20.0)
    """
    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps!r}")
    stride = max(1, round(1 / (fps * control_dt)))
    return stride, 1 / (stride * control_dt)


@functools.cache  # read once, not for each of an episode's frames
def _font(size: int) -> ImageFont.ImageFont:
    return ImageFont.load_default(size=size)


def caption(frame: np.ndarray, lines: list[str]) -> np.ndarray:
    """`frame` `[H, W, 3]` uint8 with `lines` written at its top left on a dark band."""
    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image, "RGBA")
    size = max(10, frame.shape[0] // 22)
    font = _font(size)
    pad, step = size // 3, size + size // 4
    width = max(draw.textlength(line, font=font) for line in lines) if lines else 0
    draw.rectangle([0, 0, width + 2 * pad, len(lines) * step + pad], fill=(0, 0, 0, 140))
    for k, line in enumerate(lines):
        draw.text((pad, pad + k * step), line, font=font, fill=(255, 255, 255))
    return np.asarray(image)


def episode_frames(
    scene: Scene,
    recording: Recording,
    episode: int = 0,
    *,
    fps: float = 30.0,
    title: str | None = None,
) -> np.ndarray:
    """One recorded episode drawn at real-time speed: `[F, H, W, 3]` uint8.

    Each frame is captioned with the time and the distance walked so far (the recording's
    fitness), under `title` if given. A diverged episode's last frame repeats to its end.

    Args:
        scene: draws the recording's robot.
        recording: from `record_episodes`.
        episode: which of its N episodes.
        fps: the frame rate to approach (see `frame_stride`).
        title: a first caption line, e.g. the policy's name.

    Returns:
        F = T // stride + 1 frames (a recording's episodes all span its T steps).
    """
    if scene.robot.name != recording.robot:
        raise ValueError(
            f"scene draws the {scene.robot.name}, the recording is of the {recording.robot}"
        )
    if not 0 <= episode < recording.num_episodes:
        raise ValueError(f"episode must be in [0, {recording.num_episodes}), got {episode!r}")
    stride, _ = frame_stride(recording.control_dt, fps)
    steps = recording.qpos.shape[1] - 1
    frames = []
    for t in range(0, steps + 1, stride):
        lines = [f"t {t * recording.control_dt:4.2f} s   {recording.distance[episode, t]:+.3f} m"]
        image = scene.frame(recording.qpos[episode, t].numpy())
        frames.append(caption(image, [title, *lines] if title else lines))
    return np.stack(frames)


def tile(videos: list[np.ndarray], columns: int | None = None) -> np.ndarray:
    """Videos `[F, H, W, 3]` of one size side by side in a grid, row by row: `[F, rH, cW, 3]`
    with c = `columns` (default ceil(sqrt(n))) and r = ceil(n / c); empty places are black."""
    if not videos:
        raise ValueError("videos must hold at least one video, got none")
    shapes = {v.shape for v in videos}
    if len(shapes) != 1:
        raise ValueError(f"videos must share one shape [F, H, W, 3], got {sorted(shapes)}")
    n = len(videos)
    columns = columns or math.ceil(math.sqrt(n))
    rows = math.ceil(n / columns)
    f, h, w, c = videos[0].shape
    out = np.zeros((f, rows * h, columns * w, c), dtype=np.uint8)
    for k, video in enumerate(videos):
        r, col = divmod(k, columns)
        out[:, r * h : (r + 1) * h, col * w : (col + 1) * w] = video
    return out


def check_video_path(path: str | Path) -> Path:
    """`path` as a `Path` if a video can be written there: a known suffix and a writable
    folder (created if missing), checked before any frame is drawn.

    Raises:
        ValueError: another suffix, or a folder that cannot be created or written.
    """
    path = Path(path)
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"out must end in {' or '.join(VIDEO_SUFFIXES)}, got {str(path)!r}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ValueError(f"out {str(path)!r}: cannot create its folder ({error})") from error
    try:
        tempfile.TemporaryFile(dir=path.parent).close()  # removed by the system if we die
    except OSError as error:
        raise ValueError(f"out {str(path)!r}: its folder is not writable ({error})") from error
    return path


def encode(frames: np.ndarray, suffix: str, fps: float) -> bytes:
    """`[F, H, W, 3]` uint8 frames as the bytes of an MP4 (H.264 via imageio's ffmpeg
    plugin) or a looping GIF (Pillow)."""
    import imageio.v3 as iio

    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8 or not len(frames):
        raise ValueError(f"frames must be [F, H, W, 3] uint8 with F >= 1, got "
                         f"{list(frames.shape)} {frames.dtype}")  # fmt: skip
    suffix = suffix.lower()
    if suffix == ".gif":
        # GIF counts in 10 ms ticks and Pillow truncates: 1000 / 33.33 would be 2 ticks, not 3.
        duration = 10 * max(1, round(100 / fps))
        return iio.imwrite("<bytes>", frames, extension=".gif", duration=duration, loop=0)
    if suffix != ".mp4":
        raise ValueError(f"suffix must be one of {VIDEO_SUFFIXES}, got {suffix!r}")
    # H.264's yuv420p needs even sides: pad one black row or column rather than rescale.
    _, h, w, _ = frames.shape
    frames = np.pad(frames, ((0, 0), (0, h % 2), (0, w % 2), (0, 0)))
    return iio.imwrite("<bytes>", frames, extension=".mp4", fps=fps, codec="libx264",
                       macro_block_size=2)  # fmt: skip


def write_video(path: str | Path, frames: np.ndarray, fps: float) -> Path:
    """Writes `[F, H, W, 3]` uint8 frames as `path` (.mp4 or .gif) atomically; returns it."""
    from hexrl.checkpoint import write_atomic

    path = check_video_path(path)
    data = encode(frames, path.suffix, fps)
    write_atomic(path, lambda f: f.write(data))
    return path
