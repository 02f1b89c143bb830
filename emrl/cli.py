"""On-line EM reinforcement learning (Yoshimoto, Ishii & Sato 2000) on MuJoCo tasks.

  emrl train pendulum swingup --out runs/pendulum     train the emrl preset, write a run folder
  emrl evaluate runs/pendulum --video                 score the trained agent, render it
  emrl render acrobot balance --agent runs/acrobot    render a policy from any start
  emrl reproduce --seeds 10                           many seeds of every task and preset
  emrl ladder --tasks pendulum/swingup                the rungs from the paper's preset to emrl
  emrl presets pendulum swingup                       every value of the task's presets
"""

import argparse
import contextlib
import os
import pathlib
import signal
import sys

_RENDER_POLICIES = ("reference", "zero")


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit with code 2."""

    def error(self, message: str):
        """Prints `emrl: error: message` and exits 2."""
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="emrl", description=__doc__,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    commands.add_parser("tasks", help="list the suite's tasks")
    presets = commands.add_parser("presets", help="print every value of a task's presets")
    presets.add_argument("domain", nargs="?", help="e.g. pendulum (default: every task)")
    presets.add_argument("task", nargs="?", help="e.g. swingup")
    render = commands.add_parser("render",
                                 help="render a policy's episode: video, stroboscope, plot")
    render.add_argument("domain", help="e.g. pendulum (emrl tasks lists them)")
    render.add_argument("task", help="e.g. swingup")
    who = render.add_mutually_exclusive_group()
    who.add_argument("--policy", choices=_RENDER_POLICIES,
                     help="a suite controller (default: reference)")
    who.add_argument("--agent", type=pathlib.Path, metavar="RUN",
                     help="a trained agent: a run folder or its agent.npz")
    render.add_argument("--init", help="initial state of the pendulum's episode: upright, "
                                       "bottom, uniform or mixed (the acrobot takes none)")
    render.add_argument("--state", type=_floats, metavar="Q,...,QDOT,...",
                        help="start here instead: the angles, then the velocities")
    render.add_argument("--seed", type=_non_negative_int, default=0,
                        help="seed of the task's initial state (default: %(default)s)")
    render.add_argument("--video", type=pathlib.Path, help="MP4 path")
    render.add_argument("--strobe", type=pathlib.Path,
                        help="stroboscope PNG path; writes PATH (time strip) and PATH-ghosts.png")
    render.add_argument("--plot", type=pathlib.Path, help="time-series PNG path")

    train = commands.add_parser("train",
                                help="train the on-line EM actor-critic; write a run folder")
    train.add_argument("domain", help="e.g. pendulum (emrl tasks lists them)")
    train.add_argument("task", help="e.g. swingup")
    train.add_argument("--episodes", type=_positive_int, default=40,
                       help="episodes to train (default: %(default)s)")
    train.add_argument("--seed", type=_non_negative_int, default=0,
                       help="the run's seed: all its randomness (default: %(default)s)")
    train.add_argument("--out", type=pathlib.Path, required=True, help="run folder to write")
    train.add_argument("--preset", default="emrl",
                       help="emrl, previous or paper (default: %(default)s; emrl presets)")
    train.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="override one value of the preset, e.g. temperature=0.3 "
                            "(repeatable; emrl presets lists the keys)")
    train.add_argument("--overwrite", action="store_true", help="replace an existing run folder")
    train.add_argument("--resume", action="store_true",
                       help="continue the run in --out (its own config and seed) to --episodes")
    train.add_argument("--no-media", action="store_true", help="skip the video and pictures")

    reproduce = commands.add_parser(
        "reproduce", help="many seeds x tasks x presets (x a config grid), then a report")
    _many_runs(reproduce, first_seed=0)
    reproduce.add_argument("--presets", default="emrl,previous",
                           help="comma-separated (default: %(default)s)")
    reproduce.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                           help="override a config value in every run (repeatable)")
    reproduce.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2",
                           help="sweep: one group of runs per value (repeatable: all "
                                "combinations)")
    reproduce.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/reproduce"),
                           help="report folder; the runs go in OUT/runs")
    reproduce.add_argument("--videos", type=pathlib.Path,
                           help="folder for the figures, the learning curves and the MP4s "
                                "(default: OUT/videos)")
    reproduce.add_argument("--no-figures", action="store_true",
                           help="skip the figures and videos (tables and curves only)")

    ladder = commands.add_parser(
        "ladder", help="paper -> emrl one change a rung, and emrl with each undone, compared")
    _many_runs(ladder, first_seed=600)
    ladder.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/ladder"),
                        help="report folder; the runs go in OUT/runs")

    evaluate = commands.add_parser("evaluate", help="evaluate a run folder's deterministic actor")
    evaluate.add_argument("run", type=pathlib.Path, help="run folder (or its agent.npz)")
    evaluate.add_argument("--video", nargs="?", const=True, type=pathlib.Path, metavar="MP4",
                          help="also render the episode a run shows (default: RUN/policy.mp4)")
    return parser


def _many_runs(parser: argparse.ArgumentParser, first_seed: int) -> None:
    """The arguments of the commands that run many seeds: which runs, and where they run."""
    parser.add_argument("--seeds", type=_positive_int, default=10,
                        help="seeds per group (default: %(default)s)")
    parser.add_argument("--first-seed", type=_non_negative_int, default=first_seed,
                        help="seeds are FIRST_SEED .. FIRST_SEED + SEEDS - 1 (default: "
                             "%(default)s)")
    parser.add_argument("--episodes", type=_positive_int, default=40,
                        help="the budget of each run (default: %(default)s)")
    parser.add_argument("--tasks", default="pendulum/swingup,acrobot/balance",
                        help="comma-separated DOMAIN/TASK")
    parser.add_argument("--workers", type=_positive_int, default=os.cpu_count() or 1,
                        help="processes (local) or CPUs of a local Ray; default: all")
    parser.add_argument("--backend", choices=("local", "ray"), default="local")
    parser.add_argument("--address", help="Ray cluster to join (default: start a local Ray)")


def _version() -> str:
    import importlib.metadata

    try:
        return importlib.metadata.version("emrl")
    except importlib.metadata.PackageNotFoundError:
        return "(not installed)"


def _floats(text: str) -> list[float]:
    """An argparse type: comma-separated numbers."""
    try:
        return [float(item) for item in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be comma-separated numbers, got {text!r}") \
            from None


def _positive_int(text: str) -> int:
    return _int_at_least(text, 1)


def _non_negative_int(text: str) -> int:
    return _int_at_least(text, 0)


def _int_at_least(text: str, least: int) -> int:
    """An argparse type: an integer >= `least`, else a one-line error naming both."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if value < least:
        raise argparse.ArgumentTypeError(f"must be at least {least}, got {value}")
    return value


