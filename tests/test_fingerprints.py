"""Short hexapod runs compute the recorded bits under every CPU setting this machine can play.

Each setting (torch's `ATEN_CPU_CAPABILITY`, numpy's `NPY_DISABLE_CPU_FEATURES`; see
`tests/data/fingerprints.py`) runs in its own subprocess, all at once. MAP-Elites, random search
and the physics must equal the one recorded file bitwise, whichever CPU recorded it; PPO must
equal its own capability's record bitwise where there is one, and every recorded capability's
within the stated tolerance.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest
import torch

_spec = importlib.util.spec_from_file_location(
    "fingerprints", Path(__file__).parent / "data" / "fingerprints.py"
)
fingerprints = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fingerprints)

RECORDED = json.loads(fingerprints.RECORDED.read_text())


def _close(a: object, b: object, rel: float, abs: float) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == pytest.approx(b, rel=rel, abs=abs)
    return a == b


@pytest.fixture(scope="module")
def runs() -> list[dict]:
    return fingerprints.collect(fingerprints.cpu_settings())


def test_every_capability_up_to_the_machines_and_both_numpy_settings_are_played():
    settings = fingerprints.cpu_settings()
    best = torch.backends.cpu.get_cpu_capability()
    expected = {"AVX2": {"default", "avx2"}, "AVX512": {"default", "avx2", "avx512"}}
    assert {s["ATEN_CPU_CAPABILITY"] for s in settings} == expected.get(best, {"default"})
    assert any("NPY_DISABLE_CPU_FEATURES" not in s for s in settings)
    found = fingerprints.settings()["numpy_simd"]
    if found:
        assert {"NPY_DISABLE_CPU_FEATURES": ",".join(found)}.items() <= max(
            settings, key=lambda s: len(s.get("NPY_DISABLE_CPU_FEATURES", ""))
        ).items()


@pytest.mark.slow
def test_map_elites_random_search_and_the_physics_are_the_recorded_bits_on_every_setting(runs):
    for run in runs:
        where = run["settings"]["env"]
        # the subprocess ran as asked: torch's kernels and numpy's targets
        assert run["settings"]["capability"].lower() == where["ATEN_CPU_CAPABILITY"]
        if "NPY_DISABLE_CPU_FEATURES" in where:
            off = where["NPY_DISABLE_CPU_FEATURES"].split(",")
            assert not set(off) & set(run["settings"]["numpy_simd"])
        assert run["physics"] == RECORDED["physics"], where
        for case, recorded in RECORDED["bitwise"].items():
            assert run["cases"][case] == recorded, (case, where)


@pytest.mark.slow
def test_ppo_is_bitwise_on_a_recorded_capability_and_close_across_them(runs):
    tolerance = RECORDED["ppo_tolerance"]
    for run in runs:
        capability = run["settings"]["capability"]
        for case in fingerprints.PPO_CASES:
            mine = run["cases"][case]
            if capability in RECORDED["ppo"]:
                assert mine == RECORDED["ppo"][capability][case], (case, capability)
            for other, entry in RECORDED["ppo"].items():
                theirs = entry[case]
                assert mine.keys() == theirs.keys()
                far = {
                    k: (mine[k], theirs[k])
                    for k in mine
                    if k != "policy" and not _close(mine[k], theirs[k], **tolerance)
                }
                assert not far, (case, capability, other, far)
