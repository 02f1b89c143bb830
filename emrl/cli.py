"""The `emrl` command: parses, validates and prints; the work is done elsewhere."""

import argparse
import pathlib
import sys

_RENDER_POLICIES = ("reference", "zero")


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit with code 2."""

    def error(self, message: str):
        """Prints `emrl: error: message` and exits 2."""
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="emrl", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    commands.add_parser("tasks", help="list the suite's tasks")
    render = commands.add_parser("render", help="render a policy's episode: video, stroboscope, plot")
    render.add_argument("domain")
    render.add_argument("task")
    render.add_argument("--policy", choices=_RENDER_POLICIES, default="reference")
    render.add_argument("--init", help="initial state of the task (pendulum: upright, bottom, uniform)")
    render.add_argument("--seed", type=int, default=0, help="seed of the task's initial state")
    render.add_argument("--video", type=pathlib.Path, help="MP4 path")
    render.add_argument("--strobe", type=pathlib.Path,
                        help="stroboscope PNG path; writes PATH (time strip) and PATH-ghosts.png")
    render.add_argument("--plot", type=pathlib.Path, help="time-series PNG path")
    return parser


def _tasks(args) -> None:
    import suite

    for domain, task in suite.ALL_TASKS:
        print(f"{domain} {task}")


def _render(args) -> None:
    from emrl import media

    paths = media.render_policy(args.domain, args.task, policy=args.policy, init=args.init,
                                seed=args.seed, video=args.video, strobe=args.strobe,
                                plot=args.plot)
    for path in paths:
        print(path)


_COMMANDS = {"tasks": _tasks, "render": _render}


def main(argv: list[str] | None = None) -> int:
    """Runs the `emrl` command line; returns the exit code."""
    args = _parser().parse_args(argv)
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
    return 0


if __name__ == "__main__":
    sys.exit(main())
