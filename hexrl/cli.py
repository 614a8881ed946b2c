"""The `hexrl` command line."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path


def demo(args: argparse.Namespace) -> int:
    """Runs a batch of episodes and prints each one's fitness and descriptor."""
    import torch

    from hexrl.envs import make_env, random_gaits
    from hexrl.envs.contract import fitness_unit

    where = {} if args.device is None else {"device": args.device}
    env = make_env(
        args.robot,
        controller=args.controller,
        num_envs=args.num_envs,
        seed=args.seed,
        backend=args.backend,
        **where,
    )
    steps, joints = env.episode_steps, env.action_spec.shape[-1]
    start = time.perf_counter()
    if args.controller == "open_loop":
        out = env.run_open_loop(random_gaits(args.num_envs, args.seed, args.robot).to(env.device))
        fitness, descriptor = out[env.fitness_key], out[env.descriptor_key]
        how = "random periodic gaits, open-loop fast path"
    else:
        g = torch.Generator().manual_seed(args.seed)

        def policy(td):  # uniform random actions from a seeded generator
            action = torch.rand(args.num_envs, joints, generator=g) * 2 - 1
            return td.set("action", action.to(env.device))

        td = env.rollout(steps, policy, break_when_any_done=False)
        fitness = td["next", env.fitness_key][:, -1, 0]
        descriptor = td["next", env.descriptor_key][:, -1]
        how = "uniform random actions, LocomotionEnv.rollout"
    seconds = time.perf_counter() - start
    legs, unit = descriptor.shape[-1], fitness_unit(env)
    header = f"{env.fitness_key} ({unit})" if unit else env.fitness_key
    print(f"{args.num_envs} {args.robot} episodes of {steps} steps ({args.controller}, {how})")
    print(f"{'env':>4} {header:>13}   descriptor: contact fraction of legs 0-{legs - 1}")
    for i, (d, c) in enumerate(zip(fitness.tolist(), descriptor.tolist(), strict=True)):
        print(f"{i:>4} {d:>13.3f}   " + " ".join(f"{x:.2f}" for x in c))
    best = int(fitness.argmax())
    frames = args.num_envs * steps
    print(
        f"best: env {best}, {float(fitness[best]):.3f}{' ' + unit if unit else ''}; "
        f"{frames} frames in {seconds:.2f} s ({frames / seconds:,.0f} frames/s)"
    )
    env.close()
    return 0


def train(args: argparse.Namespace) -> int:
    """Starts a run from a config, or continues one with --resume."""
    from hexrl.builders import build_trainer, resume
    from hexrl.config import load_config
    from hexrl.envs.contract import fitness_unit, is_task_env

    if args.resume is not None and args.config is not None and "=" in args.config:
        # argparse gave the first key=value to the optional CONFIG
        args.config, args.overrides = None, [args.config, *args.overrides]
    if (args.config is None) == (args.resume is None):
        return _fail("train needs either CONFIG or --resume RUN_DIR (not both)")
    if args.resume is not None:
        if args.overrides:
            return _fail(f"--resume takes no key=value overrides, got {args.overrides}")
        trainer = resume(args.resume)
        print(f"resuming {args.resume} at {trainer.frames:,} frames", file=sys.stderr)
    else:
        trainer = build_trainer(load_config(args.config, args.overrides))
    iterations = trainer.iteration
    try:
        metrics = trainer.train()
    finally:
        trainer.algorithm.close()  # collectors and their worker processes
    if trainer.iteration == iterations:
        print(f"{trainer.run_dir} has already spent its {trainer.total_frames:,} frames")
        return 0
    fps = trainer.frames / trainer.elapsed if trainer.elapsed else float("nan")
    # The headline metric (random search and MAP-Elites: the best so far; PPO: its episodes'
    # mean) and the evaluation's mean.
    tags = [trainer.algorithm.headline()]
    tags += [tag for tag in metrics if tag.startswith("eval/") and not tag.endswith("_min")]
    env = trainer.algorithm.env
    fitness, unit = (env.fitness_key, fitness_unit(env)) if is_task_env(env) else ("", "")
    unit = {tag: f" {unit}" if unit and fitness in tag else "" for tag in tags}
    scores = "".join(f"; {tag} {metrics[tag]:.3f}{unit[tag]}" for tag in tags if tag in metrics)
    print(
        f"{trainer.frames:,} frames in {trainer.elapsed:.1f} s ({fps:,.0f} frames/s)"
        f"{scores}; run in {trainer.run_dir}"
    )
    if trainer.stop_reason:
        print(f"stopped early: {trainer.stop_reason}")
    return 0


