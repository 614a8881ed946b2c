"""The run-config reference (`docs/config.md`), generated from the config dataclasses: every
key's type, default and docstring, and the `algorithm:` section of each built-in algorithm; and
the study-spec reference (`docs/study_spec.md`): the spec's dataclasses, its search kinds and
its claim kinds (from each kind's judge in `hexrl.study.claims`).

`python -m hexrl._reference > docs/config.md` and
`python -m hexrl._reference study > docs/study_spec.md` rewrite them.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import itertools
import json
import textwrap
from typing import Any

COMMAND = "python -m hexrl._reference > docs/config.md"
STUDY_COMMAND = "python -m hexrl._reference study > docs/study_spec.md"


def field_docs(cls: type) -> dict[str, str]:
    """The attribute docstrings (the string under each field) of a dataclass and its bases."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if klass is object or not dataclasses.is_dataclass(klass):
            continue
        try:
            source = textwrap.dedent(inspect.getsource(klass))
        except (OSError, TypeError):  # made at run time (e.g. `make_dataclass`): no source
            continue
        body = ast.parse(source).body[0].body
        for node, after in itertools.pairwise(body):
            if (
                isinstance(node, ast.AnnAssign)
                and isinstance(node.target, ast.Name)
                and isinstance(after, ast.Expr)
                and isinstance(after.value, ast.Constant)
                and isinstance(after.value.value, str)
            ):
                docs[node.target.id] = inspect.cleandoc(after.value.value)
    return docs


def _type_name(hint: Any) -> str:
    if isinstance(hint, str):  # modules with `from __future__ import annotations`
        return hint
    return hint.__name__ if isinstance(hint, type) else str(hint).replace("typing.", "")


def _default(f: dataclasses.Field) -> str | None:
    """The field's default as YAML writes it, or None where it has none."""
    if f.default is not dataclasses.MISSING:
        value = f.default
    elif f.default_factory is not dataclasses.MISSING:
        value = f.default_factory()
    else:
        return None
    if isinstance(value, bool) or value is None:
        return json.dumps(value)
    if isinstance(value, int):
        return f"{value:_}"
    if isinstance(value, float):
        return repr(value)
    if dataclasses.is_dataclass(value):  # a nested section: its keys are listed below
        value = dataclasses.asdict(value)
    return json.dumps(value)


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _fields(cls: type, prefix: str, skip: tuple[str, ...] = ()) -> list[str]:
    docs = field_docs(cls)
    lines = []
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        default = _default(f)
        default = "required" if default is None else f"default `{default}`"
        doc = _one_line(docs.get(f.name, ""))
        lines.append(f"- `{prefix}{f.name}` (`{_type_name(f.type)}`, {default}): {doc}")
    return lines


def _section(title: str, cls: type, prefix: str) -> list[str]:
    return [f"## {title}", "", _one_line(inspect.getdoc(cls) or ""), "", *_fields(cls, prefix), ""]


def builtin_algorithms() -> list[str]:
    """The registered algorithms defined in hexrl (not those a plugin registered)."""
    from hexrl.algorithms import available_algorithms, get_algorithm

    return [n for n in available_algorithms() if get_algorithm(n).__module__.startswith("hexrl.")]


