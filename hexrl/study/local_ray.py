"""The study's Ray: a local one on this machine's cores, whose processes carry the driver's
token so that a restarted driver stops what a killed one left, or a cluster by address."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import time
import uuid
from pathlib import Path
from typing import Any

from hexrl.checkpoint import write_atomic
from hexrl.study.state import StudyError

TOKEN = "HEXRL_STUDY_TOKEN"
NICENESS = "RAY_worker_niceness"  # Ray's own setting, read by the processes it starts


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
    while found and time.time() < deadline and any(_running(p) for p in found):
        time.sleep(0.1)
    return found


def _running(pid: int) -> bool:
    """Whether `pid` still runs: a zombie (ended, not yet reaped by its parent) holds no
    files and counts as gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rpartition(")")[2].split()[0] != "Z"  # the state, after the command's name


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
    """Connects to Ray at `address`, or starts a local Ray on `cores` CPUs whose processes
    carry this driver's token.

    Raises:
        StudyError: `address` can't be reached.
    """
    import ray

    if address is None:
        if not cores:
            raise ValueError(f"cores must be >= 1 for a local Ray, got {cores!r}")
        token = uuid.uuid4().hex
        info = {"pid": os.getpid(), "token": token, "address": None}
        write_atomic(study_dir / "driver.json", lambda f: f.write(json.dumps(info).encode()))
        # Inherited by the processes ray.init starts, and theirs. Ray runs its workers at
        # niceness 15 by default, so that anything else on the machine starves the study's
        # runs (a smoke study beside two busy processes on 2 cores: over 600 s, against 61 s
        # at the driver's niceness); a RAY_worker_niceness of the user's own still wins.
        env = {TOKEN: token, NICENESS: os.environ.get(NICENESS, "0")}
        before = {name: os.environ.get(name) for name in env}
        os.environ.update(env)
        try:
            ray.init(
                num_cpus=cores,
                include_dashboard=False,
                log_to_driver=False,
                configure_logging=False,
            )
        finally:  # the driver's own later children are not the local Ray's
            for name, value in before.items():
                if value is None:
                    del os.environ[name]
                else:
                    os.environ[name] = value
    else:
        try:
            ray.init(address=address, log_to_driver=False, configure_logging=False)
        except Exception as error:
            reason = str(error).strip().splitlines()[0] if str(error).strip() else ""
            raise StudyError(
                f"cannot reach Ray at {address!r}: {type(error).__name__}: {reason}"
            ) from error
    return ray.cluster_resources()
