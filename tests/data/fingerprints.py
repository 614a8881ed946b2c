"""Short hexapod runs through the configs, reduced to fingerprints: their last metrics and
digests of their policy, archive and (for the physics alone) a fixed-action rollout.

`tests/test_fingerprints.py` runs this script in subprocesses, one per CPU setting the machine
can play (torch's `ATEN_CPU_CAPABILITY`, numpy's `NPY_DISABLE_CPU_FEATURES`), and compares
each against `hexapod_fingerprints.json`:

    python tests/data/fingerprints.py                # prints this process's fingerprints
    python tests/data/fingerprints.py --record       # rewrites the recorded file (see --help)

MAP-Elites, random search and the physics are recorded once, for every CPU: they must match
bitwise everywhere. PPO is recorded per torch capability: bitwise on a capability it was
recorded on, and within `PPO_TOLERANCE` of every recorded capability (its matrix products and
reductions round by SIMD width).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

ROOT = Path(__file__).parents[2]
CONFIGS = ROOT / "configs"
RECORDED = Path(__file__).with_name("hexapod_fingerprints.json")
SMALL = ["env.num_threads=1", "log.tensorboard=false", "log.metrics_file=false"]
SMALL += ["log.progress=false", "evaluation.every=20000", "evaluation.episodes=2"]
ME = ["total_frames=40000", "algorithm.batch_size=20"]
PPO = ["total_frames=4096", "env.num_envs=8", "algorithm.frames_per_batch=2048"]
PPO += ["algorithm.num_minibatches=4", "algorithm.num_epochs=2"]
# The eager update without staggered starts: the compiled update and the stagger have tests
# of their own against this path.
PPO += ["algorithm.staggered_starts=false", "algorithm.compile=false"]
CASES = {
    "me_open": ("map_elites/open_loop.yaml", [*ME, "env.num_envs=20"]),
    "me_closed": ("map_elites/closed_loop.yaml", [*ME, "env.num_envs=20"]),
    # 16 envs for 20 offspring: the second batch of each generation is padded; and 2 physics
    # threads, so the evaluation steps two lanes of 8 in threads of their own (the bits do
    # not depend on the threads: the record is the same).
    "me_closed_pad": (
        "map_elites/closed_loop.yaml",
        [*ME, "env.num_envs=16", "env.num_threads=2"],
    ),
    "rs_closed": (
        "random_search/closed_loop.yaml",
        ["total_frames=20000", "env.num_envs=10", "algorithm.population_size=20"],
    ),
    "ppo_closed": ("ppo/closed_loop.yaml", PPO),
    "ppo_open": ("ppo/open_loop.yaml", PPO),
}
PPO_CASES = ("ppo_closed", "ppo_open")
PPO_TOLERANCE = {"rel": 1e-3, "abs": 1e-6}
"""How close PPO's metrics must be across capabilities (measured: 1e-5 relative and 2e-8
absolute at most between `default` and `avx2`)."""


def _digest(x: torch.Tensor | np.ndarray) -> str:
    array = x.detach().contiguous().numpy() if isinstance(x, torch.Tensor) else x
    return hashlib.sha256(np.ascontiguousarray(array).tobytes()).hexdigest()[:16]


def run_case(case: str) -> dict[str, Any]:
    """One case's fingerprint: its final metrics (not timings), policy and archive digests."""
    from hexrl.builders import build_run
    from hexrl.config import load_config
    from hexrl.trainer import Trainer

    path, overrides = CASES[case]
    config = load_config(CONFIGS / path, [*SMALL, *overrides])  # a case's own settings win
    algorithm, hooks = build_run(config)
    hooks = [hook for hook in hooks if type(hook).__name__ == "Evaluation"]
    metrics = Trainer(algorithm, config.total_frames, hooks=hooks, seed=config.seed).train()
    record: dict[str, Any] = {k: v for k, v in sorted(metrics.items()) if not k.startswith("time/")}
    record["policy"] = _digest(torch.nn.utils.parameters_to_vector(algorithm.policy().parameters()))
    if hasattr(algorithm, "archive"):
        record["archive"] = _digest(algorithm.archive.params)
    return record


def physics() -> dict[str, str]:
    """MuJoCo alone: 16 episodes of fixed random gaits, digests of their states and contacts."""
    from hexrl.envs import HexapodEnv
    from hexrl.envs.task import action_to_control, random_gaits

    env = HexapodEnv(controller="open_loop", num_envs=16, num_threads=1)
    zeros = torch.zeros(16, 18, dtype=torch.float64)
    traj = env.backend.run_episodes(action_to_control(random_gaits(16, seed=0)), zeros, zeros)
    return {
        "qpos": _digest(traj.qpos),
        "qvel": _digest(traj.qvel),
        "contact": _digest(traj.contact),
    }


