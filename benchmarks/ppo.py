"""PPO's training frames/s: on the hexapod against the raw physics limit and TorchRL's `GymEnv`,
and on HalfCheetah-v5 against Stable-Baselines3, each measured in one process.

(1) The hexapod at the paper's closed-loop settings (configs/ppo/closed_loop.yaml: [5, 5] nets,
    batches of 32 Ki frames, 10 epochs of 32 minibatches); a frame is one 15 ms control step.
    (a) raw `mujoco.rollout` of whole episodes, all cores, on joint targets PPO's stochastic
        policy produced: the physics limit for PPO's own gaits;
    (b) hexrl: one PPO iteration (the collection, then the updates) as `hexrl train` runs the
        config (512 staggered envs x 64 steps through `TaskCollector`, compiled update), and
        the same with the levers turned back one by one (their shares): TorchRL's
        `Collector`, then 256 envs x 128 steps, then the eager update, then 64 envs x 512
        steps in step (the config before);
    (c) baseline: the config's PPO on TorchRL's `GymEnv("hexrl/Hexapod-v0")`, one env, through
        TorchRL's `Collector` (`collector: Collector`), the way a Gymnasium env usually enters
        TorchRL; and, for comparison, the same through hexrl's `GymCollector` (`auto`).
    Targets on a 2-core machine: b/a >= 0.5 and b/c >= 5.
(2) HalfCheetah-v5 with 1 and 8 envs, 2,048 steps per env and batch, 10 epochs of 32
    minibatches, [64, 64] tanh nets (configs/ppo/gym_mujoco.yaml): hexrl as configured (compiled
    update, `GymCollector`), with the eager update, and with the eager update through TorchRL's
    `Collector` (the collection before `GymCollector`), against Stable-Baselines3's PPO with
    the same settings and `VecNormalize` (hexrl normalises observations and rewards as PPO2
    does). SB3 is a benchmark-only extra: `pip install -e ".[bench]"`; without it (2) is
    skipped. Target: hexrl >= SB3 in both.

Rounds run every contender in turn, so that a slow spell of the shared machine hits a round
alike; each ratio pairs runs of one round, and the tables show medians. torch runs on one
thread (as `hexrl train` sets it; SB3 too, which was faster so than with torch's default 2).

    python benchmarks/ppo.py [--rounds 3] [--baseline-rounds 1] [--cheetah-rounds 2] [--no-sb3]
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings
from pathlib import Path

import torch
from torchrl.envs import GymEnv, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type

from hexrl.algorithms import PPO
from hexrl.builders import build_algorithm
from hexrl.config import load_config
from hexrl.envs import action_to_control
from hexrl.envs.backends import available_cores
from hexrl.envs.normalization import NormalizeObservation

CONFIGS = Path(__file__).parents[1] / "configs" / "ppo"
TORCHRL = "algorithm.collector=Collector"
LEVERS = {
    "config: 512 staggered envs x 64 steps, compiled update, TaskCollector": [],
    "512 staggered envs x 64 steps, compiled update, TorchRL's Collector": [TORCHRL],
    "256 staggered envs x 128 steps, compiled update, Collector": ["env.num_envs=256", TORCHRL],
    "256 staggered envs x 128 steps, eager update, Collector": [
        "env.num_envs=256",
        "algorithm.compile=false",
        TORCHRL,
    ],
    "64 envs x 512 steps in step, eager update, Collector (before)": [
        "env.num_envs=64",
        "algorithm.staggered_starts=false",
        "algorithm.compile=false",
        TORCHRL,
    ],
}


def timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def recorded_targets(ppo: PPO) -> torch.Tensor:
    """`[N, T, 18]` joint targets of one stochastic episode per env, drawn by PPO's actor on a
    copy of its env behind a frozen copy of its observation normalisation."""
    env = ppo.env.like(ppo.env.batch_size[0], seed=0)
    norm = ppo._observation_norm()
    copy = NormalizeObservation(tuple(norm.stats.mean.shape), clip=norm.clip)
    copy.load_state_dict(norm.state_dict())
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        td = TransformedEnv(env, copy.freeze()).rollout(
            env.episode_steps, ppo.actor, break_when_any_done=False
        )
    return action_to_control(td["action"])


def hexapod(rounds: int, baseline_rounds: int) -> None:
    configs = {name: load_config(CONFIGS / "closed_loop.yaml", o) for name, o in LEVERS.items()}
    ppos = {name: build_algorithm(config) for name, config in configs.items()}
    config = configs[next(iter(LEVERS))]
    ppo = ppos[next(iter(LEVERS))]
    kwargs = {k: v for k, v in vars(config.algorithm).items() if k != "name"}
    kwargs["staggered_starts"] = False  # one env: nothing to stagger
    gyms = {}
    for collector in ("Collector", "auto"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            env = GymEnv("hexrl/Hexapod-v0", controller="closed_loop")
            gyms[collector] = PPO(env, **{**kwargs, "collector": collector})
        gyms[collector].set_seed(config.seed)
    batch = config.algorithm.frames_per_batch
    for p in ppos.values():
        p.set_seed(config.seed)
        p.step()  # warm-up: the first iteration compiles and fills caches
    zeros = torch.zeros(ppo.env.batch_size[0], 18, dtype=torch.float64)
    rows = {"a": [], "c": [], "c'": [], **{name: [] for name in ppos}}
    parts = {name: ([], []) for name in ppos}
    for r in range(rounds):
        target = recorded_targets(ppo)
        raw = timed(lambda t=target: ppo.env.backend.run_episodes(t, zeros, zeros))
        rows["a"].append(target.shape[0] * target.shape[1] / raw)
        for name, p in ppos.items():
            start = time.perf_counter()
            metrics = p.step()
            rows[name].append(batch / (time.perf_counter() - start))
            parts[name][0].append(metrics["time/collect_seconds"])
            parts[name][1].append(metrics["time/update_seconds"])
        if r < baseline_rounds:
            rows["c"].append(batch / timed(gyms["Collector"].step))
            rows["c'"].append(batch / timed(gyms["auto"].step))
        print(f"round {r}: " + ", ".join(f"{v[-1]:,.0f}" for v in rows.values() if v), flush=True)

    def over_a(name):
        return statistics.median(b / a for a, b in zip(rows["a"], rows[name], strict=True))

    print(
        f"\n(1) hexapod closed loop, batch {batch}, {config.algorithm.num_epochs} epochs x "
        f"{config.algorithm.num_minibatches} minibatches, {available_cores()} cores, "
        f"{rounds} rounds ({baseline_rounds} of (c))"
    )
    print("| what | frames/s | /a | collection s | updates s |")
    print("|---|---:|---:|---:|---:|")
    print(f"| (a) raw mujoco.rollout, whole episodes | {statistics.median(rows['a']):,.0f} | | | |")
    for name in ppos:
        collect, update = (statistics.median(x) for x in parts[name])
        print(
            f"| (b) {name} | {statistics.median(rows[name]):,.0f} | {over_a(name):.3f} "
            f"| {collect:.2f} | {update:.2f} |"
        )
    first = next(iter(ppos))
    if rows["c"]:
        c = statistics.median(rows["c"])
        b_over_c = statistics.median(b / c for b, c in zip(rows[first], rows["c"], strict=False))
        print(f"| (c) the config's PPO on GymEnv('hexrl/Hexapod-v0'), 1 env | {c:,.0f} | | | |")
        lean = statistics.median(rows["c'"])
        print(f"| (c') the same through GymCollector | {lean:,.0f} | | | |")
        print(f"b/a = {over_a(first):.3f} (target >= 0.5)   b/c = {b_over_c:.1f} (target >= 5)")


def sb3_ppo(num_envs: int, seed: int = 0):
    from stable_baselines3 import PPO as SB3PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.logger import Logger
    from stable_baselines3.common.vec_env import VecNormalize

    env = VecNormalize(make_vec_env("HalfCheetah-v5", n_envs=num_envs, seed=seed), gamma=0.99)
    model = SB3PPO(
        "MlpPolicy",
        env,
        n_steps=2048,
        batch_size=2048 * num_envs // 32,
        n_epochs=10,
        learning_rate=3e-4,
        clip_range=0.2,
        gamma=0.99,
        gae_lambda=0.95,
        ent_coef=0.0,
        vf_coef=0.5,
        max_grad_norm=0.5,
        policy_kwargs={"net_arch": [64, 64]},
        seed=seed,
        device="cpu",
    )
    # A logger without outputs: SB3's default makes a /tmp/SB3-<time> folder at every learn().
    model.set_logger(Logger(folder=None, output_formats=[]))
    return model


HEXRL = {
    " (the config)": [],
    ", eager update": ["algorithm.compile=false"],
    ", eager update, TorchRL's Collector": [
        "algorithm.compile=false",
        "algorithm.collector=Collector",
    ],
}
"""hexrl's HalfCheetah contenders: the config (compiled update, `GymCollector`), and each lever
turned back in turn."""


def cheetah(rounds: int, use_sb3: bool) -> None:
    contenders = {}
    for n in (1, 8):
        batch = 2048 * n
        label = f"{n} env{'s' * (n > 1)}"
        for suffix, more in HEXRL.items():
            overrides = [f"env.num_envs={n}", f"algorithm.frames_per_batch={batch}", *more]
            ppo = build_algorithm(load_config(CONFIGS / "gym_mujoco.yaml", overrides))
            ppo.set_seed(0)
            for _ in range(2):  # warm-up: the compiled update compiles in the first two steps
                ppo.step()
            contenders[f"hexrl, {label}{suffix}"] = (n, ppo.step)
        if use_sb3:
            model = sb3_ppo(n)
            model.learn(batch)  # warm-up

            def learn(model=model, batch=batch):
                model.learn(batch, reset_num_timesteps=False)

            contenders[f"SB3, {label}"] = (n, learn)
    # An untimed round: without it the first contender's first timed round ran at about half
    # its speed in every run (after the other contenders' warm-ups; not a recompilation).
    for _, step in contenders.values():
        step()
    rates = {name: [] for name in contenders}
    for r in range(rounds):
        for name, (n, step) in contenders.items():
            rates[name].append(2048 * n / timed(step))
        print(f"round {r}: " + ", ".join(f"{v[-1]:,.0f}" for v in rates.values()), flush=True)
    print(f"\n(2) HalfCheetah-v5, 2,048 steps per env and batch, {rounds} rounds")
    print("| what | frames/s | / SB3 |")
    print("|---|---:|---:|")
    for name, values in rates.items():
        n = contenders[name][0]
        sb3 = rates.get(f"SB3, {n} env{'s' * (n > 1)}")
        ratio = (
            f"{statistics.median(a / b for a, b in zip(values, sb3, strict=True)):.2f}"
            if sb3 and not name.startswith("SB3")
            else ""
        )
        print(f"| {name} | {statistics.median(values):,.0f} | {ratio} |")
    if use_sb3:
        print("target: hexrl / SB3 >= 1 with 1 and with 8 envs (ratios paired within a round)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--baseline-rounds", type=int, default=1, help="(c) is ~60 s a round")
    parser.add_argument("--cheetah-rounds", type=int, default=2, help="0 skips (2)")
    parser.add_argument("--no-sb3", action="store_true", help="(2) without Stable-Baselines3")
    args = parser.parse_args()
    warnings.filterwarnings("ignore")
    torch.set_num_threads(1)
    if args.rounds:
        hexapod(args.rounds, args.baseline_rounds)
    if args.cheetah_rounds:
        try:
            import stable_baselines3  # noqa: F401

            use_sb3 = not args.no_sb3
        except ImportError:
            print("Stable-Baselines3 is not installed (pip install -e '.[bench]'): hexrl only")
            use_sb3 = False
        cheetah(args.cheetah_rounds, use_sb3)


if __name__ == "__main__":
    main()
