"""The package's shape: no robot above `hexrl/envs`, no import circle, and a command line that
answers without importing torch."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).parents[1] / "hexrl"


def _modules() -> dict[str, set[str]]:
    """Each hexrl module's module-level imports of other hexrl modules."""
    graph = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        deps = set()
        for node in ast.parse(path.read_text()).body:  # imports inside functions are lazy
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("hexrl"):
                deps |= {f"{node.module}.{a.name}" for a in node.names} | {node.module}
            elif isinstance(node, ast.Import):
                deps |= {a.name for a in node.names if a.name.startswith("hexrl")}
        graph[name] = deps
    # A submodule imported through its package (`from hexrl.x import y`) depends on y, not x.
    return {
        name: {d for d in deps if d in graph and d != name and not name.startswith(d + ".")}
        - {d for d in deps if any(o.startswith(d + ".") for o in deps & graph.keys())}
        for name, deps in graph.items()
    }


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
    forbidden = re.compile(r'HexapodEnv|EPISODE_STEPS|NUM_JOINTS|"hexapod"')
    paths = [*(PACKAGE / "algorithms").rglob("*.py"), PACKAGE / "hooks.py", PACKAGE / "trainer.py"]
    found = [
        f"{path.name}:{i}: {line.strip()}"
        for path in paths
        for i, line in enumerate(path.read_text().splitlines(), 1)
        if forbidden.search(line)
    ]
    assert not found, found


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