def _tasks(args) -> None:
    import suite

    for domain, task in suite.ALL_TASKS:
        print(f"{domain} {task}")


def _presets(args) -> None:
    from emrl import presets

    if (args.domain is None) != (args.task is None):
        raise ValueError("emrl presets takes a DOMAIN and a TASK, or neither")
    columns = [c for c in presets.COLUMNS
               if args.domain is None or c[:2] == (args.domain, args.task)]
    if not columns:
        presets.preset(args.domain, args.task)  # raises naming the valid tasks
    width = max(len(key) for key in presets.TABLE)
    print(" " * width + "".join(f"  {f'{d}/{t}/{n}':>24}" for d, t, n in columns))
    for key, row in presets.TABLE.items():
        values = [row[presets.COLUMNS.index(c)] for c in columns]
        print(f"{key:<{width}}" + "".join(f"  {_shown(v):>24}" for v in values))


def _shown(value) -> str:
    return ",".join(f"{v:g}" for v in value) if isinstance(value, tuple) else f"{value}"


def _render(args) -> None:
    from suite import rendering

    policy, name = args.policy or "reference", None
    if args.agent is not None:
        from emrl import run

        loaded = run.load_agent(args.agent)
        if (loaded.config.domain, loaded.config.task) != (args.domain, args.task):
            raise ValueError(f"{args.agent} holds an agent of {loaded.config.domain} "
                             f"{loaded.config.task}, not of {args.domain} {args.task}")
        policy, name = loaded.act, f"{loaded.config.actor} actor after {loaded.episode} episodes"
    paths = rendering.render_policy(args.domain, args.task, policy=policy, init=args.init,
                                    state=args.state, seed=args.seed, video=args.video,
                                    strobe=args.strobe, plot=args.plot, name=name)
    for path in paths:
        print(path)


def _train(args) -> None:
    from emrl import presets, run

    if args.resume and args.overwrite:
        raise ValueError("--resume and --overwrite exclude each other")
    if args.resume and not (args.out / "config.json").exists():
        raise ValueError(f"{args.out} holds no run to resume")
    if not args.resume:
        overrides = presets.parse_overrides(args.set)
        resolved = presets.with_overrides(presets.preset(args.domain, args.task, args.preset),
                                         overrides)
    from tqdm import tqdm

    with run.folder_lock(args.out):  # checked and written by this run alone
        if not args.resume:
            run.prepare_run_folder(args.out, overwrite=args.overwrite)
        with tqdm(total=args.episodes, unit="episode",
                  desc=f"{args.domain}.{args.task}") as bar:
            def progress(row):
                bar.n = row["episode"]
                bar.set_postfix(ret=f"{row['train_return']:.0f}",
                                success=f"{row['success_fraction']:.2f}",
                                units=f"{row['critic_units']}/{row['actor_units']}")

            if args.resume:
                trained = run.resume(args.out, args.episodes, progress=progress, media=False)
            else:
                trained = run.train(resolved, args.seed, args.episodes, args.out,
                                    progress=progress, media=False, preset=args.preset,
                                    overrides=overrides)
        solved = trained.episodes_to_success
        print(f"solved at episode {solved}" if solved
              else f"not solved in {args.episodes} episodes")
        if not args.no_media:
            print("writing the video and figures ...", flush=True)
            run.write_run_media(args.out, trained.agent.agent, trained.rows)
    for path in sorted(args.out.iterdir()):
        if not path.name.startswith("."):
            print(path)


