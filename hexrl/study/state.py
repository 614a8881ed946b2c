"""What a study keeps on disk, and how a continued study checks it. State lives on disk so
that a study killed at any moment continues where it stopped when the same command runs again:

- `STUDY_DIR/spec.yaml` and `plan.json` (atomic writes): the study and its runs.
- `RUN_DIR/final.pt` (atomic): its final policy and archive (`hexrl.final`), what a committed
  study keeps instead of the checkpoints;
- `RUN_DIR/result.json` (atomic, last): the run finished; it is never run again.
- `RUN_DIR/checkpoints/`: an unfinished run resumes from its newest readable checkpoint; one
  that died before its first checkpoint starts again in an emptied directory
  (`hexrl.study.run_task`).
- `STUDY_DIR/.lock` (an `flock`, released by the kernel when the driver dies): two drivers on
  one study refuse to run at once.
- `STUDY_DIR/driver.json`: the token in the environment of every process the driver's local
  Ray started; a restart stops any such process a killed driver left behind
  (`hexrl.study.local_ray`).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
from pathlib import Path
from typing import Any

import yaml

from hexrl.checkpoint import write_atomic
from hexrl.study.plan import Plan, Run, file_sha256
from hexrl.study.spec import StudySpec, spec_to_dict


class StudyError(RuntimeError):
    """A study cannot start or continue (locked, another spec, Ray unreachable, runs failed)."""


def is_finished(study_dir: Path, run: Run) -> bool:
    return (study_dir / run.run_dir / "result.json").exists()


def read_result(study_dir: Path, run: Run) -> dict[str, Any]:
    return json.loads((study_dir / run.run_dir / "result.json").read_text())


@contextlib.contextmanager
def study_lock(study_dir: Path):
    """Holds `STUDY_DIR/.lock`, or raises StudyError if another driver holds it."""
    study_dir.mkdir(parents=True, exist_ok=True)
    path = study_dir / ".lock"
    with path.open("a+") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.seek(0)
            holder = f.read().strip() or "unknown"
            raise StudyError(
                f"another driver (pid {holder}) is running the study in {study_dir}; wait for "
                "it, or stop it and run the same command again to continue"
            ) from None
        f.seek(0)
        f.truncate()
        f.write(str(os.getpid()))
        f.flush()
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def check_spec(study_dir: Path, spec: StudySpec, command: str) -> None:
    """Records the spec in a new study directory, or checks that it is the one recorded (all
    of it but the budgets the study does not run, and the claims: those the report tests,
    which a continued study takes from `spec`).

    Raises:
        StudyError: the directory holds another study's spec.
    """
    path = study_dir / "spec.yaml"
    full = spec_to_dict(spec)
    full.pop("study_dir")
    if path.exists():
        recorded = yaml.safe_load(path.read_text())
        theirs = {k: v for k, v in recorded.items() if k not in ("study_dir", "command")}
        mine = dict(full)
        # The budgets this study does not run plan none of its runs: editing them (a new
        # smoke size, a budget added) leaves the study the same one; so do its claims.
        for data in (mine, theirs):
            budgets = data.get("budgets", {})
            data["budgets"] = {spec.budget: budgets.get(spec.budget)}
            data.pop("claims", None)
        if theirs != mine:
            differ = sorted(_differences(theirs, mine))
            raise StudyError(
                f"{study_dir} holds a different study (keys that differ: {differ[:8]}); "
                f"to continue it, run the command that started it (see {path}); "
                "to start anew, pass another study_dir=... or delete the directory"
            )
        if recorded.get("claims") != full.get("claims"):
            data = {**recorded, "claims": full.get("claims")}
            write_atomic(path, lambda f: f.write(yaml.safe_dump(data, sort_keys=False).encode()))
        return
    data = {**full, "study_dir": str(study_dir), "command": command}
    write_atomic(path, lambda f: f.write(yaml.safe_dump(data, sort_keys=False).encode()))


def read_study_dir(study_dir: Path) -> tuple[StudySpec, Plan]:
    """The spec and plan a study directory holds.

    Raises:
        StudyError: it holds no study.
    """
    from omegaconf import OmegaConf

    spec_path, plan_path = study_dir / "spec.yaml", study_dir / "plan.json"
    if not spec_path.is_file() or not plan_path.is_file():
        raise StudyError(f"{study_dir} holds no study (no spec.yaml and plan.json)")
    data = yaml.safe_load(spec_path.read_text())
    data.pop("command", None)
    spec = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(StudySpec), data))
    return spec, Plan.from_json(plan_path.read_text())


def _differences(a: Any, b: Any, prefix: str = "") -> set[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out: set[str] = set()
        for key in set(a) | set(b):
            out |= _differences(a.get(key), b.get(key), f"{prefix}{key}.")
        return out
    return set() if a == b else {prefix.rstrip(".")}


def check_base_configs(study_dir: Path, plan: Plan) -> None:
    """Refuses to continue a study whose unfinished runs' base configs changed on disk
    since they were planned (their runs would differ from the finished ones').

    Raises:
        StudyError: a base config is gone or edited.
    """
    changed = sorted(
        {
            r.base_config
            for r in plan.runs
            if not is_finished(study_dir, r)
            and (
                not r.base_path(study_dir).is_file()
                or file_sha256(r.base_path(study_dir)) != r.base_sha256
            )
        }
    )
    if changed:
        raise StudyError(
            f"the base configs {changed} changed since {study_dir} was planned; restore them "
            "to continue the study, or start anew in another study_dir"
        )


def save_plan(path: Path, plan: Plan) -> None:
    """Writes `plan.json`, atomically."""
    write_atomic(path, lambda f: f.write(plan.to_json().encode()))
