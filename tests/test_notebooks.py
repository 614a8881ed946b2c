"""The tutorials in `notebooks/`: each runs top to bottom in a fresh kernel (slow; 05 as the
study tests' fixture, tests/study/test_study.py), and the committed files stay stripped of
outputs and are linked from the README (fast).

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

from tests._notebooks import EXPECTED, NOTEBOOKS, ROOT, STUDY_NOTEBOOK, run_notebook

nbformat = pytest.importorskip("nbformat")

NAMES = sorted(EXPECTED)


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n in NAMES if n != STUDY_NOTEBOOK])
def test_notebook_runs_top_to_bottom(name):
    tmp = Path(tempfile.mkdtemp(prefix="nb"))
    try:
        run_notebook(name, tmp)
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
