"""The installable package: configs found by name, `hexrl configs` and `--version`, the wheel's
contents, and the generated config reference."""

from __future__ import annotations

import dataclasses
import importlib.metadata
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import hexrl
from hexrl._packaged import CONFIG_DIR, find_config, packaged_configs, packaged_name
from hexrl._reference import (
    COMMAND,
    STUDY_COMMAND,
    builtin_algorithms,
    field_docs,
    reference_markdown,
    study_reference_markdown,
)
from hexrl.cli import main
from hexrl.config import ConfigError, config_to_dict, load_config
from hexrl.study import load_spec

ROOT = Path(__file__).parents[1]
YAMLS = sorted(
    p.relative_to(CONFIG_DIR).with_suffix("").as_posix() for p in CONFIG_DIR.rglob("*.yaml")
)


def test_the_checkouts_configs_are_the_packaged_ones():
    assert (ROOT / "configs").resolve() == CONFIG_DIR == ROOT / "hexrl" / "configs"
    assert list(packaged_configs()) == YAMLS
    assert {"map_elites/open_loop", "ppo/closed_loop", "study/open_loop"} <= set(YAMLS)


@pytest.mark.parametrize(
    "text",
    [
        "map_elites/open_loop",
        "map_elites/open_loop.yaml",
        "configs/map_elites/open_loop.yaml",
        "../map_elites/open_loop.yaml",
        "./hexrl/configs/map_elites/open_loop",
    ],
)
def test_a_packaged_config_is_found_by_name_outside_a_checkout(text, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert packaged_name(text) == "map_elites/open_loop"
    assert find_config(text) == CONFIG_DIR / "map_elites" / "open_loop.yaml"
    config = load_config(text, ["total_frames=2e5"])
    assert config.algorithm.name == "map_elites" and config.env.controller == "open_loop"
    assert config.algorithm.hidden == [4, 4] and config.total_frames == 200_000


def test_a_file_wins_over_the_packaged_name(tmp_path, monkeypatch):
    local = tmp_path / "map_elites" / "open_loop.yaml"
    local.parent.mkdir()
    local.write_text("seed: 7\nalgorithm: {name: map_elites, hidden: [2, 2]}\n")
    monkeypatch.chdir(tmp_path)
    assert find_config("map_elites/open_loop.yaml") == Path("map_elites/open_loop.yaml")
    assert load_config("map_elites/open_loop.yaml").algorithm.hidden == [2, 2]
    assert load_config(local).seed == 7
    # Without the suffix it is no file here: the name.
    assert load_config("map_elites/open_loop").algorithm.hidden == [4, 4]
    assert packaged_name(local) is None and find_config(tmp_path / "nope.yaml") is None


def test_an_unknown_name_suggests_the_closest_and_lists_the_packaged_ones(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError) as error:
        load_config("map_elites/open_lop")
    message = str(error.value)
    assert message.startswith(
        "config file map_elites/open_lop does not exist, nor is it a packaged config name; "
        "did you mean 'map_elites/open_loop'? (packaged: map_elites/ant, "
    )
    assert all(name in message for name in YAMLS)
    with pytest.raises(ConfigError, match=r"study spec nowhere does not exist, nor is it a pack"):
        load_spec("nowhere")


def test_a_study_spec_by_name_and_a_copied_one_find_their_base_configs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    spec = load_spec("study/open_loop", ["budget=laptop"])
    assert spec.source == str(CONFIG_DIR / "study" / "open_loop.yaml")
    assert spec.base_config("ppo") == CONFIG_DIR / "ppo" / "open_loop.yaml"
    # Alone in a folder, its `../ppo/open_loop.yaml` is no file: the packaged name is used.
    copy = tmp_path / "spec.yaml"
    shutil.copy(CONFIG_DIR / "study" / "open_loop.yaml", copy)
    spec = load_spec(copy)
    assert spec.source == str(copy)
    for algorithm in ("map_elites", "ppo", "random_search"):
        assert spec.base_config(algorithm) == CONFIG_DIR / algorithm / "open_loop.yaml"
    copy.write_text(copy.read_text().replace("../ppo/open_loop.yaml", "../ppo/open_lop.yaml"))
    with pytest.raises(ConfigError, match=r"algorithms.ppo.config: base config \.\./ppo/open_lop"
                       r"\.yaml does not exist, nor is it a packaged config name; did you mean "
                       r"'ppo/open_loop'\?"):  # fmt: skip
        load_spec(copy)


def test_hexrl_configs_lists_every_packaged_yaml_with_its_description(capsys):
    assert main(["configs"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[-1] == (
        f"(in {CONFIG_DIR}; `hexrl train NAME` and `hexrl study NAME` take a name)"
    )
    rows = dict(line.split(maxsplit=1) for line in lines[:-1])
    assert list(rows) == YAMLS
    assert rows["study/open_loop"] == "The paper's open-loop study (§4.1)"
    assert rows["random_search/closed_loop"] == (
        "Random search over closed-loop MLPs (input: the 18 joint angles)"
    )
    assert all(0 < len(text) <= 90 for text in rows.values()), rows


def test_version_and_configs_answer_without_importing_torch():
    code = (
        "import contextlib, io, sys\n"
        "from hexrl.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    assert main(['configs']) == 0\n"
        "    try:\n"
        "        main(['--version'])\n"
        "    except SystemExit as exit:\n"
        "        assert exit.code == 0\n"
        "print(sorted(m for m in ('torch', 'torchrl', 'tensordict') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_version_is_the_packages_and_the_installed_metadatas(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out == f"hexrl {hexrl.__version__}\n"
    assert importlib.metadata.version("hexrl") == hexrl.__version__


@pytest.mark.slow
def test_the_wheel_ships_configs_types_assets_and_license(tmp_path):
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(tmp_path), ROOT],
        check=True,
        capture_output=True,
    )
    (wheel,) = tmp_path.glob("hexrl-*.whl")
    assert wheel.name == f"hexrl-{hexrl.__version__}-py3-none-any.whl"
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        info = f"hexrl-{hexrl.__version__}.dist-info"
        metadata = z.read(f"{info}/METADATA").decode().splitlines()
        license_text = z.read(f"{info}/licenses/LICENSE").decode()
    configs = {n.removeprefix("hexrl/configs/") for n in names if n.startswith("hexrl/configs/")}
    assert sorted(n.removesuffix(".yaml") for n in configs) == YAMLS
    assert {"hexrl/py.typed", "hexrl/envs/assets/hexapod.xml", "hexrl/cli.py"} <= names
    assert not any(n.startswith(("tests/", "benchmarks/", "configs/")) for n in names)
    assert f"Version: {hexrl.__version__}" in metadata
    assert "License-Expression: MIT" in metadata and "License-File: LICENSE" in metadata
    assert any(line.startswith("Requires-Dist: scipy") for line in metadata)
    assert "Copyright (c) 2026 the hexrl authors" in license_text
    assert license_text == (ROOT / "LICENSE").read_text()


def test_docs_config_md_is_the_generated_reference():
    committed = (ROOT / "docs" / "config.md").read_text()
    assert committed == reference_markdown(), (
        f"docs/config.md is out of date with the config dataclasses: run `{COMMAND}`"
    )


def test_docs_study_spec_md_is_the_generated_reference():
    committed = (ROOT / "docs" / "study_spec.md").read_text()
    assert committed == study_reference_markdown(), (
        f"docs/study_spec.md is out of date with the study spec and claims: run `{STUDY_COMMAND}`"
    )
    from hexrl.study.claims import KINDS

    for kind in KINDS:
        assert f"- `{kind}` (" in committed


def test_the_reference_documents_every_key_of_every_algorithms_config():
    text = reference_markdown()
    assert builtin_algorithms() == ["map_elites", "ppo", "random_search"]
    for name in builtin_algorithms():
        config = load_config(CONFIG_DIR / name / "open_loop.yaml")

        def keys(data: dict, prefix: str = "") -> list[str]:
            out = []
            for key, value in data.items():
                nested = isinstance(value, dict) and key != "backend_options"
                out += keys(value, f"{prefix}{key}.") if nested else [prefix + key]
            return out

        for key in keys(config_to_dict(config)):
            assert f"- `{key}` (" in text, key
    fields = [line for line in text.splitlines() if line.startswith("- `")]
    assert all(not line.endswith("): ") for line in fields), "a field without a docstring"
    assert "- `algorithm.mutation_rate` (`float`, default `0.188637`): Per-gene" in text
    assert "- `total_frames` (`int`, default `10_000_000`): The budget" in text
    assert "- `env.device` (`str | None`, default `null`): The backend's device" in text


def test_field_docs_read_attribute_docstrings_through_the_bases():
    @dataclasses.dataclass
    class Base:
        a: int = 1
        """A's doc."""

    @dataclasses.dataclass
    class Child(Base):
        b: str = "x"
        """B's doc,
        on two lines."""
        c: float = 0.5

    assert field_docs(Child) == {"a": "A's doc.", "b": "B's doc,\non two lines."}
