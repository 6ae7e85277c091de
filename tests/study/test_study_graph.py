"""Graph level: a tiny study (the expert driver, Fig. 6 at scale 0.02: seven campaigns of one
attack each, two workers with a graph each) killed with SIGKILL mid-way, then run again."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from adverse_ros.attack.store import CampaignStore
from adverse_ros.study import paper_plan

REPO = Path(__file__).resolve().parents[2]


def _complete(out: Path) -> int:
    n = 0
    for db in (out / "campaigns").glob("*/campaign.sqlite"):
        with CampaignStore(db) as store:
            n += store.n_attacks >= 1
    return n


def _alive(out: Path) -> list[int]:
    """Processes whose command line names the study folder (the parent and its workers)."""
    pids = []
    for p in Path("/proc").iterdir():
        try:
            if p.name.isdigit() and str(out) in (p / "cmdline").read_bytes().decode(errors="replace"):
                pids.append(int(p.name))
        except OSError:
            continue
    return pids


def test_a_killed_study_resumes_where_it_stopped(tmp_path):
    out = tmp_path / "study"
    cmd = [sys.executable, "run_graph.py", "study", "paper", "--out", str(out), "--scale", "0.02",
           "--drivers", "expert", "--sections", "fig6", "--workers", "2", "--no-reports"]
    planned = len(paper_plan(0.02, ("expert",), ("fig6",)))
    first = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             text=True, start_new_session=True)
    deadline = time.monotonic() + 240
    while _complete(out) < 2:
        assert first.poll() is None, first.stdout.read()[-2000:]
        assert time.monotonic() < deadline, "no campaign completed within 240 s"
        time.sleep(0.3)
    first.send_signal(signal.SIGKILL)            # the parent only: workers die with it
    first.wait(10)
    first.stdout.close()
    gone = time.monotonic() + 60
    while _alive(out) and time.monotonic() < gone:
        time.sleep(0.5)
    assert not _alive(out), "workers outlived the study"
    assert _complete(out) < planned              # killed mid-way

    again = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr[-2000:]
    assert f"all {planned} campaigns complete" in again.stdout
    folders = sorted((out / "campaigns").iterdir())
    assert len(folders) == planned
    for folder in folders:
        with CampaignStore(folder / "campaign.sqlite") as store:
            rows = store.episodes()
            assert [r.role for r in rows] == ["baseline", "attack"], folder.name
            assert {p.name for p in (folder / "bags").glob("*.mcap")} == \
                {Path(r.bag_path).name for r in rows}
        assert not list(folder.rglob("*.partial"))
    assert (out / "results" / "results.md").is_file()
    assert os.path.getsize(out / "results" / "fig6.csv") > 0
