"""Running a study's plan on Ray: a local Ray on this machine's cores by default, a cluster
by address (`hexrl.study.local_ray`).

The driver only schedules and records; each run is an ordinary trainer run in a Ray worker
(`hexrl.study.run_task`), given the cores its physics uses (`threads_per_run`; runs at once x
threads = cores). Everything lives on disk (`hexrl.study.state`), so a study killed at any
moment continues where it stopped when the same command runs again: `run_study` reads the
plan, skips finished runs, resumes the others from their checkpoints, and plans the final
phase once the search is done (and the runs a raised `final.top` or `final.replications` adds,
`hexrl.study.state.extend_final`).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from hexrl.study.local_ray import check_address, start_ray, stop_leftovers
from hexrl.study.plan import Plan, Run, plan_final, plan_search
from hexrl.study.recorder import Recorder
from hexrl.study.run_task import execute_run, frames_so_far
from hexrl.study.spec import StudySpec
from hexrl.study.state import (
    StudyError,
    check_base_configs,
    check_spec,
    extend_final,
    final_grew,
    is_finished,
    read_result,
    record_budget,
    save_plan,
    study_lock,
)


def execute(study_dir: Path, runs: list[Run], recorder: Recorder) -> list[str]:
    """Runs what is unfinished of `runs` on Ray; returns the ids of runs that failed."""
    import ray

    pending = [r for r in runs if not is_finished(study_dir, r)]
    if not pending:
        return []
    task = ray.remote(execute_run)
    refs = {}
    for run in pending:
        # Ray retries a run whose worker died; the retry resumes from its checkpoint.
        options = {"num_cpus": run.threads, "max_retries": 3}
        refs[task.options(**options).remote(str(study_dir), vars(run))] = run
        recorder.write(f"queued {run.id}")
    failed = []
    while refs:
        ready, _ = ray.wait(list(refs), num_returns=1, timeout=2.0)
        for ref in ready:
            run = refs.pop(ref)
            try:
                recorder.finished(run, ray.get(ref))
            except Exception as error:  # a run's own error: record it, let the others finish
                failed.append(run.id)
                recorder.write(f"failed {run.id}: {type(error).__name__}: {error}")
        recorder.running(sum(frames_so_far(study_dir, r) for r in refs.values()))
        recorder.alive()
    return failed


def _check_cpus(spec: StudySpec, cpus: float) -> None:
    if cpus < spec.chosen.threads_per_run:
        raise StudyError(
            f"budgets.{spec.budget}.threads_per_run is {spec.chosen.threads_per_run}, but "
            f"Ray has {cpus:.0f} CPUs: no run could be scheduled"
        )


def run_study(
    spec: StudySpec,
    *,
    address: str | None = None,
    cores: int | None = None,
    progress: bool | None = None,
    command: str = "",
) -> Path:
    """Runs a study's phases (or continues them), then writes its results, statistics,
    figures and report. Returns the study directory.

    Raises:
        StudyError: another driver holds the study, the directory holds another spec, Ray
            can't be reached, or runs failed (run the same command again to retry them).
    """
    from hexrl.study import report
    from hexrl.study.results import select_configs

    started = time.time()
    if address is not None:
        check_address(address)  # before anything is written
    else:
        from hexrl.envs.backends import available_cores

        cores = cores or available_cores()
        _check_cpus(spec, cores)  # a local Ray's CPUs are known before it starts
    study_dir = spec.resolved_dir().resolve()
    with study_lock(study_dir):
        check_spec(study_dir, spec, command or " ".join(sys.argv))
        stopped = stop_leftovers(study_dir)
        plan_path = study_dir / "plan.json"
        plan = Plan.from_json(plan_path.read_text()) if plan_path.exists() else plan_search(spec)
        check_base_configs(study_dir, plan)
        save_plan(plan_path, plan)
        resources = start_ray(study_dir, address, cores)
        if address is not None:
            try:
                _check_cpus(spec, resources.get("CPU", 0))  # a cluster's, once joined
            except StudyError:
                import ray

                ray.shutdown()
                raise
        try:
            final_guess = _final_runs_expected(spec, plan)
            runs_total = len(plan.runs) + final_guess[0]
            frames_total = sum(r.total_frames for r in plan.runs) + final_guess[1]
            done = [r for r in plan.runs if is_finished(study_dir, r)]
            recorder = Recorder(
                study_dir,
                frames_total,
                runs_total,
                sum(read_result(study_dir, r)["frames"] for r in done),
                len(done),
                progress,
                started,
            )
            recorder.write(
                f"driver {os.getpid()} on {resources.get('CPU', 0):.0f} Ray CPUs "
                f"({address or 'local Ray'}); {len(done)}/{runs_total} runs done"
                + (f"; stopped {len(stopped)} processes a killed driver left" if stopped else "")
            )
            failed = execute(study_dir, plan.phase("search"), recorder)
            if failed:
                raise StudyError(f"{len(failed)} search runs failed: {failed} (see study.log)")
            if not plan.phase("final"):
                plan = plan_final(spec, plan, select_configs(spec, study_dir, plan))
                save_plan(plan_path, plan)
            elif final_grew(spec, plan):
                selected = select_configs(spec, study_dir, plan)
                extended = extend_final(spec, study_dir, plan, selected)
                added = extended.runs[len(plan.runs) :]
                recorder.grow(len(added), sum(r.total_frames for r in added))
                recorder.write(f"final phase grown: {len(added)} runs added")
                plan = extended
                save_plan(plan_path, plan)
            record_budget(study_dir, spec)  # a raised final phase, once planned
            failed = execute(study_dir, plan.phase("final"), recorder)
            if failed:
                raise StudyError(f"{len(failed)} final runs failed: {failed} (see study.log)")
            recorder.write("all runs done")
            recorder.alive()
            recorder.close()
        finally:
            import ray

            ray.shutdown()
        report.write_all(spec, study_dir, plan)
    return study_dir


def _final_runs_expected(spec: StudySpec, plan: Plan) -> tuple[int, int]:
    if plan.phase("final"):
        return 0, 0
    final, search = spec.chosen.final, spec.chosen.search
    runs = 0
    for name in spec.algorithms:
        top = min(final.top, search.configs[name]) if final.select == "best" else 1
        runs += top * final.replications
    return runs, runs * final.frames  # at most the horizon per run
