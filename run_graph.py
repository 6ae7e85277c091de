#!/usr/bin/env python3
"""adverse_ros launcher: ``python run_graph.py --help``. The subcommands live in cli/."""
import sys

from cli import main

if __name__ == "__main__":
    sys.exit(main())
