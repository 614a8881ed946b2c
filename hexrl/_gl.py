"""Which OpenGL platform MuJoCo's renderer uses, chosen before MuJoCo is imported."""

from __future__ import annotations

import os
import sys

GL_HELP = (
    "on a machine without a display set MUJOCO_GL=egl (needs libEGL: a GPU driver, or Mesa's "
    "`apt install libegl1`) or MUJOCO_GL=osmesa (software, slower: `apt install libosmesa6`) "
    "before mujoco is imported; with a display, MUJOCO_GL=glfw"
)
"""What to do where MuJoCo's renderer finds no OpenGL context."""


def default_gl() -> None:
    """Picks EGL for MuJoCo's renderer on a Linux machine without a display, where MuJoCo's
    own default (GLFW) needs one.

    MuJoCo reads `MUJOCO_GL` once, when it is first imported, so `import hexrl` calls this
    (it imports no MuJoCo itself); a value the user set is kept.
    """
    headless = not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if sys.platform.startswith("linux") and headless:
        os.environ.setdefault("MUJOCO_GL", "egl")