def evaluate(args: argparse.Namespace) -> int:
    """Replays a run's best policy (or a cell's) and prints each episode's score and
    descriptor."""
    from torchrl.envs import RewardSum, TransformedEnv

    from hexrl.algorithms import evaluate_policy
    from hexrl.builders import build_env, episode_steps, load_run
    from hexrl.envs.contract import fitness_unit

    algorithm, config, path = load_run(args.run_dir)
    policy = algorithm.policy(args.cell)
    if config.env.is_gym:
        env = TransformedEnv(
            build_env(config.env, seed=args.seed, num_envs=args.episodes),
            RewardSum(),
            auto_unwrap=False,
        )
        result = evaluate_policy(
            env, policy, fitness_key="episode_reward", max_steps=episode_steps(config.env)
        )
        what, unit = "return", ""
    else:
        threads = {"num_threads": 1} if config.env.backend == "mujoco" else {}  # a few episodes
        env = build_env(config.env, seed=args.seed, num_envs=args.episodes, **threads)
        result = evaluate_policy(env, policy)
        what, unit = env.fitness_key, fitness_unit(env)
    where = config.env.name if config.env.is_gym else f"{config.env.name}, {config.env.controller}"
    print(f"{path}: {args.episodes} episodes ({where}, seed {args.seed})")
    d = result.descriptor.shape[-1]
    columns = f"   descriptor: contact fraction of legs 0-{d - 1}" if d else ""
    header = f"{what} ({unit})" if unit else what
    print(f"{'episode':>7} {header:>13}{columns}")
    for i, (score, c) in enumerate(
        zip(result.fitness.tolist(), result.descriptor.tolist(), strict=True)
    ):
        print(f"{i:>7} {score:>13.3f}   " + " ".join(f"{x:.2f}" for x in c))
    print(f"mean {what} {float(result.fitness.mean()):.3f}" + (f" {unit}" if unit else ""))
    env.close()
    return 0


def export(args: argparse.Namespace) -> int:
    """Writes a run's best policy (or a cell's elite, or the algorithm's picture) as a file that
    loads without hexrl."""
    from hexrl.algorithms.picture import save_figure
    from hexrl.builders import load_run
    from hexrl.policies import export_policy

    algorithm, config, _ = load_run(args.run_dir)
    if args.format == "picture":
        figure = algorithm.figure()
        if figure is None:
            return _fail(
                f"--format picture needs an algorithm that keeps a picture (MAP-Elites), "
                f"{args.run_dir} ran {config.algorithm.name}"
            )
        print(save_figure(figure, args.output or Path(args.run_dir) / "archive.png"))
        return 0
    policy = algorithm.policy(args.cell)
    suffix = ".pt" if args.format == "torchscript" else ".state_dict.pt"
    output = Path(args.output or Path(args.run_dir) / f"policy{suffix}")
    observation = getattr(algorithm, "observation_name", None) or getattr(
        algorithm.env, "observation_name", "observation"
    )
    drives = {} if config.env.is_gym else {"robot": config.env.name}
    drives |= {} if config.env.is_gym else {"controller": config.env.controller}
    print(export_policy(policy, output, format=args.format, observation=observation, env=drives))
    return 0


def render(args: argparse.Namespace) -> int:
    """Renders a run's policy (or an exported policy.pt), or a gallery of its archive, as a
    video."""
    from hexrl.render import render_gallery, render_policy

    source = Path(args.source)
    size = {"width": args.width, "height": args.height}
    size = {k: v for k, v in size.items() if v is not None} | {"fps": args.fps}
    if args.gallery is not None:
        if args.cell is not None or args.episodes != 1:
            return _fail("--gallery draws one episode of each of N elites: no --cell or --episodes")
        if source.is_file():
            return _fail(f"--gallery needs a MAP-Elites run directory, got the file {source}")
        out = args.out or source / "gallery.mp4"
        path, cells = render_gallery(source, out, args.gallery, seed=args.seed, **size)
        print(f"{path}: cells {', '.join(map(str, cells))}")
        return 0
    out = args.out or (source.parent if source.is_file() else source) / "gait.mp4"
    path = render_policy(
        source,
        out,
        cell=args.cell,
        episodes=args.episodes,
        seed=args.seed,
        robot=args.robot,
        controller=args.controller,
        **size,
    )
    print(path)
    return 0


