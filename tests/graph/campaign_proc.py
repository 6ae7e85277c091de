"""A campaign run as its own ``run_graph.py attack`` process, for the kill and Ray tests:
its stderr read live (the worker pid lines), its store read while it runs, and checks that
a finished campaign lost, duplicated and half-scored nothing."""
import queue
import re
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from pathlib import Path

from adverse_ros import contract as ct
from adverse_ros.recording.bags import read_episode
from adverse_ros.attack.config import AttackConfig
from adverse_ros.attack.store import CampaignStore

REPO = Path(__file__).resolve().parents[2]
PIDS = re.compile(r"^worker (\S+): (.*)$")


class CampaignProcess:
    """``run_graph.py attack ARGS --out OUT`` started now; ``pids`` fill in as workers start."""

    def __init__(self, out: Path, *args: str):
        self.out = Path(out)
        self.proc = subprocess.Popen([sys.executable, str(REPO / "run_graph.py"), "attack",
                                      *args, "--out", str(out)], cwd=REPO, text=True,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        self.lines: queue.Queue = queue.Queue()
        self.stderr: list[str] = []
        self.pids: dict[str, dict[str, int]] = {}
        self.stdout: list[str] = []
        self._readers = [threading.Thread(target=lambda: [self.lines.put(x.rstrip())
                                                          for x in self.proc.stderr]),
                         threading.Thread(target=lambda: self.stdout.extend(self.proc.stdout))]
        for t in self._readers:
            t.daemon = True
            t.start()

    def pump(self) -> None:
        while not self.lines.empty():
            line = self.lines.get()
            self.stderr.append(line)
            m = PIDS.match(line)
            if m and " pid " in m.group(2):
                self.pids[m.group(1)] = {k: int(v) for k, v in
                                         re.findall(r"(\w+) pid (\d+)", m.group(2))}

    def until(self, what, timeout_s: float, label: str) -> None:
        """Wait (bounded) until what() is true, failing with the stderr tail."""
        deadline = time.monotonic() + timeout_s
        while not what():
            self.pump()
            assert self.proc.poll() is None or what(), \
                f"campaign exited ({self.proc.returncode}) before {label}: {self.stderr[-8:]}"
            assert time.monotonic() < deadline, f"no {label} within {timeout_s} s: {self.stderr[-8:]}"
            time.sleep(0.05)

    def finish(self, timeout_s: float = 240.0) -> int:
        """Wait (bounded) for the exit and the end of its output; the exit status."""
        try:
            self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.send_signal(signal.SIGKILL)
            self.proc.wait(30)
            raise
        for t in self._readers:
            t.join(30)
        self.pump()
        return self.proc.returncode

    def rows(self) -> list[tuple]:
        """(index, worker) of the stored attacks, read while the campaign may be writing."""
        db = self.out / "campaign.sqlite"
        if not db.exists():
            return []
        # A short busy timeout: a poll that meets the writer's lock returns at once and the
        # caller polls again (5 s blocks could hold a waiting test past its moment).
        c = None
        try:
            c = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=0.2)
            return c.execute('SELECT "index", worker FROM episodes WHERE role = ? '
                             'ORDER BY "index"', ("attack",)).fetchall()
        except sqlite3.OperationalError:              # being created, or locked just now
            return []
        finally:
            if c is not None:
                c.close()


def expected_parameters(cfg: AttackConfig) -> list[list[float]]:
    """What a random or grid campaign proposes, by index (values never matter there)."""
    strategy = cfg.strategy()
    out = []
    for _ in range(cfg.budget):
        x = strategy.ask(1)[0]
        strategy.tell(x[None], [0.0])
        out.append(list(x))
    return out


def check_campaign(out: Path, cfg: AttackConfig) -> CampaignStore:
    """Every attack index stored once with the uninterrupted run's parameters, each bag
    complete (every per-frame topic holds the row's frames), no partial bag left. (A bag
    landed just before a kill has no row: resume renames it .orphan and re-runs it.)"""
    store = CampaignStore(Path(out) / "campaign.sqlite")
    attacks = store.attacks()
    assert [r.index for r in attacks] == list(range(cfg.budget))
    assert [r.parameters for r in attacks] == expected_parameters(cfg)
    for r in store.episodes():
        counts = read_episode(store.bag_file(r)).counts
        assert all(counts.get(t) == r.frames for t in ct.PER_FRAME_TOPICS), (r.index, counts)
    bags = Path(out) / "bags"
    assert not list(bags.glob("*.partial"))
    assert len(list(bags.glob("*.mcap"))) == len(store.episodes()) == cfg.budget + 1
    return store