def settings() -> dict[str, Any]:
    """What this process computes with: torch's capability, numpy's SIMD targets, versions
    (`hexrl.study.machine`, as a study's runs record it)."""
    from hexrl.study.machine import machine

    m = machine()
    return {
        "capability": m["torch_capability"],
        "numpy_simd": m["numpy_simd"],
        "cpu": m["cpu"],
        **{name: m["packages"][name] for name in ("torch", "numpy", "mujoco", "hexrl")},
    }


def fingerprints() -> dict[str, Any]:
    out: dict[str, Any] = {"settings": settings(), "physics": physics()}
    out["cases"] = {case: run_case(case) for case in CASES}
    return out


def cpu_settings() -> list[dict[str, str]]:
    """The settings this machine can play, as environment variables: every torch capability up
    to its own, and numpy with its SIMD targets and without them, paired so that each
    appears at least once (numpy's switch is independent of torch's)."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    best = torch.backends.cpu.get_cpu_capability()
    capabilities = ["default", *{"AVX2": ["avx2"], "AVX512": ["avx2", "avx512"]}.get(best, [])]
    found = [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]
    wide = [f for f in found if "512" in f or f == "X86_V4"]
    # numpy settings: all of its targets; none beyond the baseline; and, where the machine has
    # AVX-512, all but the AVX-512 ones.
    numpy_settings = [""] + ([",".join(found)] if found else [])
    if wide and len(wide) < len(found):
        numpy_settings.append(",".join(wide))
    runs = []
    for k in range(max(len(capabilities), len(numpy_settings))):
        env = {"ATEN_CPU_CAPABILITY": capabilities[min(k, len(capabilities) - 1)]}
        disabled = numpy_settings[len(numpy_settings) - 1 - min(k, len(numpy_settings) - 1)]
        if disabled:
            env["NPY_DISABLE_CPU_FEATURES"] = disabled
        runs.append(env)
    return runs


def run_under(env: dict[str, str]) -> subprocess.Popen:
    """This script in a subprocess under `env`'s CPU settings, printing its fingerprints."""
    full = {k: v for k, v in os.environ.items() if k not in ("ATEN_CPU_CAPABILITY",)}
    full.pop("NPY_DISABLE_CPU_FEATURES", None)
    full.update(env)
    return subprocess.Popen(
        [sys.executable, __file__],
        env=full,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )


def collect(runs: list[dict[str, str]]) -> list[dict[str, Any]]:
    """Runs `run_under` for every setting, all at once, and returns their fingerprints."""
    processes = [run_under(env) for env in runs]
    results = []
    for env, process in zip(runs, processes, strict=True):
        out, err = process.communicate()
        if process.returncode != 0:
            raise RuntimeError(f"fingerprints under {env} failed:\n{err[-3000:]}")
        result = json.loads(out.splitlines()[-1])  # TorchRL logs to stdout before it
        result["settings"]["env"] = env
        results.append(result)
    return results


def record() -> None:
    """Rewrites `hexapod_fingerprints.json` from every setting this machine can play: the
    bitwise cases from the first (they must agree, or nothing is written), PPO per capability,
    merged into the capabilities recorded elsewhere."""
    from hexrl.checkpoint import write_atomic

    results = collect(cpu_settings())
    bitwise = {k: v for k, v in results[0]["cases"].items() if k not in PPO_CASES}
    for result in results[1:]:
        other = {k: v for k, v in result["cases"].items() if k not in PPO_CASES}
        if other != bitwise or result["physics"] != results[0]["physics"]:
            raise SystemExit(f"not recorded: {result['settings']} differs from the first run")
    old = json.loads(RECORDED.read_text()) if RECORDED.exists() else {}
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=ROOT
    ).stdout.strip()
    dirty = subprocess.run(
        ["git", "status", "--porcelain", "hexrl"], capture_output=True, text=True, cwd=ROOT
    ).stdout.strip()
    ppo = old.get("ppo", {}) if old.get("commit") == commit else {}
    for result in results:
        entry = {"settings": result["settings"]} | {c: result["cases"][c] for c in PPO_CASES}
        ppo[result["settings"]["capability"]] = entry
    data = {
        "_about": "recorded by tests/data/fingerprints.py --record; tests/test_fingerprints.py "
        "reruns the cases under every CPU setting the machine can play",
        "commit": commit + ("+uncommitted" if dirty else ""),
        "recorded_on": [r["settings"] for r in results],
        "physics": results[0]["physics"],
        "bitwise": bitwise,
        "ppo_tolerance": PPO_TOLERANCE,
        "ppo": ppo,
    }
    write_atomic(RECORDED, lambda f: f.write((json.dumps(data, indent=1) + "\n").encode()))
    print(f"recorded {RECORDED} at {data['commit']} on {[r['settings']['env'] for r in results]}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--record",
        action="store_true",
        help="rerun every case under each CPU setting this machine can play and rewrite "
        "hexapod_fingerprints.json (PPO entries of other capabilities recorded at the same "
        "commit are kept)",
    )
    if parser.parse_args().record:
        record()
    else:
        print(json.dumps(fingerprints()))


if __name__ == "__main__":
    main()