def info(args: argparse.Namespace) -> int:
    """Prints versions, robots, physics backends, algorithms' names and cores, importing no
    torch (it reads package metadata), so it answers at once."""
    import platform
    from importlib.metadata import PackageNotFoundError, version
    from importlib.util import find_spec

    from hexrl.envs.backends import available_backends, available_cores
    from hexrl.envs.robots import available_robots

    packages = ["hexrl", "torch", "torchrl", "tensordict", "mujoco", "gymnasium", "numpy"]
    print(f"python {platform.python_version()} ({platform.platform()})")
    for name in packages:
        print(f"{name} {version(name)}")
    print(f"robots: {', '.join(available_robots())} (plugins may register more)")
    print(f"backends: {', '.join(available_backends())}")
    for name in ("mujoco-warp", "warp-lang"):
        try:
            print(f"{name} {version(name)}")
        except PackageNotFoundError:
            print(f"{name} not installed (backend 'warp' needs it: pip install -e '.[warp]')")
            break
    print(f"cores available: {available_cores()}")
    # torch's build, read from its version file rather than imported (a second or two).
    spec = find_spec("torch")
    built = {}
    if spec is not None and spec.origin is not None:
        exec(Path(spec.origin).with_name("version.py").read_text(), {}, built)
    driver = Path("/proc/driver/nvidia/version").exists()
    cuda = built.get("cuda")
    print(
        f"cuda: torch built {'for CUDA ' + cuda if cuda else 'without CUDA'}; "
        f"NVIDIA driver {'present' if driver else 'absent'}"
    )
    return 0


def configs(args: argparse.Namespace) -> int:
    """Prints the packaged configs' names and descriptions, importing no torch."""
    from hexrl._packaged import format_configs

    print(format_configs())
    return 0


def study(args: argparse.Namespace) -> int:
    """Runs (or continues) a study, or prints its plan with --dry-run."""
    import os

    from hexrl.study import load_spec, run_study

    spec = load_spec(args.spec, args.overrides)
    if args.dry_run:
        from hexrl.study.dry_run import format_plan

        print(format_plan(spec, cores=args.cores))
        return 0
    address = args.address or os.environ.get("RAY_ADDRESS") or None
    command = " ".join(["hexrl", "study", args.spec, *args.overrides])
    study_dir = run_study(spec, address=address, cores=args.cores, command=command)
    print(f"study done: {study_dir / 'report.md'}")
    return 0


def report(args: argparse.Namespace) -> int:
    """Rewrites a study's results.csv, stats.json, figures and report.md from its runs."""
    from hexrl.study.report import write_all
    from hexrl.study.state import read_study_dir

    spec, plan = read_study_dir(Path(args.study_dir))
    write_all(spec, Path(args.study_dir), plan, force=args.force)
    print(Path(args.study_dir) / "report.md")
    return 0


def compare(args: argparse.Namespace) -> int:
    """Prints the statistics between groups of runs."""
    from hexrl.study.compare import compare_runs, format_comparison

    result = compare_runs(args.run_dirs, groups=args.group or [], at=args.at, metric=args.metric)
    print(format_comparison(result))
    return 0


def _frames(text: str) -> int:
    """`2e6` or `2000000` as an int (argparse's type for frame counts)."""
    value = float(text)
    if not value.is_integer() or value < 0:
        raise argparse.ArgumentTypeError(f"frames must be a whole number >= 0, got {text!r}")
    return int(value)


def _fail(message: str) -> int:
    print(f"hexrl: error: {message}", file=sys.stderr)
    return 2


