"""run_graph.py's subcommands, one module each, and the process launcher (``launcher``).

Each subcommand module has NAME, HELP, ``add_arguments(parser)`` and ``run(args) -> int``.
``main`` parses, dispatches, and turns every error into one line and an exit status:
2 for a bad command line, 1 for a failure, 130 for Ctrl-C.
"""
from __future__ import annotations

import argparse
import os
import signal
import sys

from adverse_ros.errors import AdverseError
from cli import attack, drive, explain, listing, paint, redrive, replay, report, rerun
from cli.common import Parser, UsageError

SUBCOMMANDS = (listing, drive, paint, attack, replay, redrive, rerun, report, explain)
USAGE = """adverse_ros launcher: runs the node graph (world, driver, pattern injector, attacker).

  python run_graph.py list
  python run_graph.py drive --scenario right_turn --town town_a [--driver cil] [--json]
  python run_graph.py attack --scenario right_turn --optimizer bo --budget 30
  python run_graph.py replay BAG | redrive BAG --driver D | rerun BAG --driver D
  python run_graph.py report CAMPAIGN [CAMPAIGN ...] | explain BAG [--frames K ...]
"""


def build_parser() -> argparse.ArgumentParser:
    ap = Parser(prog="run_graph.py", description=USAGE,
                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True, parser_class=Parser)
    for mod in SUBCOMMANDS:
        mod.add_arguments(sub.add_parser(mod.NAME, help=mod.HELP))
    return ap


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except UsageError as exc:
        print(f"run_graph.py: error: {exc}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    command = {mod.NAME: mod.run for mod in SUBCOMMANDS}[args.cmd]
    try:
        return command(args)
    except KeyboardInterrupt:
        if os.environ.get("ADVERSE_ROS_DEBUG"):
            raise
        print("run_graph.py: interrupted; every node stopped", file=sys.stderr)
        return 130
    except (AdverseError, RuntimeError) as exc:
        print(f"run_graph.py: error: {exc}", file=sys.stderr)
        return 1
