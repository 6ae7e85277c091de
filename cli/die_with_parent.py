"""The entry of every node process the launcher starts: die with the launcher, then run the node.

    python -m cli.die_with_parent LAUNCHER_PID nodes.world_node --ros-args ...

The parent-death signal is set here, in the child after exec, and not in a ``preexec_fn``:
that runs between fork and exec in a copy of a parent that has live threads (the log
pumps, DDS), where Python documents it can deadlock. Linux sends the signal when the
*thread* that forked the child ends, so the launcher starts nodes from its main thread.
If the launcher is already gone (it died before the signal was armed), exit at once.
"""
from __future__ import annotations

import ctypes
import os
import runpy
import signal
import sys

PR_SET_PDEATHSIG = 1          # from <linux/prctl.h>
ORPHANED = 3                  # exit status when the launcher died before we started


def arm_parent_death_signal(sig: int = signal.SIGTERM) -> None:
    """SIGTERM this process when its parent (thread) dies, even by SIGKILL. Linux only."""
    if sys.platform != "linux":
        return
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_PDEATHSIG) failed")


def main(argv: list[str]) -> None:
    if len(argv) < 2 or not argv[0].isdigit():
        sys.exit("usage: python -m cli.die_with_parent LAUNCHER_PID MODULE [ARGS...]")
    launcher, module, rest = int(argv[0]), argv[1], argv[2:]
    arm_parent_death_signal()
    if os.getppid() != launcher:
        sys.exit(ORPHANED)
    sys.argv = [module, *rest]
    runpy.run_module(module, run_name="__main__", alter_sys=True)


if __name__ == "__main__":
    main(sys.argv[1:])