def reference_markdown() -> str:
    """The Markdown of `docs/config.md`."""
    from hexrl.algorithms import get_algorithm
    from hexrl.config import RunConfig

    run_fields = {f.name: f for f in dataclasses.fields(RunConfig)}
    sections = [n for n, f in run_fields.items() if dataclasses.is_dataclass(f.default_factory)]
    run_docs = field_docs(RunConfig)
    default_algorithm = run_fields["algorithm"].default_factory().name
    algorithms = builtin_algorithms()
    lines = [
        "# Run-config reference",
        "",
        f"Generated from the config dataclasses' docstrings by `{COMMAND}`; do not edit it by "
        "hand (`tests/test_packaging.py` fails when it is out of date).",
        "",
        "A run config is a YAML file (`hexrl configs` lists the packaged ones) of the sections "
        "below; each key is also a `key=value` override on the command line, e.g. "
        "`hexrl train map_elites/open_loop algorithm.mutation_rate=0.1 seed=3`. A float such as "
        "`2e7` is accepted for an integer key.",
        "",
        "## Top level",
        "",
        _one_line(inspect.getdoc(RunConfig) or ""),
        "",
        *_fields(RunConfig, "", skip=("algorithm", *sections)),
        "",
        "## `algorithm`",
        "",
        _one_line(run_docs["algorithm"]),
        "",
        f"- `algorithm.name` (`str`, default `{json.dumps(default_algorithm)}`): one of "
        f"{', '.join(f'`{n}`' for n in algorithms)} (a plugin may register more); the keys "
        "beside it are those of its section below.",
        "",
    ]
    for name in algorithms:
        config = get_algorithm(name).Config
        lines += [
            f"### `algorithm.name: {name}` (`{config.__module__}.{config.__name__}`)",
            "",
            _one_line(inspect.getdoc(config) or ""),
            "",
            *_fields(config, "algorithm."),
            "",
        ]
    for name in sections:
        lines += _section(f"`{name}`", run_fields[name].default_factory, f"{name}.")
    return "\n".join(lines).rstrip() + "\n"


def study_reference_markdown() -> str:
    """The Markdown of `docs/study_spec.md`."""
    from hexrl.study import spec as study
    from hexrl.study.claims import ALPHA, KINDS

    lines = [
        "# Study-spec reference",
        "",
        f"Generated from the study spec's dataclasses (`hexrl/study/spec.py`) and claim kinds "
        f"(`hexrl/study/claims.py`) by `{STUDY_COMMAND}`; do not edit it by hand "
        "(`tests/test_packaging.py` fails when it is out of date). How a study runs, and a "
        "custom one, are in [study.md](study.md).",
        "",
        "A study spec is a YAML file (`configs/study/open_loop.yaml`, `closed_loop.yaml`); "
        "`key=value` overrides on the `hexrl study` command line set any key, e.g. "
        "`budget=laptop seed=1` or `budgets.smoke.final.replications=3`.",
        "",
        "## Top level",
        "",
        _one_line(inspect.getdoc(study.StudySpec) or ""),
        "",
        *_fields(study.StudySpec, "", skip=("source",)),
        "",
    ]
    for title, cls, prefix in (
        ("`algorithms.<name>`", study.AlgorithmEntry, "algorithms.<name>."),
        ("`algorithms.<name>.metrics`", study.Metrics, "algorithms.<name>.metrics."),
        ("`algorithms.<name>.search.<key>`", study.SearchParam, "<key>."),
        ("`budgets.<name>`", study.Budget, "budgets.<name>."),
        ("`budgets.<name>.search`", study.SearchPhase, "budgets.<name>.search."),
        ("`budgets.<name>.final`", study.FinalPhase, "budgets.<name>.final."),
        ("`claims[i]`", study.Claim, "claims[i]."),
    ):
        lines += _section(title, cls, prefix)
    lines += [
        f"Search kinds (`kind` of a search key): {', '.join(f'`{k}`' for k in study.KINDS)}.",
        "",
        "## Claim kinds",
        "",
        f"Each kind is a test at alpha = {ALPHA} with four outcomes: supported, contradicted, "
        "not shown, not testable (the study lacks the data, and says which). A new kind is one "
        "function registered with `@kind(...)` in `hexrl/study/claims.py` and one entry in a "
        "spec.",
        "",
    ]
    for name, entry in KINDS.items():
        needs = f" Needs: {', '.join(f'`{n}`' for n in entry.needs)}." if entry.needs else ""
        sides = "`a` against `b`" if entry.pair else "`a` alone"
        lines.append(f"- `{name}` ({sides}): {_one_line(entry.doc)}{needs}")
    return "\n".join(lines).rstrip() + "\n"


if __name__ == "__main__":
    import sys

    if sys.argv[1:] == ["study"]:
        print(study_reference_markdown(), end="")
    else:
        print(reference_markdown(), end="")
