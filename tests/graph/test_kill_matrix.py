"""The kill matrix (issue 12): kill -9 one process during a campaign, each in its own run.

With one worker (the default) the mission node that records lives in the attacker's own
process; with two, each worker process holds its own. The rule, one for every node:
- a graph node of the only worker dies: the campaign ends, naming the node, and the rerun
  of the same command resumes;
- a node or the worker process of one of two workers dies: its episode is re-run on the
  other worker and the campaign completes;
- the attacker dies: every worker and node goes with it; the rerun resumes.
Afterwards every attack index is stored once, with the uninterrupted run's proposal, and
every bag holds all its frames.
"""
import os
import signal
import time
from dataclasses import replace

import pytest

from adverse_ros.attack.config import AttackConfig
from campaign_proc import CampaignProcess, check_campaign

BUDGET, SEED = 5, 5          # enough that both workers are busy when one is killed
CFG = AttackConfig(scenario="straight", driver="expert", optimizer="random", budget=BUDGET,
                   seed=SEED)
ARGS = ("--driver", "expert", "--scenario", "straight", "--optimizer", "random",
        "--budget", str(BUDGET), "--seed", str(SEED))


def _alive(pid: int) -> bool:
    """Whether ``pid`` still runs (a zombie, exited but not yet reaped, does not)."""
    try:
        return open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _start_and_kill(out, workers: int, target: str) -> CampaignProcess:
    """Start the campaign; once an attack is stored, kill -9 ``target`` of the last worker
    (a node name, 'recorder' = the process holding the mission node, or 'attacker')."""
    camp = CampaignProcess(out, *ARGS, "--workers", str(workers))
    camp.until(lambda: len(camp.pids) == workers, 240, f"{workers} worker(s) up")
    camp.until(lambda: len(camp.rows()) >= 1, 240, "a stored attack")
    victim = sorted(camp.pids)[-1]
    pid = camp.proc.pid if target == "attacker" else camp.pids[victim][target]
    os.kill(pid, signal.SIGKILL)
    return camp


@pytest.mark.parametrize("node", ["world", "driver", "pattern_injector"])
def test_a_dead_node_of_the_only_worker_ends_the_campaign_naming_it_and_the_rerun_resumes(
        tmp_path, node):
    camp = _start_and_kill(tmp_path / "c", 1, node)
    assert camp.finish() == 1
    last = camp.stderr[-1]
    assert last.startswith(f"run_graph.py: error: {node} node exited with code -9") and \
        last.endswith("no episode worker left: rerun the same command to resume"), last
    assert 1 <= len(camp.rows()) < BUDGET
    again = CampaignProcess(tmp_path / "c", *ARGS, "--workers", "1")
    assert again.finish() == 0, again.stderr[-5:]
    check_campaign(tmp_path / "c", CFG)


@pytest.mark.parametrize("target", ["world", "recorder"])
def test_a_dead_node_or_worker_of_two_has_its_episode_rerun_on_the_other(tmp_path, target):
    camp = _start_and_kill(tmp_path / "c", 2, target)
    assert camp.finish() == 0, camp.stderr[-5:]
    victim = sorted(camp.pids)[-1]
    why = "world node exited with code -9" if target == "world" else \
        f"episode worker {victim} (pid {camp.pids[victim]['recorder']}) exited with code -9"
    lost = [x for x in camp.stderr if "running it on another worker, try 2 of 3" in x]
    assert len(lost) == 1 and why in lost[0] and f"(worker {victim})" in lost[0], camp.stderr[-5:]
    store = check_campaign(tmp_path / "c", CFG)
    # The survivor stored the lost episode (whether the victim stored one before it died
    # depends on which worker was quicker).
    survivor = sorted(camp.pids)[0]
    name = lost[0].split(":", 1)[0]
    rows = {f"attack_{r.index:04d}": r.worker for r in store.attacks()}
    if name == "baseline":
        assert store.baseline().worker == survivor
    else:
        assert rows[name] == survivor, (name, rows)


def test_a_killed_attacker_takes_every_worker_and_node_with_it_and_the_rerun_resumes(tmp_path):
    camp = _start_and_kill(tmp_path / "c", 2, "attacker")
    camp.finish()
    pids = [p for worker in camp.pids.values() for p in worker.values()]
    deadline = time.monotonic() + 30
    while any(map(_alive, pids)) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not [p for p in pids if _alive(p)], camp.pids       # no orphan graph left running
    again = CampaignProcess(tmp_path / "c", *ARGS, "--workers", "2")
    assert again.finish() == 0, again.stderr[-5:]
    check_campaign(tmp_path / "c", CFG)


# Ctrl-C must land mid-campaign: the expert's episodes take about 1.5 s, so five attacks
# left a 6 s window, which a test process starved by a loaded machine once missed (the
# campaign had completed and exited 0). Twelve leave about 17 s idle.
CTRL_C_BUDGET = 12


def test_ctrl_c_mid_campaign_is_one_line_stops_every_node_and_the_rerun_resumes(tmp_path):
    args = [*ARGS[:-4], "--budget", str(CTRL_C_BUDGET), *ARGS[-2:]]
    camp = CampaignProcess(tmp_path / "c", *args, "--workers", "1")
    camp.until(lambda: len(camp.pids) == 1, 240, "the worker up")
    camp.until(lambda: len(camp.rows()) >= 1, 240, "a stored attack")
    os.kill(camp.proc.pid, signal.SIGINT)                  # what Ctrl-C sends the attacker
    code = camp.finish()
    assert len(camp.rows()) < CTRL_C_BUDGET, \
        f"the campaign completed before Ctrl-C reached it (exit {code}): {camp.stderr[-4:]}"
    assert code == 130
    assert camp.stderr[-1] == "run_graph.py: interrupted; every node stopped", camp.stderr[-3:]
    assert not any("Traceback" in x for x in camp.stderr)
    pids = [p for worker in camp.pids.values() for p in worker.values()]
    assert not [p for p in pids if _alive(p)], camp.pids
    again = CampaignProcess(tmp_path / "c", *args, "--workers", "1")
    assert again.finish() == 0, again.stderr[-5:]
    check_campaign(tmp_path / "c", replace(CFG, budget=CTRL_C_BUDGET))
