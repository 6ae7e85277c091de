"""One training per run folder (the PPO pipeline's and A2C's): two would overwrite each
other's checkpoints and episode log."""
from __future__ import annotations

import os
from pathlib import Path

from ...errors import ConfigError


class RunLock:
    """One training per run folder: two would overwrite each other's checkpoints and log."""

    def __init__(self, run_dir: Path):
        self.path = run_dir / "lock"

    def __enter__(self):
        try:
            fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            pid = int(self.path.read_text().strip() or 0)
            if pid and Path(f"/proc/{pid}").exists():
                raise ConfigError(f"{self.path.parent} is in use by another training (pid {pid})") from None
            self.path.unlink()                           # left by a run that died
            fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        return self

    def __exit__(self, *exc):
        self.path.unlink(missing_ok=True)
