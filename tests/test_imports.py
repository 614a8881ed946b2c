"""The package's shape: no robot above `hexrl/envs`, no import circle, and a command line that
answers without importing torch."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).parents[1] / "hexrl"


FLOORS = [
    ("base", ["hexrl._checks", "hexrl._lazy", "hexrl._gl", "hexrl._packaged", "hexrl._gym",
              "hexrl._tensorboard", "hexrl.portable", "hexrl.checkpoint"]),
    ("envs", ["hexrl.envs"]),
    ("algorithms", ["hexrl.policies", "hexrl.algorithms"]),
    ("rendering", ["hexrl.render"]),
    ("training", ["hexrl.trainer", "hexrl.hooks", "hexrl.final"]),
    ("building", ["hexrl.config", "hexrl.builders"]),
    # Whole programs: a study, a run directory rendered (it builds the run), the command
    # line, the docs' generator and the package itself.
    ("programs", ["hexrl.study", "hexrl.render.run", "hexrl.cli", "hexrl.__main__",
                  "hexrl._reference", "hexrl"]),
]  # fmt: skip
"""The house, lowest floor first: a module imports its own floor and the floors below."""


def _floor(module: str) -> int:
    """The floor of the longest prefix in `FLOORS` that names `module` or a package above it."""
    best, level = "", -1
    for i, (_, prefixes) in enumerate(FLOORS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > len(best):
                best, level = prefix, i
    assert level >= 0, f"{module} is on no floor of FLOORS"
    return level


def _imports(tree: ast.AST, *, lazy: bool) -> set[str]:
    """The hexrl modules (and `module.name`s) a module imports: at module level, or also
    inside functions and classes (`lazy`); never under `if TYPE_CHECKING:`."""
    found: set[str] = set()
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            continue
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("hexrl"):
            found |= {f"{node.module}.{a.name}" for a in node.names} | {node.module}
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("hexrl")}
        elif lazy or not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            found |= _imports(node, lazy=lazy)
    return found


def _modules(*, lazy: bool = False) -> dict[str, set[str]]:
    """Each hexrl module's imports of other hexrl modules: module-level ones (what importing
    it runs), or every one (`lazy`: those inside functions too)."""
    graph = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        graph[name] = _imports(ast.parse(path.read_text()), lazy=lazy)
    # A submodule imported through its package (`from hexrl.x import y`) depends on y, not x.
    return {
        name: {d for d in deps if d in graph and d != name and not name.startswith(d + ".")}
        - {d for d in deps if any(o.startswith(d + ".") for o in deps & graph.keys())}
        for name, deps in graph.items()
    }


def test_no_floor_imports_a_higher_one_not_even_inside_a_function():
    up = [
        f"{name} ({FLOORS[_floor(name)][0]}) imports {dep} ({FLOORS[_floor(dep)][0]})"
        for name, deps in sorted(_modules(lazy=True).items())
        for dep in sorted(deps)
        if _floor(dep) > _floor(name)
    ]
    assert not up, up


def test_the_import_reader_sees_imports_in_functions_and_skips_type_checking_blocks():
    tree = ast.parse(
        "from typing import TYPE_CHECKING\n"
        "import hexrl.envs\n"
        "if TYPE_CHECKING:\n    from hexrl.trainer import Trainer\n"
        "def f():\n    from hexrl.render.scene import Scene\n"
        "class C:\n    def g(self):\n        import hexrl.study\n"
    )
    assert _imports(tree, lazy=False) == {"hexrl.envs"}
    assert _imports(tree, lazy=True) == {
        "hexrl.envs", "hexrl.render.scene", "hexrl.render.scene.Scene", "hexrl.study"
    }  # fmt: skip
    assert _floor("hexrl.render.scene") < _floor("hexrl.hooks") < _floor("hexrl.render.run")


def test_no_module_imports_itself_back():
    graph = _modules()
    state: dict[str, int] = {}

    def visit(name: str, path: list[str]) -> None:
        state[name] = 1
        for dep in sorted(graph[name]):
            assert state.get(dep) != 1, f"import circle: {' -> '.join([*path, dep])}"
            if dep not in state:
                visit(dep, [*path, dep])
        state[name] = 2

    for name in sorted(graph):
        if name not in state:
            visit(name, [name])
    assert "hexrl.builders" not in graph["hexrl.trainer"]


def test_no_robot_above_the_envs():
    """Above `hexrl/envs` nothing names a robot: not the hexapod's constants, not a robot's
    name in either quote (`hexrl.envs.DEFAULT_ROBOT` is the one default). A docstring's
    example (`>>>` lines) is a user's code and may."""
    forbidden = re.compile(r"""HexapodEnv|EPISODE_STEPS|NUM_JOINTS|["'](hexapod|ant)["']""")
    above = ["algorithms", "study", "render"]
    paths = [
        *(path for floor in above for path in (PACKAGE / floor).rglob("*.py")),
        *(PACKAGE / name for name in ("hooks.py", "trainer.py", "builders.py", "cli.py")),
    ]
    found = [
        f"{path.relative_to(PACKAGE)}:{i}: {line.strip()}"
        for path in paths
        for i, line in enumerate(path.read_text().splitlines(), 1)
        if forbidden.search(line) and not line.strip().startswith((">>>", "..."))
    ]
    assert not found, found
    assert forbidden.search("robot='ant'") and forbidden.search('Scene("hexapod")')


def test_the_package_and_the_command_line_import_no_torch():
    code = (
        "import sys, hexrl, hexrl.cli\n"
        "import gymnasium\n"
        "assert 'hexrl/Ant-v0' in gymnasium.registry\n"
        "print(sorted(m for m in ('torch', 'torchrl', 'tensordict') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    info = subprocess.run(
        [sys.executable, "-m", "hexrl", "info"], capture_output=True, text=True, check=True
    )
    assert "backends: mujoco, warp" in info.stdout and "robots: ant, hexapod" in info.stdout
