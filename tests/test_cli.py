"""The `hexrl` command."""

from __future__ import annotations

import subprocess
import sys

import pytest

from hexrl.cli import main


def test_demo_prints_a_distance_and_descriptor_per_episode(capsys):
    assert main(["demo", "--num-envs", "3", "--seed", "1"]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = [line.split() for line in lines[2:5]]
    assert [int(r[0]) for r in rows] == [0, 1, 2]
    for r in rows:
        descriptor = [float(x) for x in r[2:]]
        assert len(descriptor) == 6 and all(0 <= x <= 1 for x in descriptor)
    assert lines[-1].startswith("best: env ")


def test_demo_is_deterministic_for_a_seed(capsys):
    main(["demo", "--controller", "closed_loop", "--num-envs", "2", "--seed", "4"])
    first = capsys.readouterr().out.splitlines()[:-1]  # the last line has the timing
    main(["demo", "--controller", "closed_loop", "--num-envs", "2", "--seed", "4"])
    assert capsys.readouterr().out.splitlines()[:-1] == first


def test_bad_arguments_exit_non_zero_with_a_message():
    out = subprocess.run(
        [sys.executable, "-m", "hexrl", "demo", "--num-envs", "0"], capture_output=True, text=True
    )
    assert out.returncode == 2 and "--num-envs must be >= 1, got 0" in out.stderr
    out = subprocess.run(
        [sys.executable, "-m", "hexrl", "demo", "--controller", "x"], capture_output=True, text=True
    )
    assert out.returncode == 2 and "invalid choice: 'x'" in out.stderr


@pytest.mark.parametrize("argv", [["--help"], ["demo", "--help"]])
def test_help_exits_zero(argv):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 0
