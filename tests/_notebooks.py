"""Running a tutorial of `notebooks/` top to bottom in a fresh kernel, and what its outputs must
show: `tests/test_notebooks.py` runs each, but for 05, whose study is the open-loop smoke
study the study tests need anyway (`tests/study/test_study.py` runs it as their fixture)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
TIMEOUT = 600
"""Seconds a cell may take; each notebook takes about a minute on 2 cores."""

# What each notebook's outputs must show, beyond running without an error.
EXPECTED = {
    "01_quick_start.ipynb": ["rollout: (16, 333)", "train/best_distance", "gait.mp4"],
    "02_ppo_tensorboard.ipynb": ["eval/distance", "bitwise the same actions: True", "policy.pt"],
    "03_custom_trainer.ipynb": ["resumed run equals the uninterrupted one: True", "ConfigError"],
    "04_backends.ipynb": ["mujoco", "HalfCheetah-v5", "needs one of"],
    "05_study_laptop.ipynb": ["16 runs", "report.md", "Mann-Whitney"],
}
IMAGES = ("image/png", "text/html")  # pictures, and embedded videos
STUDY_NOTEBOOK = "05_study_laptop.ipynb"
"""Run by tests/study/test_study.py as its smoke fixture, not by tests/test_notebooks.py: its
study (budget smoke, on 2 cores) is the open-loop smoke study."""


def _text(output) -> str:
    if output.output_type == "stream":
        return output.text
    if output.output_type in ("execute_result", "display_data"):
        return output.get("data", {}).get("text/plain", "")
    return ""


def run_notebook(name: str, tmp: Path) -> list[Path]:
    """Runs `notebooks/NAME` with its temporary files under `tmp` (its TMPDIR, a short path:
    Ray's socket paths under it must stay under 107 characters), checks that its outputs show
    what `EXPECTED` names and a picture, and returns the files its last cell names (they
    exist)."""
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    with pytest.MonkeyPatch.context() as patch:
        # The notebooks write their runs under tempfile.mkdtemp(); the kernel inherits TMPDIR.
        patch.setenv("TMPDIR", str(tmp))
        client = nbclient.NotebookClient(
            nb,
            timeout=TIMEOUT,
            kernel_name="python3",
            resources={"metadata": {"path": str(NOTEBOOKS)}},  # cwd notebooks/, as Jupyter's
        )
        client.execute()  # raises CellExecutionError, with the cell and traceback, on an error
    code = [cell for cell in nb.cells if cell.cell_type == "code"]
    outputs = [output for cell in code for output in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    text = "".join(_text(o) for o in outputs)
    for expected in EXPECTED[name]:
        assert expected in text, f"{name}: no output mentions {expected!r}"
    shown = [o for o in outputs if set(o.get("data", {})) & set(IMAGES)]
    assert shown, f"{name} shows no picture"
    # The last code cell says where the notebook's files are, and they exist.
    last = "".join(_text(o) for o in code[-1].outputs)
    paths = [Path(p) for p in re.findall(r"(/\S+\.[A-Za-z0-9]+)\b", last)]
    assert paths, f"{name}: its last cell names no file:\n{last}"
    missing = [p for p in paths if not p.is_file()]
    assert not missing, f"{name}: its last cell names files that do not exist: {missing}"
    return paths
