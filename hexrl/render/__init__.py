"""Rendering: videos of a policy's episodes, drawn headless by MuJoCo's renderer.

- `Scene`: a robot drawn from a camera that follows it; `frame(qpos)` is an image.
- `record_episodes(env, policy)`: N episodes with the robot's pose at every step.
- `episode_frames`, `tile`, `write_video`: captioned real-time frames, side-by-side grids,
  MP4 and GIF files (imageio).
- `render_policy`, `render_gallery`: a run's policy, or far-apart elites of its archive
  (`diverse_cells`), as a video file: what `hexrl render` runs.

Rendering needs an OpenGL context: `import hexrl` picks EGL on a Linux machine without a
display (`MUJOCO_GL=egl`); `RenderError` says what to install where it is missing.
"""

from hexrl._lazy import lazy_attributes

_WHERE = {
    **dict.fromkeys(["RenderError", "Scene"], "hexrl.render.scene"),
    **dict.fromkeys(["Recording", "record_episodes"], "hexrl.render.recording"),
    **dict.fromkeys(
        ["VIDEO_SUFFIXES", "caption", "encode", "episode_frames", "frame_stride", "tile"],
        "hexrl.render.video",
    ),
    **dict.fromkeys(["check_video_path", "write_video"], "hexrl.render.video"),
    **dict.fromkeys(["diverse_cells", "gallery_frames"], "hexrl.render.gallery"),
    **dict.fromkeys(["load_policy_file", "render_gallery", "render_policy"], "hexrl.render.run"),
}
__getattr__, __dir__ = lazy_attributes(__name__, _WHERE)
__all__ = sorted(_WHERE)
