"""What a run ran on: package versions and hardware, recorded in its `result.json`, so that a
report says where its runs ran, not where the report happens to be written."""

from __future__ import annotations

import os
import platform
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

PACKAGES = ("hexrl", "torch", "torchrl", "tensordict", "mujoco", "ray", "scipy", "numpy")


def cpu_name() -> str:
    """The CPU's model name (`/proc/cpuinfo`), or what `platform` knows elsewhere."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def machine() -> dict[str, Any]:
    """This process's versions and hardware: packages, Python, platform, CPU, cores, torch's
    CPU capability and numpy's SIMD targets (what `hexrl.portable` makes irrelevant to
    MAP-Elites and random search, and PPO's numbers depend on in their last bits)."""
    import torch
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    packages = {}
    for name in PACKAGES:
        try:
            packages[name] = version(name)
        except PackageNotFoundError:
            packages[name] = None
    return {
        "packages": packages,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpu": cpu_name(),
        "cores": os.cpu_count(),
        "torch_capability": torch.backends.cpu.get_cpu_capability(),
        "numpy_simd": [f for f in __cpu_dispatch__ if __cpu_features__.get(f)],
    }


def describe(machines: list[dict[str, Any] | None]) -> list[str]:
    """Markdown bullets: each distinct machine the runs ran on, with how many runs."""
    counts: dict[str, int] = {}
    for m in machines:
        if m is None:
            text = "not recorded (runs from before hexrl recorded it)"
        else:
            packages = ", ".join(
                f"{k} {v}" if v else f"{k} not installed" for k, v in m["packages"].items()
            )
            simd = ", ".join(m["numpy_simd"]) or "baseline only"
            text = (
                f"{m['cpu']}, {m['cores']} cores, torch CPU capability {m['torch_capability']}, "
                f"numpy SIMD {simd}; {packages}; Python {m['python']}; {m['platform']}"
            )
        counts[text] = counts.get(text, 0) + 1
    return [f"- {n} run{'s' if n > 1 else ''}: {text}." for text, n in counts.items()]
