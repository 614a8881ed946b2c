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
    which a continued study takes from `spec`). A raised final phase (`GROWABLE`) passes;
    `record_budget` records it once its runs are planned.

    Raises:
        StudyError: the directory holds another study's spec.
    """
    path = study_dir / "spec.yaml"
    full = spec_to_dict(spec)
    full.pop("study_dir")
    if path.exists():
        recorded = yaml.safe_load(path.read_text())
        theirs = _with_defaults({k: v for k, v in recorded.items() if k != "command"}, spec)
        theirs.pop("study_dir", None)
        mine = dict(full)
        # The budgets this study does not run plan none of its runs: editing them (a new
        # smoke size, a budget added) leaves the study the same one; so do its claims.
        for data in (mine, theirs):
            budgets = data.get("budgets", {})
            data["budgets"] = {spec.budget: budgets.get(spec.budget)}
            data.pop("claims", None)
        grown = _grown_final(theirs["budgets"][spec.budget], mine["budgets"][spec.budget])
        if grown:
            mine["budgets"] = theirs["budgets"]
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


def record_budget(study_dir: Path, spec: StudySpec) -> None:
    """Records `spec`'s budget in `STUDY_DIR/spec.yaml` where it differs (a final phase raised
    and planned: `extend_final`), the other budgets as recorded."""
    path = study_dir / "spec.yaml"
    recorded = yaml.safe_load(path.read_text())
    mine = spec_to_dict(spec)["budgets"][spec.budget]
    if recorded["budgets"].get(spec.budget) != mine:
        data = {**recorded, "budgets": {**recorded["budgets"], spec.budget: mine}}
        write_atomic(path, lambda f: f.write(yaml.safe_dump(data, sort_keys=False).encode()))


def _with_defaults(recorded: dict[str, Any], spec: StudySpec) -> dict[str, Any]:
    """A recorded spec with the defaults of keys added to `StudySpec` since it was recorded,
    filled as `load_spec` fills them for `spec` (they leave the study the same one); as
    recorded if it no longer parses."""
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    from hexrl.config import ConfigError
    from hexrl.study.spec import fill_defaults

    try:
        theirs: StudySpec = OmegaConf.to_object(
            OmegaConf.merge(OmegaConf.structured(StudySpec), recorded)
        )
        theirs.source = spec.source  # its configs are named relative to the same spec file
        fill_defaults(theirs)
    except (OmegaConfBaseException, ConfigError, OSError):
        return dict(recorded)  # compared as recorded: any difference is reported
    return spec_to_dict(theirs)


GROWABLE = ("top", "replications")
"""The final phase's keys a continued study may raise: more finalists, more seeds each."""


def _grown_final(theirs: dict[str, Any] | None, mine: dict[str, Any] | None) -> bool:
    """Whether budget `mine` differs from `theirs` only by raising the final phase's
    `GROWABLE` keys, or by its note alone: the same study (with more final runs, which a
    continued study plans: `extend_final`)."""
    if not theirs or not mine or theirs == mine:
        return False
    if theirs.get("final") is None or mine.get("final") is None:
        return False

    def without(budget: dict[str, Any]) -> dict[str, Any]:
        final = {k: v for k, v in budget["final"].items() if k not in GROWABLE}
        return {**{k: v for k, v in budget.items() if k != "note"}, "final": final}

    raised = all(mine["final"].get(k, 0) >= theirs["final"].get(k, 0) for k in GROWABLE)
    return raised and without(theirs) == without(mine)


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


def extend_final(
    spec: StudySpec, study_dir: Path, plan: Plan, selected: dict[str, list[str]]
) -> Plan:
    """The plan with the final runs a grown final phase adds (`GROWABLE`), the planned ones
    kept as they are; `plan` itself when nothing is added.

    Raises:
        StudyError: a planned final run is not one the spec plans now (another selection, other
            overrides), or a base config edited since gives a finished run another config.
    """
    from hexrl.config import config_to_yaml, load_config
    from hexrl.study.plan import plan_final

    for name, ids in plan.selected.items():
        if selected.get(name, [])[: len(ids)] != ids:
            raise StudyError(
                f"{study_dir}: the search now ranks {name}'s configs {selected.get(name)}, "
                f"the final phase was planned for {ids}: a grown final phase adds finalists "
                "after the planned ones, so the reported config stays the same"
            )
    wanted = plan_final(spec, plan, selected)
    planned = {r.run_dir: r for r in plan.phase("final")}
    if set(planned) == {r.run_dir for r in wanted.phase("final")}:
        return plan
    new = {r.run_dir: r for r in wanted.phase("final")}
    for run_dir, run in planned.items():
        again = new.get(run_dir)
        if again is None or {**vars(again), "base_sha256": ""} != {**vars(run), "base_sha256": ""}:
            raise StudyError(
                f"{study_dir}: the final run {run_dir} is not one the spec plans now; a study "
                "may only add finalists and seeds to its final phase (budgets' final.top and "
                "final.replications)"
            )
        if again.base_sha256 != run.base_sha256 and is_finished(study_dir, run):
            # An edit to a base config since: the runs it adds must be the finished runs'
            # kind, so the finished run's own config is the judge.
            kept = load_config(
                study_dir / run_dir / "config.yaml", [f"run_dir={study_dir / run_dir}"]
            )
            if config_to_yaml(kept) != config_to_yaml(again.config(study_dir)):
                raise StudyError(
                    f"the base config {run.base_config} changed since {study_dir}'s final "
                    f"runs were planned, and now gives {run_dir} another config; restore it "
                    "to add final runs, or start anew in another study_dir"
                )
    runs = [*plan.runs, *(r for d, r in new.items() if d not in planned)]
    return Plan(runs, wanted.selected)


def final_grew(spec: StudySpec, plan: Plan) -> bool:
    """Whether `spec`'s final phase plans more configs or seeds than `plan`'s holds (a raised
    `final.top` or `final.replications`), so the search's selection is read again."""
    final, search = spec.chosen.final, plan.phase("search")
    for name in spec.algorithms:
        configs = {r.config_id for r in search if r.algorithm == name}
        wanted = 1 if final.select == "base" else min(final.top, len(configs))
        ids = plan.selected.get(name, [])
        runs = [r for r in plan.phase("final") if r.algorithm == name]
        if len(ids) < wanted or len(runs) < len(ids) * final.replications:
            return True
    return False
