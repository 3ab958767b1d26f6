"""The ``handservo`` command line: a thin layer over library functions.

Each subcommand lives in its own module ``servo.cli.<name>`` exposing ``register(subparsers)``, which
adds its parser and sets ``func`` to a callable taking the parsed arguments and returning an exit code.
Errors of the project's packages are reported as one clear line on stderr with exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys

from handposture.errors import HandPostureError
from robots.errors import RobotsError

from ..errors import ServoError

#: Subcommand modules, in the order ``--help`` lists them.
SUBCOMMANDS: tuple[str, ...] = ("demo", "render", "bench", "servo", "trials", "compare", "view", "track",
                               "live")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="handservo",
        description="Hand-guided robot grasping by visual servoing: track a gloved hand, "
        "servo an arm on it.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        importlib.import_module(f"servo.cli.{name}").register(sub)
    return parser


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that every ``finally`` and context manager cleans up."""


def _terminate(signum, frame) -> None:
    raise Terminated()


def main(argv: list[str] | None = None) -> int:
    if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
        signal.signal(signal.SIGTERM, _terminate)
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        # Started in the background by a shell without job control, which ignores SIGINT (and the
        # process keeps that): Ctrl-C or kill -INT must still stop it and clean up.
        signal.signal(signal.SIGINT, signal.default_int_handler)
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (HandPostureError, RobotsError, ServoError) as exc:
        print(f"handservo {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # an output folder that does not exist, a file where a folder should be ...
        print(f"handservo {args.command}: error: {exc}; check the input and output paths", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        terminated = isinstance(exc, Terminated)
        print(f"handservo {args.command}: {'terminated' if terminated else 'interrupted'}", file=sys.stderr)
        return 143 if terminated else 130

