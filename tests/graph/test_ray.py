"""A campaign on a Ray cluster of two nodes on this machine (each `ray start --num-cpus 1`):
both nodes run episodes, and a worker actor killed mid-episode has its episode re-run on
the other, with nothing lost and nothing counted twice."""
import contextlib
import os
import queue
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest

from adverse_ros.attack.config import AttackConfig
from campaign_proc import CampaignProcess, check_campaign

RAY = Path(sys.executable).parent / "ray"


def _start(args, wait_for: str, timeout_s: float = 120.0):
    """`ray start ... --block` (it stops what it started on SIGTERM); the line with wait_for."""
    proc = subprocess.Popen([str(RAY), "start", *args, "--block", "--disable-usage-stats"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env={**os.environ, "RAY_USAGE_STATS_ENABLED": "0"})
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [lines.put(x) for x in proc.stdout], daemon=True).start()
    deadline, seen = time.monotonic() + timeout_s, []
    while not any(wait_for in x for x in seen):
        assert proc.poll() is None, f"ray start exited: {seen[-5:]}"
        assert time.monotonic() < deadline, f"ray start: no {wait_for!r} in {timeout_s} s"
        with contextlib.suppress(queue.Empty):
            seen.append(lines.get(timeout=0.2))
    return proc, next(x for x in seen if wait_for in x)


@contextlib.contextmanager
def ray_cluster():
    """A head and a second node, 1 CPU each, in a temp dir of their own (a short path: Ray's
    unix sockets live there); both stopped, the dir removed, in a finally."""
    temp = tempfile.mkdtemp(prefix="ray_", dir="/tmp")
    procs = []
    try:
        head, line = _start(["--head", "--num-cpus", "1", "--port", "0", "--temp-dir", temp,
                             "--include-dashboard=false"], "ray start --address=")
        procs.append(head)
        address = line.split("--address=")[1].strip().strip("'\"")
        procs.append(_start(["--address", address, "--num-cpus", "1"], "Ray runtime started")[0])
        yield address
    finally:
        for proc in reversed(procs):
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(60)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(10)
        shutil.rmtree(temp, ignore_errors=True)


@pytest.mark.slow
def test_a_ray_campaign_runs_on_both_nodes_and_reruns_a_killed_workers_episode(tmp_path):
    cfg = AttackConfig(scenario="straight", driver="expert", optimizer="random", budget=6,
                       seed=11)
    with ray_cluster() as address:
        camp = CampaignProcess(tmp_path / "camp", "--driver", "expert", "--scenario", "straight",
                               "--optimizer", "random", "--budget", "6", "--seed", "11",
                               "--ray", address, "--workers", "2")
        camp.until(lambda: len(camp.pids) == 2, 240, "two Ray workers")
        nodes = {name.split("/")[0] for name in camp.pids}
        assert len(nodes) == 2, camp.pids             # one actor on each node
        camp.until(lambda: len({w for _, w in camp.rows()}) == 2, 180,
                   "an attack stored by each worker")
        victim = sorted(camp.pids)[0]
        os.kill(camp.pids[victim]["recorder"], signal.SIGKILL)     # the actor, mid-episode
        assert camp.finish() == 0, camp.stderr[-10:]
    store = check_campaign(tmp_path / "camp", cfg)
    assert {w.split("/")[0] for w in store.workers()} == nodes     # both nodes ran episodes
    lost = [x for x in camp.stderr if "running it on another worker, try 2 of 3" in x]
    assert len(lost) == 1 and f"Ray worker {victim} died" in lost[0], \
        [x for x in camp.stderr if "try" in x]


@pytest.mark.slow
def test_a_study_on_ray_runs_on_both_nodes_and_reruns_a_killed_workers_campaign(tmp_path):
    from adverse_ros.attack.store import CampaignStore
    from adverse_ros.study import paper_plan

    out = tmp_path / "study"
    planned = len(paper_plan(0.02, ("expert",), ("fig6",)))
    with ray_cluster() as address:
        proc = subprocess.Popen(
            [sys.executable, "run_graph.py", "study", "paper", "--out", str(out), "--scale",
             "0.02", "--drivers", "expert", "--sections", "fig6", "--ray", address,
             "--workers", "2", "--no-reports"], cwd=Path(__file__).resolve().parents[2],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        lines: queue.Queue = queue.Queue()
        reader = threading.Thread(target=lambda: [lines.put(x) for x in proc.stdout],
                                  daemon=True)
        reader.start()
        seen, deadline = [], time.monotonic() + 300
        while not any("complete on ray:" in x for x in seen):
            assert proc.poll() is None, seen[-10:]
            assert time.monotonic() < deadline, seen[-10:]
            with contextlib.suppress(queue.Empty):
                seen.append(lines.get(timeout=0.2))
        ready = [x for x in seen if " ready for expert (pid " in x]
        assert len(ready) == 2, seen
        victim = int(ready[0].rsplit("(pid ", 1)[1].rstrip(")\n"))
        os.kill(victim, signal.SIGKILL)                       # an actor, with its graph
        status = proc.wait(300)
        reader.join(10)
    while not lines.empty():
        seen.append(lines.get_nowait())
    assert status == 0, seen[-10:]
    assert any(f"all {planned} campaigns complete" in x for x in seen), seen[-10:]
    died = [x for x in seen if "died running" in x]
    assert len(died) == 1 and "running it again (2 of 3)" in died[0], died
    nodes = set()
    for folder in sorted((out / "campaigns").iterdir()):
        with CampaignStore(folder / "campaign.sqlite") as store:
            rows = store.episodes()
            assert [r.role for r in rows] == ["baseline", "attack"], folder.name
            nodes |= {r.worker.split("/")[0] for r in rows}
        assert {p.name for p in (folder / "bags").glob("*.mcap")} == \
            {Path(r.bag_path).name for r in rows}
    assert len(list((out / "campaigns").iterdir())) == planned
    assert len(nodes) == 2, nodes                              # both nodes ran campaigns
    assert not list(out.glob(".incoming-*")) and (out / "results" / "results.md").is_file()
