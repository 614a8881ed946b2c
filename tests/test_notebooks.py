"""The tutorials in `notebooks/`: each runs top to bottom in a fresh kernel (slow), and the
committed files stay stripped of outputs and are linked from the README (fast).

Strip a notebook after running it, before committing: `python notebooks/strip.py` (every
notebook; `--check` only reports). The same thing by hand, with nbformat alone:

    import nbformat
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            cell.outputs, cell.execution_count = [], None
        cell.metadata.pop("execution", None)
    nbformat.write(nb, path)
"""

from __future__ import annotations

import re
import shutil
import tempfile
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
NAMES = [
    "01_quick_start.ipynb",
    "02_ppo_tensorboard.ipynb",
    "03_custom_trainer.ipynb",
    "04_backends.ipynb",
    "05_study_laptop.ipynb",
]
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


def _text(output) -> str:
    if output.output_type == "stream":
        return output.text
    if output.output_type in ("execute_result", "display_data"):
        return output.get("data", {}).get("text/plain", "")
    return ""


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_notebook_runs_top_to_bottom(name, monkeypatch):
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    # The notebooks write their runs under tempfile.mkdtemp(): point it at a folder of this
    # test's (a short path: Ray's socket paths under it must stay under 107 characters).
    tmp = Path(tempfile.mkdtemp(prefix="nb"))
    monkeypatch.setenv("TMPDIR", str(tmp))
    try:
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
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


@pytest.mark.parametrize("name", NAMES)
def test_committed_notebook_is_stripped(name):
    path = NOTEBOOKS / name
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    assert nb.nbformat == 4
    assert nb.metadata["kernelspec"]["name"] == "python3"
    assert nb.cells[0].cell_type == "markdown", "the first cell says what the notebook teaches"
    code = [cell for cell in nb.cells if cell.cell_type == "code"]
    assert re.search(r"^[A-Z_]+ = ", code[0].source, re.M), "the first code cell has the knobs"
    for i, cell in enumerate(code):
        assert cell.outputs == [], f"{name}: code cell {i} has outputs: python notebooks/strip.py"
        assert cell.execution_count is None, f"{name}: code cell {i} has an execution count"
        assert "execution" not in cell.metadata, f"{name}: code cell {i} has run metadata"
    for cell in nb.cells:
        assert cell.source.strip(), f"{name}: an empty cell"


def test_every_notebook_is_listed():
    assert sorted(p.name for p in NOTEBOOKS.glob("*.ipynb")) == NAMES


def test_readme_links_every_notebook():
    readme = (ROOT / "README.md").read_text()
    for name in NAMES:
        assert f"(notebooks/{name})" in readme, f"README.md does not link notebooks/{name}"
