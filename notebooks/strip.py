"""Strips the tutorials' outputs before they are committed: outputs, execution counts and the
metadata that running a notebook adds (timings, widget state), so that diffs show only the
cells' sources.

    python notebooks/strip.py              # every notebook in notebooks/
    python notebooks/strip.py PATH ...     # these notebooks
    python notebooks/strip.py --check      # exit 1 naming any notebook that is not stripped

`tests/test_notebooks.py` checks that the committed notebooks are stripped.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import nbformat

HERE = Path(__file__).resolve().parent
CELL_METADATA = ("execution", "collapsed", "scrolled", "ExecuteTime")
NOTEBOOK_METADATA = ("widgets", "varInspector", "toc")
KERNELSPEC = {"display_name": "Python 3", "language": "python", "name": "python3"}


def stripped(nb: nbformat.NotebookNode) -> nbformat.NotebookNode:
    """The notebook without outputs, execution counts or run metadata, kernel "python3"."""
    for cell in nb.cells:
        if cell.cell_type == "code":
            cell.outputs = []
            cell.execution_count = None
        for key in CELL_METADATA:
            cell.metadata.pop(key, None)
    for key in NOTEBOOK_METADATA:
        nb.metadata.pop(key, None)
    nb.metadata["kernelspec"] = dict(KERNELSPEC)
    nb.metadata["language_info"] = {"name": "python"}
    return nb


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("paths", nargs="*", type=Path, help="default: notebooks/*.ipynb")
    parser.add_argument("--check", action="store_true", help="change nothing; exit 1 if any "
                        "notebook is not stripped")  # fmt: skip
    args = parser.parse_args(argv)
    dirty = []
    for path in args.paths or sorted(HERE.glob("*.ipynb")):
        text = path.read_text()
        nb = stripped(nbformat.reads(text, as_version=4))
        nbformat.validate(nb)
        new = nbformat.writes(nb) + "\n"
        if new != text:
            dirty.append(path)
            if not args.check:
                path.write_text(new)
    for path in dirty:
        print(f"{'not stripped' if args.check else 'stripped'}: {path}")
    return 1 if args.check and dirty else 0


if __name__ == "__main__":
    sys.exit(main())