def _grid(items: list[str]) -> dict[str, list[str]]:
    grid = {}
    for item in items:
        key, sep, values = item.partition("=")
        if not sep or not key or not values:
            raise ValueError(f"--grid takes KEY=V1,V2,..., got {item!r}")
        grid[key] = values.split(",")
    return grid


def _run_jobs(args, jobs: list, name: str) -> int:
    """Runs the jobs into OUT/runs with a progress bar; returns how many ran here."""
    from tqdm import tqdm

    from emrl import reproduce, run

    if args.address and args.backend != "ray":
        raise ValueError("--address needs --backend ray")
    run.make_writable_folder(args.out / "runs")
    # Ray joined before the bar starts, so that a refused connection prints one line
    backend = (reproduce.ray_session(args.workers, args.address) if args.backend == "ray"
               else contextlib.nullcontext())
    with backend, tqdm(total=len(jobs), unit="run", desc=name) as bar:
        return reproduce.run_all(jobs, args.out / "runs", args.backend, args.workers,
                                 args.address, progress=lambda job: bar.update(1))


def _command(args) -> str:
    return ("emrl " + " ".join(sys.argv[1:] if args.argv is None else args.argv)).strip()


def _seeds(args) -> range:
    return range(args.first_seed, args.first_seed + args.seeds)


def _reproduce(args) -> None:
    import time

    import suite
    from emrl import presets, reproduce

    start = time.perf_counter()
    jobs = reproduce.make_jobs(
        suite.parse_tasks(args.tasks), args.presets.split(","), _seeds(args), args.episodes,
        fixed=presets.parse_overrides(args.set), grid=_grid(args.grid))
    ran = _run_jobs(args, jobs, "reproduce")
    print("writing the report, curves" + ("" if args.no_figures else ", figures and videos")
          + " ...", flush=True)
    summary = reproduce.write_report(jobs, args.out / "runs", args.out,
                                     args.videos or args.out / "videos", _command(args), start,
                                     figures=not args.no_figures, ran=ran)
    print(reproduce.results_table(summary["groups"]))
    print(args.out / "report.md")


def _ladder(args) -> None:
    import suite
    from emrl import ladder

    tasks, seeds = suite.parse_tasks(args.tasks), _seeds(args)
    jobs = list(dict.fromkeys(job for domain, task in tasks
                              for group in ladder.groups(domain, task, seeds,
                                                         args.episodes)[0]
                              for job in group.jobs))
    _run_jobs(args, jobs, "ladder")
    print(ladder.write_report(tasks, seeds, args.episodes, args.out / "runs", args.out,
                              _command(args)))
    print(args.out / "ladder.md")


def _evaluate(args) -> None:
    from emrl import run

    for key, value in run.evaluate_run(args.run).items():
        print(f"{key}: {value}")
    if args.video:
        folder = args.run if args.run.is_dir() else args.run.parent
        print(run.write_video(args.run, folder / "policy.mp4" if args.video is True
                              else args.video))


_COMMANDS = {"tasks": _tasks, "presets": _presets, "render": _render, "train": _train,
             "reproduce": _reproduce, "ladder": _ladder, "evaluate": _evaluate}


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    """Runs the `emrl` command line; returns the exit code (130 when interrupted)."""
    args = _parser().parse_args(argv)
    args.argv = argv
    previous = signal.signal(signal.SIGTERM, _interrupt)  # a kill stops workers, as Ctrl-C
    try:
        _COMMANDS[args.command](args)
    except (ValueError, OSError) as error:
        print(f"emrl: error: {error}", file=sys.stderr)
        return 2
    except RuntimeError as error:  # a RenderingError (bad set-up) carries exit_code 2
        print(f"emrl: error: {error}", file=sys.stderr)
        return getattr(error, "exit_code", 1)
    except KeyboardInterrupt:
        print("emrl: interrupted", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    return 0


if __name__ == "__main__":
    sys.exit(main())
