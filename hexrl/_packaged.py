"""The run configs and study specs shipped in the package (`hexrl/configs/`), found by name.

A name is a config's path under that folder without `.yaml`, e.g. "map_elites/open_loop" or
"study/open_loop". This module imports only the standard library, so `hexrl configs` answers at
once.
"""

from __future__ import annotations

import difflib
import textwrap
from pathlib import Path, PurePath

CONFIG_DIR = Path(__file__).resolve().parent / "configs"
"""The packaged configs' folder (the checkout's `configs/` links to it)."""

SUFFIXES = (".yaml", ".yml")


def packaged_configs() -> dict[str, Path]:
    """Every packaged config by name ("map_elites/open_loop"), sorted by name."""
    paths = (p for p in CONFIG_DIR.rglob("*") if p.suffix in SUFFIXES and p.is_file())
    named = {p.relative_to(CONFIG_DIR).with_suffix("").as_posix(): p for p in paths}
    return dict(sorted(named.items()))


def packaged_name(text: str | PurePath) -> str | None:
    """The packaged name `text` would stand for, or None for an absolute path.

    `.yaml` is optional, and leading `./`, `../` and `configs/` are dropped, so the paths the
    README and study specs give (`configs/ppo/open_loop.yaml`, `../ppo/open_loop.yaml`) name
    the same packaged file outside a checkout.

    >>> packaged_name("configs/ppo/open_loop.yaml"), packaged_name("../map_elites/ant")
    ('ppo/open_loop', 'map_elites/ant')
    """
    path = PurePath(text)
    if path.is_absolute():
        return None
    parts = list(path.parts)
    while parts and parts[0] in (".", ".."):
        parts.pop(0)
    if parts[:2] == ["hexrl", "configs"]:
        parts = parts[2:]
    elif parts[:1] == ["configs"]:
        parts = parts[1:]
    if not parts:
        return None
    name = PurePath(*parts)
    return (name.with_suffix("") if name.suffix in SUFFIXES else name).as_posix()


def find_config(text: str | PurePath, relative_to: Path | None = None) -> Path | None:
    """The file `text` names: the path itself (relative to `relative_to` if given) when it is a
    file, else the packaged config of that name; None when neither exists."""
    path = Path(text)
    if relative_to is not None and not path.is_absolute():
        path = relative_to / path
    if path.is_file():
        return path
    name = packaged_name(text)
    return packaged_configs().get(name) if name is not None else None


def missing_config_message(text: str | PurePath, what: str = "config file") -> str:
    """Why `text` names no config: it is no file, nor a packaged name (the closest suggested,
    the packaged names listed)."""
    names = list(packaged_configs())
    name = packaged_name(text)
    hint = difflib.get_close_matches(name, names, n=1, cutoff=0.5) if name else []
    suggestion = f"; did you mean {hint[0]!r}?" if hint else ""
    return (
        f"{what} {text} does not exist, nor is it a packaged config name{suggestion} "
        f"(packaged: {', '.join(names)})"
    )


def description(path: Path, width: int = 90) -> str:
    """A config's one-line description: the first clause of its header comment (the comment
    lines before the first key or `Run:` line), shortened to `width` characters."""
    lines = []
    for line in path.read_text().splitlines():
        if not line.startswith("#"):
            break
        text = line.lstrip("#").strip()
        if text.startswith("Run:"):
            break
        lines.append(text)
    return textwrap.shorten(_first_clause(" ".join(lines)), width, placeholder=" ...")


def _first_clause(text: str) -> str:
    """`text` up to its first `:`, `;` or `. ` outside brackets."""
    depth = 0
    for i, char in enumerate(text):
        if char in "([":
            depth += 1
        elif char in ")]":
            depth = max(depth - 1, 0)
        elif depth == 0 and (char in ":;" or (char == "." and text[i + 1 : i + 2] in (" ", ""))):
            return text[:i]
    return text


def format_configs() -> str:
    """The packaged configs, one a line: name and description (what `hexrl configs` prints)."""
    configs = packaged_configs()
    width = max(map(len, configs), default=0)
    lines = [f"{name:<{width}}  {description(path)}" for name, path in configs.items()]
    lines.append(f"(in {CONFIG_DIR}; `hexrl train NAME` and `hexrl study NAME` take a name)")
    return "\n".join(lines)
