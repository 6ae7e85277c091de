"""run_graph.py's subcommands, one module each, and the process launcher (``launcher``).

Each subcommand module has NAME, HELP, ``add_arguments(parser)`` and ``run(args) -> int``.
``main`` parses, dispatches, and turns every error into one line and an exit status:
2 for a bad command line, 1 for a failure, 130 for Ctrl-C (ADVERSE_ROS_DEBUG=1: tracebacks).
"""
from __future__ import annotations

import argparse
import os
import signal
import sys

from adverse_ros.errors import AdverseError


def subcommands() -> tuple:
    """The subcommand modules, in --help order. Imported when a command line is parsed, not
    with the package: every graph node starts as `python -m cli.die_with_parent`, and the
    subcommands' imports (towns, BO's scipy.stats) cost each node process CPU it never uses."""
    from cli import (attack, defend, drive, explain, listing, paint, pattern, redrive, replay,
                     report, rerun, study, up)

    return (listing, drive, pattern, paint, attack, replay, redrive, rerun, report, explain,
            study, defend, up)


USAGE = """adverse_ros launcher: runs the node graph (world, driver, pattern injector, attacker).

  python run_graph.py list
  python run_graph.py drive --scenario right_turn --town town_a [--driver cil] [--json]
  python run_graph.py pattern PATTERN.json --out canvas.png   (look before painting)
  python run_graph.py attack --scenario right_turn --optimizer bo --budget 30
  python run_graph.py up --driver expert   (stays up for your ROS 2 clients until Ctrl-C)
  python run_graph.py replay BAG | redrive BAG --driver D | rerun BAG --driver D
  python run_graph.py report CAMPAIGN [CAMPAIGN ...] | explain BAG [--frames K ...]
"""


def build_parser() -> argparse.ArgumentParser:
    from cli.common import Parser

    ap = Parser(prog="run_graph.py", description=USAGE,
                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True, parser_class=Parser)
    for mod in subcommands():
        mod.add_arguments(sub.add_parser(mod.NAME, help=mod.HELP))
    return ap


def main(argv=None) -> int:
    from cli.common import UsageError

    try:
        args = build_parser().parse_args(argv)
    except UsageError as exc:
        print(f"run_graph.py: error: {exc}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    command = {mod.NAME: mod.run for mod in subcommands()}[args.cmd]
    try:
        return command(args)
    except BaseException as exc:  # noqa: B036 - each kind becomes one line and a status
        if os.environ.get("ADVERSE_ROS_DEBUG") or isinstance(exc, SystemExit):
            raise
        code, line = error_line(exc)
        print(f"run_graph.py: {line}", file=sys.stderr)
        return code


def error_line(exc: BaseException) -> tuple[int, str]:
    """(exit status, one line) for an exception that ended a subcommand. Our own errors and
    OS errors (a folder that can't be written, ...) are the user's to fix; anything else is
    a bug in this project, said so, with the way to see the traceback."""
    from cli.common import UsageError

    if isinstance(exc, KeyboardInterrupt):
        return 130, "interrupted; every node stopped"
    text = " ".join(str(exc).split())
    if isinstance(exc, UsageError):       # a check across arguments, made in run()
        return 2, f"error: {text}"
    if isinstance(exc, (AdverseError, RuntimeError)):
        return 1, f"error: {text}"
    if isinstance(exc, OSError):
        where = f": {exc.filename}" if exc.filename else ""
        return 1, f"error: {exc.strerror or text}{where}"
    return 1, (f"internal error (a bug; ADVERSE_ROS_DEBUG=1 shows the traceback): "
               f"{type(exc).__name__}: {text}")
