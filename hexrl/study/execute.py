"""Running a study's plan on Ray: a local Ray on this machine's cores by default, a cluster
by address.

The driver only schedules and records; each run is an ordinary trainer run in a Ray worker,
given the cores its physics uses (`threads_per_run`; runs at once x threads = cores). State
lives on disk so that a study killed at any moment continues where it stopped when the same
command runs again:

- `STUDY_DIR/spec.yaml` and `plan.json` (atomic writes): the study and its runs.
- `RUN_DIR/final.pt` (atomic): its final policy and archive (`hexrl.final`), what a committed
  study keeps instead of the checkpoints;
- `RUN_DIR/result.json` (atomic, last): the run finished; it is never run again.
- `RUN_DIR/checkpoints/`: an unfinished run resumes from its newest readable checkpoint; one
  that died before its first checkpoint starts again in an emptied directory.
- `STUDY_DIR/.lock` (an `flock`, released by the kernel when the driver dies): two drivers on
  one study refuse to run at once.
- `STUDY_DIR/driver.json`: the token in the environment of every process the driver's local
  Ray started; a restart stops any such process a killed driver left behind.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
import signal
import sys
import time
import uuid
from pathlib import Path
from typing import Any

import yaml

from hexrl.checkpoint import CheckpointError, list_checkpoints, write_atomic
from hexrl.study.plan import Plan, Run, file_sha256, plan_final, plan_search
from hexrl.study.spec import StudySpec, spec_to_dict

TOKEN = "HEXRL_STUDY_TOKEN"


class StudyError(RuntimeError):
    """A study cannot start or continue (locked, another spec, Ray unreachable, runs failed)."""


def execute_run(study_dir: str, run: dict[str, Any]) -> dict[str, Any]:
    """Trains one planned run to its end (in a Ray worker) and writes its `result.json`.

    Resumes from the newest checkpoint when there is one; a directory with no checkpoint is
    what a run that died early left, and is emptied first.
    """
    import torch

    from hexrl.builders import build_trainer, resume
    from hexrl.final import save_final
    from hexrl.study.machine import machine

    planned = Run(**run)
    run_dir = Path(study_dir) / planned.run_dir
    result_path = run_dir / "result.json"
    if result_path.exists():
        return json.loads(result_path.read_text())
    torch.set_num_threads(1)  # the physics pool has the run's cores
    started = time.time()
    trainer = None
    if list_checkpoints(run_dir):
        with contextlib.suppress(CheckpointError):
            trainer = resume(run_dir)
    if trainer is None:
        if run_dir.exists():
            shutil.rmtree(run_dir)
        trainer = build_trainer(planned.config(Path(study_dir)))
    resumed_at = trainer.frames
    with (
        (run_dir / "log.txt").open("a") as log,
        contextlib.redirect_stdout(log),
        contextlib.redirect_stderr(log),
    ):
        try:
            metrics = trainer.train()
            save_final(run_dir, trainer.algorithm, trainer.config)
        finally:
            trainer.algorithm.close()  # collectors' worker processes: Ray reuses this one
    ended = time.time()
    result = {
        "run": planned.id,
        "frames": trainer.frames,
        "train_seconds": trainer.elapsed,
        "frames_per_second": trainer.frames / trainer.elapsed if trainer.elapsed else None,
        "resumed_at": resumed_at,
        "started": started,
        "ended": ended,
        "session_seconds": ended - started,
        "metrics": metrics,
        "pid": os.getpid(),
        "machine": machine(),
    }
    write_atomic(result_path, lambda f: f.write(json.dumps(result, indent=1).encode()))
    return result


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


def stop_leftovers(study_dir: Path) -> list[int]:
    """Stops the processes a killed driver's local Ray left (found by the token in their
    environment); returns their pids."""
    path = study_dir / "driver.json"
    if not path.exists():
        return []
    token = json.loads(path.read_text())["token"]
    needle = f"{TOKEN}={token}".encode()
    found = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit() or int(proc.name) == os.getpid():
            continue
        try:
            if needle in (proc / "environ").read_bytes().split(b"\0"):
                found.append(int(proc.name))
        except OSError:
            continue
    for pid in found:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    deadline = time.time() + 10
    while found and time.time() < deadline and any(Path(f"/proc/{p}").exists() for p in found):
        time.sleep(0.1)
    return found


def check_address(address: str) -> None:
    """Fails fast, with the reason, when a `host:port` or `ray://host:port` address does not
    accept connections (Ray's own connect waits half a minute or more first).

    Raises:
        StudyError: nothing listens there.
    """
    import socket

    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit():
        return  # "auto" and other forms Ray resolves itself
    try:
        socket.create_connection((host, int(port)), timeout=5).close()
    except OSError as error:
        raise StudyError(
            f"cannot reach Ray at {address!r}: {error.strerror or error}; start the cluster "
            "(`ray start --head`) or leave --address out for a local Ray"
        ) from None


def start_ray(study_dir: Path, address: str | None, cores: int | None) -> dict[str, Any]:
    """Connects to Ray at `address`, or starts a local Ray on `cores` (default: this
    process's cores) whose processes carry this driver's token.

    Raises:
        StudyError: `address` can't be reached.
    """
    import ray

    if address is None:
        from hexrl.envs.mujoco_backend import available_cores

        token = uuid.uuid4().hex
        info = {"pid": os.getpid(), "token": token, "address": None}
        write_atomic(study_dir / "driver.json", lambda f: f.write(json.dumps(info).encode()))
        before = os.environ.get(TOKEN)
        os.environ[TOKEN] = token  # inherited by the processes ray.init starts, and theirs
        try:
            ray.init(
                num_cpus=cores or available_cores(),
                include_dashboard=False,
                log_to_driver=False,
                configure_logging=False,
            )
        finally:  # the driver's own later children are not the local Ray's
            if before is None:
                del os.environ[TOKEN]
            else:
                os.environ[TOKEN] = before
    else:
        try:
            ray.init(address=address, log_to_driver=False, configure_logging=False)
        except Exception as error:
            reason = str(error).strip().splitlines()[0] if str(error).strip() else ""
            raise StudyError(
                f"cannot reach Ray at {address!r}: {type(error).__name__}: {reason}"
            ) from error
    return ray.cluster_resources()


class Recorder:
    """The study's progress bar (runs done, frames, ETA), the same counts in
    `STUDY_DIR/study.log`, and the driver's sessions (start and latest time alive) in
    `STUDY_DIR/sessions.json`, which the report sums."""

    def __init__(
        self,
        study_dir: Path,
        total_frames: int,
        total_runs: int,
        done_frames: int,
        done_runs: int,
        progress: bool | None,
        started: float,
    ) -> None:
        from tqdm import tqdm  # not tqdm.auto (see hexrl.hooks)

        self._sessions_path = study_dir / "sessions.json"
        self._sessions = (
            json.loads(self._sessions_path.read_text()) if self._sessions_path.exists() else []
        )
        self._sessions.append({"pid": os.getpid(), "start": started, "end": started})
        self.alive()
        self.log = (study_dir / "study.log").open("a")
        self.total_runs, self.done_runs = total_runs, done_runs
        self._started, self._session_frames = time.time(), 0
        self.bar = tqdm(
            total=total_frames,
            initial=done_frames,
            unit="frame",
            unit_scale=True,
            dynamic_ncols=True,
            disable=None if progress is None else not progress,
        )
        self._done_frames = done_frames
        self._postfix()

    def _postfix(self) -> None:
        self.bar.set_postfix_str(f"runs {self.done_runs}/{self.total_runs}", refresh=True)

    def alive(self) -> None:
        """Marks the driver's session alive now (a killed session counts until then)."""
        self._sessions[-1]["end"] = time.time()
        text = json.dumps(self._sessions, indent=1)
        write_atomic(self._sessions_path, lambda f: f.write(text.encode()))

    def write(self, line: str) -> None:
        self.log.write(f"{time.strftime('%Y-%m-%d %H:%M:%S')} {line}\n")
        self.log.flush()

    def running(self, frames_in_progress: int) -> None:
        self.bar.update(max(0, self._done_frames + frames_in_progress - self.bar.n))

    def finished(self, run: Run, result: dict[str, Any]) -> None:
        self.done_runs += 1
        self._done_frames += result["frames"]
        self._session_frames += result["frames"] - result["resumed_at"]
        self._postfix()
        fps = result["frames_per_second"] or 0
        rate = self._session_frames / max(time.time() - self._started, 1e-9)
        left = max(0, self.bar.total - self._done_frames)
        eta = time.strftime("%H:%M:%S", time.gmtime(left / rate)) if rate > 0 else "unknown"
        self.write(
            f"done {self.done_runs}/{self.total_runs} {run.id}: {result['frames']:,} frames, "
            f"{result['train_seconds']:.1f} s training, {fps:,.0f} frames/s; "
            f"study frames {self._done_frames:,}/{self.bar.total:,}, ETA {eta}"
        )

    def close(self) -> None:
        self.bar.close()
        self.log.close()


def _frames_so_far(study_dir: Path, run: Run) -> int:
    """The frames of a running run, from the last line of its metrics file."""
    path = study_dir / run.run_dir / "metrics.jsonl"
    try:
        with path.open("rb") as f:
            f.seek(max(0, path.stat().st_size - 4096))
            lines = f.read().splitlines()
        return int(json.loads(lines[-1])["frames"]) if lines else 0
    except (OSError, ValueError, KeyError, IndexError):
        return 0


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
        recorder.running(sum(_frames_so_far(study_dir, r) for r in refs.values()))
        recorder.alive()
    return failed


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
    study_dir = spec.resolved_dir().resolve()
    with study_lock(study_dir):
        check_spec(study_dir, spec, command or " ".join(sys.argv))
        stopped = stop_leftovers(study_dir)
        plan_path = study_dir / "plan.json"
        plan = Plan.from_json(plan_path.read_text()) if plan_path.exists() else plan_search(spec)
        check_base_configs(study_dir, plan)
        _save(plan_path, plan)
        resources = start_ray(study_dir, address, cores)
        if resources.get("CPU", 0) < spec.chosen.threads_per_run:
            import ray

            ray.shutdown()
            raise StudyError(
                f"budgets.{spec.budget}.threads_per_run is {spec.chosen.threads_per_run}, but "
                f"Ray has {resources.get('CPU', 0):.0f} CPUs: no run could be scheduled"
            )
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
                _save(plan_path, plan)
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


def _save(path: Path, plan: Plan) -> None:
    write_atomic(path, lambda f: f.write(plan.to_json().encode()))
