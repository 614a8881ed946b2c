"""Frames/s of the hexapod env against the raw physics limit, measured in one process.

All of (a)-(c) simulate the same B trajectories: (b) runs B different random closed-loop
MLPs, its actions are recorded, and (a) and (c) replay them open loop from the same noise-free
start, so the physics work is identical (contacts, not steps, set MuJoCo's cost).

(a) raw `mujoco.rollout` of those whole episodes, all cores: the limit;
(b) `HexapodEnv.rollout`, closed loop, B random 18 -> 4 -> 5 -> 18 tanh MLPs batched with bmm;
(c) the open-loop fast path `HexapodEnv.run_open_loop` on the recorded actions;
(d) TorchRL's `GymEnv("hexrl/Hexapod-v0")`, one env, random actions.

A frame is one 15 ms control step. Each figure is the median of `--repeats` timed runs after a
warm-up run. Targets on a 2-core machine: b/a >= 0.85, c/a >= 0.95.

    python benchmarks/env_throughput.py [--batch 256] [--repeats 5]
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import time

import mujoco
import mujoco.rollout
import numpy as np
import torch
from tensordict.nn import TensorDictModule
from torchrl.envs import GymEnv

import hexrl
from hexrl.envs import EPISODE_STEPS, HEXAPOD_XML, action_to_control
from hexrl.envs.mujoco_backend import available_cores


def interleaved(fns: dict, repeats: int) -> dict[str, list[float]]:
    """Seconds per call of each function, timed in rounds (a, b, c, a, b, c, ...) after one
    warm-up call each, so that a slow spell of the shared machine hits all of a round alike."""
    times = {name: [] for name in fns}
    for fn in fns.values():
        fn()
    for _ in range(repeats):
        for name, fn in fns.items():
            start = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - start)
    return times


class RandomMLPs(torch.nn.Module):
    """B independent 18 -> 4 -> 5 -> 18 tanh MLPs, one per env, as batched matrix products."""

    def __init__(self, batch: int, sizes=(18, 4, 5, 18), scale: float = 1.0) -> None:
        super().__init__()
        g = torch.Generator().manual_seed(0)
        self.weights = [
            torch.randn(batch, i, o, generator=g) * scale for i, o in itertools.pairwise(sizes)
        ]
        self.biases = [torch.randn(batch, 1, o, generator=g) * scale for o in sizes[1:]]

    def forward(self, obs: torch.Tensor) -> torch.Tensor:  # [B, 18] -> [B, 18]
        h = obs[:, None, :]
        for k, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = torch.baddbmm(b, h, w)
            h = torch.tanh(h) if k < len(self.weights) - 1 else h
        return h[:, 0]


def raw_rollout(target: np.ndarray, threads: int):
    model = mujoco.MjModel.from_xml_path(str(HEXAPOD_XML))
    datas = [mujoco.MjData(model) for _ in range(threads)]
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    start = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, mujoco.MjData(model), start, spec)
    substeps = round(0.015 / model.opt.timestep)
    batch = len(target)
    ctrl = np.repeat(target, substeps, axis=1)
    initial = np.tile(start, (batch, 1))
    pool = mujoco.rollout.Rollout(nthread=threads if threads > 1 else 0)
    # The best chunk size of those tried is the limit; the env uses the same rule.
    chunks = sorted({max(1, batch // (threads * k)) for k in (10, 32)})
    return {c: lambda c=c: pool.rollout(model, datas, initial, ctrl, chunk_size=c) for c in chunks}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--torch-threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.torch_threads)
    threads, batch = available_cores(), args.batch
    frames, gym_steps = batch * EPISODE_STEPS, 2 * EPISODE_STEPS

    env = hexrl.make_env("hexapod", controller="closed_loop", num_envs=batch, reset_noise_scale=0)
    policy = TensorDictModule(RandomMLPs(batch), in_keys=["observation"], out_keys=["action"])

    def closed_loop():
        with torch.no_grad():
            return env.rollout(EPISODE_STEPS, policy, break_when_any_done=False)

    action = closed_loop()["action"]  # [B, 333, 18]
    open_env = hexrl.make_env("hexapod", controller="open_loop", num_envs=1)
    gym = GymEnv("hexrl/Hexapod-v0", controller="closed_loop")
    gym.set_seed(0)

    raw = raw_rollout(action_to_control(action).numpy(), threads)
    fns = {f"raw, chunk {c}": run for c, run in raw.items()}
    fns["(b) HexapodEnv.rollout, closed loop + MLPs"] = closed_loop
    fns["(c) HexapodEnv.run_open_loop (fast path)"] = lambda: open_env.run_open_loop(action)
    fns["(d) GymEnv('hexrl/Hexapod-v0'), 1 env"] = lambda: gym.rollout(
        gym_steps, break_when_any_done=False
    )
    seconds = interleaved(fns, args.repeats)
    # Per round, the limit is the fastest chunk size, and each ratio pairs runs of one round.
    limit = [min(r) for r in zip(*(seconds[f"raw, chunk {c}"] for c in raw), strict=True)]
    rows = {"(a) raw mujoco.rollout, whole episodes": (frames, limit)}
    for name, t in seconds.items():
        if name.startswith("("):
            rows[name] = (gym_steps if name.startswith("(d)") else frames, t)

    print(
        f"B = {batch}, {threads} physics threads, {args.torch_threads} torch thread(s), "
        f"median of {args.repeats} rounds"
    )
    print(f"| {'what':<44} | frames/s | ratio to (a) |")
    print(f"|{'-' * 46}|---------:|-------------:|")
    for name, (n, t) in rows.items():
        rate = n / statistics.median(t)
        ratio = statistics.median(n / x / (frames / a) for x, a in zip(t, limit, strict=True))
        print(f"| {name:<44} | {rate:>8,.0f} | {ratio:>12.3f} |")
    print("targets: b/a >= 0.85, c/a >= 0.95")


if __name__ == "__main__":
    main()
