"""The ``quadattitude`` command: sweep, bench, reproduce, episode, margin, scenarios, tune, tune-suite (one module per command).

Every error a user can cause ends with one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from .._startup import gc_paused

with gc_paused():  # the commands import the harness and the analysis (quadattitude._startup)
    from . import bench, episode, margin, reproduce, scenarios, sweep, tune, tune_suite
    from ._common import Parser, Progress, one_line

__all__ = ["main", "run_command_line", "build_parser", "Progress"]

_COMMANDS = {"sweep": sweep, "bench": bench, "reproduce": reproduce, "episode": episode, "margin": margin, "scenarios": scenarios, "tune": tune,
             "tune-suite": tune_suite}


def _version() -> str:
    from .._version import __version__

    return __version__


def _mujoco_version() -> str:
    import mujoco

    return mujoco.__version__


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="quadattitude", description="Quadrotor attitude control under input delay: MuJoCo benchmark.")
    p.add_argument("--version", action="version", version=f"quadattitude {_version()} (mujoco {_mujoco_version()})")
    sub = p.add_subparsers(dest="command", parser_class=Parser, metavar="COMMAND")
    for module in _COMMANDS.values():
        module.add_parser(sub)
    return p


def run_command_line() -> int:
    """The ``quadattitude`` program (console script, ``python -m quadattitude.cli``):
    :func:`main` on ``sys.argv``, then :func:`quadattitude._startup.freeze_for_exit`, which
    spares the interpreter's final garbage collections (start and exit: about 0.07 s with it,
    0.35-0.37 s without). In-process callers (tests, notebooks) call :func:`main`, which leaves the
    collector alone."""
    from .._startup import freeze_for_exit

    try:
        return main()
    finally:
        freeze_for_exit()


def main(argv: Sequence[str] | None = None) -> int:
    """The ``quadattitude`` command on ``argv`` (default ``sys.argv[1:]``); its exit code.

    In-process callers use this; the program itself is :func:`run_command_line`."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:  # a bare `quadattitude`: what it can do, not an error
        parser.print_help()
        return 0
    try:
        return _COMMANDS[args.command].run(args)
    except BrokenPipeError:
        # the reader went away (`quadattitude scenarios | head -1`): stop quietly, as a
        # pipeline expects, and keep the interpreter from reporting the closed stdout at exit
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except (ValueError, OSError) as exc:
        sys.stderr.write(f"quadattitude {args.command}: error: {one_line(str(exc))}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("quadattitude: interrupted\n")
        return 130
