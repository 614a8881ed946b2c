"""Doctest collection: the Warp backend's examples need the optional `warp` extra."""

import importlib.util

collect_ignore = []
if importlib.util.find_spec("mujoco_warp") is None:
    collect_ignore.append("hexrl/envs/warp_backend.py")