def _demo_command(commands: argparse._SubParsersAction) -> None:
    """`hexrl demo`'s arguments."""
    from hexrl.envs import DEFAULT_ROBOT

    p = commands.add_parser("demo", help="build a robot's env, run episodes, print results")
    p.add_argument(
        "--robot", default=DEFAULT_ROBOT, help=f"a registered robot (default {DEFAULT_ROBOT})"
    )
    p.add_argument("--controller", choices=["open_loop", "closed_loop"], default="open_loop")
    p.add_argument("--num-envs", type=int, default=16, help="episodes to run (default 16)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--backend", default="mujoco", help="physics backend (default mujoco)")
    p.add_argument("--device", help="the backend's device, e.g. cuda or cpu (default its own)")
    p.set_defaults(run=demo)


def _train_command(commands: argparse._SubParsersAction) -> None:
    """`hexrl train`'s arguments."""
    p = commands.add_parser(
        "train",
        help="train from a config, or resume a run",
        description="Train from a YAML config with key=value overrides, or resume a run.",
        epilog="example: hexrl train random_search/open_loop seed=3 total_frames=2e6",
    )
    p.add_argument(
        "config",
        nargs="?",
        help="a YAML run config (a file, or a packaged name from `hexrl configs`, e.g. "
        "random_search/open_loop)",
    )
    p.add_argument("overrides", nargs="*", help="key=value config overrides, e.g. seed=3")
    p.add_argument("--resume", metavar="RUN_DIR", help="continue this run from its checkpoint")
    p.set_defaults(run=train)


def _evaluate_command(commands: argparse._SubParsersAction) -> None:
    """`hexrl evaluate`'s arguments."""
    p = commands.add_parser("evaluate", help="replay a run's best policy")
    p.add_argument("run_dir", help="the run's directory")
    p.add_argument("--episodes", type=int, default=1, help="episodes to run (default 1)")
    p.add_argument("--seed", type=int, default=0, help="seeds the reset noise (default 0)")
    p.add_argument("--cell", type=int, help="MAP-Elites: this cell's elite, not the best")
    p.set_defaults(run=evaluate)


def _export_command(commands: argparse._SubParsersAction) -> None:
    """`hexrl export`'s arguments."""
    p = commands.add_parser("export", help="write a run's best policy for use without hexrl")
    p.add_argument("run_dir", help="the run's directory")
    p.add_argument(
        "--format",
        choices=["torchscript", "state_dict", "picture"],
        default="torchscript",
        help="the policy as TorchScript (default) or weights, or a MAP-Elites archive as a PNG",
    )
    p.add_argument("--cell", type=int, help="MAP-Elites: this cell's elite, not the best")
    p.add_argument(
        "--output", "-o", help="default RUN_DIR/policy.pt, policy.state_dict.pt or archive.png"
    )
    p.set_defaults(run=export)


def _render_command(commands: argparse._SubParsersAction) -> None:
    """`hexrl render`'s arguments."""
    p = commands.add_parser(
        "render",
        help="render a run's gait (or an archive's gallery) as an MP4 or GIF",
        description="Render episodes of a run's best policy, a MAP-Elites cell's elite or an "
        "exported policy.pt headless (MuJoCo's renderer), at real-time speed, with the time and "
        "distance on the frames; or N far-apart elites of an archive side by side.",
        epilog="examples: hexrl render RUN_DIR --out gait.gif; hexrl render RUN_DIR --gallery 6",
    )
    p.add_argument("source", help="a run directory, or a policy.pt from hexrl export")
    p.add_argument("--out", "-o", help="the video, .mp4 or .gif (default RUN_DIR/gait.mp4, or "
                   "gallery.mp4 with --gallery)")  # fmt: skip
    p.add_argument("--cell", type=int, help="MAP-Elites: this cell's elite, not the best")
    p.add_argument("--episodes", type=int, default=1, help="episodes, one after another")
    p.add_argument("--gallery", type=int, metavar="N", help="N far-apart elites side by side")
    p.add_argument("--seed", type=int, default=0, help="seeds the reset noise (default 0)")
    p.add_argument("--width", type=int, help="frame width in pixels (default 480; tile: 320)")
    p.add_argument("--height", type=int, help="frame height (default 360; tile: 240)")
    p.add_argument("--fps", type=float, default=30.0, help="the frame rate to approach at "
                   "real-time speed (default 30: every 2nd hexapod step, 33.3/s)")  # fmt: skip
    p.add_argument("--robot", help="for a policy.pt that does not record it, e.g. hexapod")
    p.add_argument("--controller", choices=["open_loop", "closed_loop"],
                   help="for a policy.pt that does not record it")  # fmt: skip
    p.set_defaults(run=render)


