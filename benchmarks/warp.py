"""The "warp" backend (MuJoCo Warp) against the "mujoco" backend (MuJoCo's C engine), in one run.

Speed: frames/s of the physics (`backend.step`) and of the env (`HexapodEnv.step`) against the
number of worlds, and the ratio to the "mujoco" backend stepping the same worlds on every core,
then the hours a 1.6 B-frame run (the paper's closed-loop budget) would take. A frame is one
15 ms control step of one world; the actions are random periodic gaits, so contacts come and go
as in training. Default worlds: 1 Ki to 64 Ki on a GPU, 64 to 1 Ki on the CPU (where Warp runs
every world on one core, as a correctness check).

Agreement: B whole episodes from the same start with the same controls on both backends, for
two kinds of controller: random periodic gaits and random open-loop MLPs as MAP-Elites starts
from (hidden [4, 4], weights U(-5, 5)). Reported: the torso's position gap over time, the
distances' correlation and gaps, the descriptors' gap and how often an episode lands in the
same archive cell. For scale, the same numbers for the C engine against itself with every
joint of the initial pose moved by 1e-7 rad: legged contact is chaotic, and float32 rounding is
a perturbation of that order.

    python benchmarks/warp.py [--device cuda] [--worlds 1024 4096 ...] [--steps 30]
                              [--episodes 64] [--skip-agreement] [--skip-speed]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

# This script is named like the `warp` package: its folder, first on sys.path, would shadow it.
sys.path = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]

import numpy as np
import torch
from scipy import stats

import hexrl
from hexrl.algorithms.archive import GridArchive
from hexrl.envs import MujocoBackend, WarpBackend, action_to_control, clock, random_gaits
from hexrl.envs.mujoco_backend import available_cores
from hexrl.policies import MLP

BUDGET = 1_598_599_800
"""Frames of one closed-loop run in the paper: (24,001 + 2) generations x 200 x 333 steps."""


def sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def seconds_per_step(step, target: torch.Tensor, device: torch.device, repeats: int) -> float:
    """Median seconds of one control step over `repeats` timed runs of `target.shape[1]`
    steps, after one warm-up step (compilation, graph capture)."""
    step(target[:, 0])
    sync(device)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for t in range(target.shape[1]):
            step(target[:, t])
        sync(device)
        times.append((time.perf_counter() - start) / target.shape[1])
    return statistics.median(times)


def speed(device: torch.device, worlds: list[int], steps: int, repeats: int) -> None:
    print(f"## Speed: {device_name(device)}; mujoco on {available_cores()} cores")
    print(f"{steps} control steps per timing, median of {repeats}\n")
    print(
        "| worlds | warp physics frames/s | warp env frames/s | mujoco frames/s | warp/mujoco "
        "| 1.6 B frames (warp env) |"
    )
    print("|---:|---:|---:|---:|---:|---:|")
    for n in worlds:
        action = random_gaits(n, seed=0)[:, 60 : 60 + steps]  # mid-gait: the feet are moving
        target = action_to_control(action)
        rates = {}
        for name, make in (
            ("warp", lambda n=n: WarpBackend(n, device=device)),
            ("mujoco", lambda n=n: MujocoBackend(n)),
        ):
            backend = make()
            t = target.to(backend.device)
            rates[name] = n / seconds_per_step(backend.step, t, backend.device, repeats)
            backend.close()
            del backend
        env = hexrl.make_env("hexapod", backend="warp", device=device, num_envs=n)
        td = env.reset()
        a = action.to(env.device)

        def env_step(a_t, td=td, env=env):
            td["action"] = a_t
            env.step(td)  # TorchRL's step: the env's checks and its TensorDict plumbing

        rates["env"] = n / seconds_per_step(env_step, a, env.device, repeats)
        env.close()
        hours = BUDGET / rates["env"] / 3600
        print(
            f"| {n:,} | {rates['warp']:,.0f} | {rates['env']:,.0f} | {rates['mujoco']:,.0f} "
            f"| {rates['warp'] / rates['mujoco']:.2f} | {hours:,.1f} h |",
            flush=True,
        )


def device_name(device: torch.device) -> str:
    if device.type == "cuda":
        return f"{torch.cuda.get_device_name(device)} (warp on {device})"
    return "CPU (warp on one core)"


def mlp_gaits(num: int, seed: int) -> torch.Tensor:
    """`[num, 333, 18]` actions of random open-loop MLPs as MAP-Elites starts from."""
    mlp = MLP(1, 18, [4, 4])
    g = torch.Generator().manual_seed(seed)
    params = (torch.rand(num, mlp.num_params, generator=g) * 2 - 1) * 5.0
    t = clock(torch.arange(333))
    return mlp(params, t.expand(num, *t.shape))


def compare(a, b) -> dict[str, float]:
    """Agreement numbers of two `Trajectory`s of the same B episodes."""
    gap = (a.qpos[..., :3].double() - b.qpos[..., :3].double()).norm(dim=-1)  # [B, T + 1]
    dist = [(t.qpos[:, -1, 0] - t.qpos[:, 0, 0]).double().numpy() for t in (a, b)]
    desc = [t.contact.double().mean(1) for t in (a, b)]
    d = np.abs(dist[0] - dist[1])
    out = {
        f"torso gap at {s / 66.6:.1f} s (median, mm)": 1e3 * float(gap[:, s].median())
        for s in (67, 167, 333)
    }
    out["torso gap at 5.0 s (90th pct, mm)"] = 1e3 * float(gap[:, -1].quantile(0.9))
    out["episodes within 1 mm for all 5 s (%)"] = 100 * float((gap.amax(1) < 1e-3).double().mean())
    out["distance Pearson"] = float(stats.pearsonr(*dist)[0])
    out["distance Spearman"] = float(stats.spearmanr(*dist)[0])
    out["distance gap median (cm)"] = 100 * float(np.median(d))
    out["distance gap 90th pct (cm)"] = 100 * float(np.percentile(d, 90))
    out["distance gap max (cm)"] = 100 * float(d.max())
    out["descriptor gap (mean abs)"] = float((desc[0] - desc[1]).abs().mean())
    for bins in (4, 5):
        cells = [GridArchive(num_params=1, bins=bins).cell_of(x) for x in desc]
        out[f"same cell, {bins} bins (%)"] = 100 * float((cells[0] == cells[1]).double().mean())
    out["diverged episodes"] = f"{int(a.diverged.any(1).sum())} / {int(b.diverged.any(1).sum())}"
    return out


def agreement(device: torch.device, episodes: int) -> None:
    print(
        f"\n## Agreement: {episodes} episodes of 333 steps per controller kind, warp on {device}\n"
    )
    zeros = torch.zeros(episodes, 18, dtype=torch.float64)
    nudge = torch.full_like(zeros, 1e-7)
    mujoco = MujocoBackend(1)
    warp = WarpBackend(1, device=device)
    columns = {}
    for kind, action in (
        ("random gaits", random_gaits(episodes, seed=0)),
        ("random MLPs", mlp_gaits(episodes, seed=0)),
    ):
        target = action_to_control(action)
        ref = mujoco.run_episodes(target, zeros, zeros)
        w = warp.run_episodes(target.to(device), zeros.to(device), zeros.to(device))
        w = type(w)(**{k: v.cpu() for k, v in w.__dict__.items()})
        nudged = mujoco.run_episodes(target, nudge, zeros)
        columns[f"{kind}: warp vs mujoco"] = compare(w, ref)
        columns[f"{kind}: mujoco +1e-7 rad vs mujoco"] = compare(nudged, ref)
    names = list(columns)
    print("| | " + " | ".join(names) + " |")
    print("|---|" + "---:|" * len(names))
    for row in columns[names[0]]:
        cells = [columns[n][row] for n in names]
        text = [c if isinstance(c, str) else f"{c:.3g}" for c in cells]
        print(f"| {row} | " + " | ".join(text) + " |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    parser.add_argument("--worlds", type=int, nargs="+")
    parser.add_argument("--steps", type=int, default=30, help="control steps per timing")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--episodes", type=int, default=64, help="episodes per agreement kind")
    parser.add_argument("--skip-agreement", action="store_true")
    parser.add_argument("--skip-speed", action="store_true")
    args = parser.parse_args()
    device = torch.device(args.device)
    torch.set_num_threads(1)  # the C engine's pool uses the cores; torch's ops are small
    default = [1024 * 2**k for k in range(7)] if device.type == "cuda" else [64, 256, 1024]
    if not args.skip_speed:
        speed(device, args.worlds or default, args.steps, args.repeats)
    if not args.skip_agreement:
        agreement(device, args.episodes)


if __name__ == "__main__":
    main()