def _study_command(commands: argparse._SubParsersAction) -> None:
    """`hexrl study`'s arguments."""
    p = commands.add_parser(
        "study",
        help="run the paper's study (search, replications, statistics, report) on Ray",
        description="Run a study spec on a local Ray (default) or a Ray cluster; the same "
        "command continues a killed study.",
        epilog="example: hexrl study configs/study/open_loop.yaml budget=laptop seed=1",
    )
    p.add_argument("spec", help="a study spec: a file, or a packaged name (study/open_loop)")
    p.add_argument("overrides", nargs="*", help="key=value overrides, e.g. budget=laptop")
    p.add_argument(
        "--dry-run", action="store_true", help="print the plan and its hours, run nothing"
    )
    p.add_argument("--address", help="a Ray cluster, e.g. ray://head:10001 (default: RAY_ADDRESS, "
                   "else a local Ray on this machine)")  # fmt: skip
    p.add_argument("--cores", type=int, help="the local Ray's CPUs (default: every core)")
    p.set_defaults(run=study)


def _report_command(commands: argparse._SubParsersAction) -> None:
    """`hexrl report`'s arguments."""
    p = commands.add_parser("report", help="rewrite a study's statistics, figures and report")
    p.add_argument("study_dir", help="the study's directory")
    p.add_argument("--force", action="store_true", help="write even if results.csv then loses "
                   "runs whose directories are gone (by default that is refused)")  # fmt: skip
    p.set_defaults(run=report)


def _compare_command(commands: argparse._SubParsersAction) -> None:
    """`hexrl compare`'s arguments."""
    p = commands.add_parser(
        "compare",
        help="statistics between groups of runs",
        epilog="example: hexrl compare runs/map_elites/hexapod/open_loop/* "
        "runs/ppo/hexapod/open_loop/* --at 2e6",
    )
    p.add_argument("run_dirs", nargs="+", help="run directories")
    p.add_argument("--at", type=_frames, help="the frame to compare at (default: the last "
                   "frame every run reached)")  # fmt: skip
    p.add_argument("--metric", help="the logged tag (default: each algorithm's paper metric)")
    p.add_argument(
        "--group",
        action="append",
        metavar="NAME=GLOB",
        help="group runs by path pattern instead of by algorithm (repeatable)",
    )
    p.set_defaults(run=compare)


def _info_command(commands: argparse._SubParsersAction) -> None:
    """`hexrl info`'s arguments."""
    p = commands.add_parser("info", help="versions, physics backends and cores")
    p.set_defaults(run=info)


def _configs_command(commands: argparse._SubParsersAction) -> None:
    """`hexrl configs`'s arguments."""
    p = commands.add_parser("configs", help="list the packaged configs and study specs")
    p.set_defaults(run=configs)


_COMMANDS = (
    _demo_command,
    _train_command,
    _evaluate_command,
    _export_command,
    _render_command,
    _study_command,
    _report_command,
    _compare_command,
    _info_command,
    _configs_command,
)
"""Each subcommand's parser builder, in `--help`'s order."""


def _parser() -> argparse.ArgumentParser:
    from hexrl import __version__

    parser = argparse.ArgumentParser(prog="hexrl", description=__doc__)
    parser.add_argument("--version", action="version", version=f"hexrl {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)
    for add in _COMMANDS:
        add(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `hexrl` command; returns the exit code.

    Each command imports what it needs when it runs: `--help`, `--version`, `info` and
    `configs` import no torch.
    """
    args = _parser().parse_args(argv)
    for name in ("num_envs", "episodes", "cores", "gallery"):
        if getattr(args, name, None) is not None and getattr(args, name) < 1:
            return _fail(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    if args.command not in ("info", "configs"):
        import torch

        # The physics threads take every core; torch's own threads would spin against them.
        torch.set_num_threads(1)
    try:
        return args.run(args)
    except (ValueError, FileExistsError) as error:
        return _fail(str(error))
    except Exception as error:
        from hexrl.checkpoint import CheckpointError
        from hexrl.render.scene import RenderError
        from hexrl.study.state import StudyError

        if isinstance(error, CheckpointError | RenderError | StudyError):
            return _fail(str(error))
        raise


if __name__ == "__main__":
    sys.exit(main())
