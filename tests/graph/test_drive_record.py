"""``drive --pattern FILE --region R --record BAG``: the pattern is painted before the
drive, and the drive is one complete bag that names what was driven and painted."""
from __future__ import annotations

import json

from adverse_ros import contract as ct
from adverse_ros.recording.bags import read_episode
from adverse_ros.patterns.families import load_pattern
from conftest import REPO, run_graph

PATTERN = REPO / "patterns" / "single_line.json"


def test_drive_paints_a_pattern_file_and_records_one_bag(tmp_path):
    bag = tmp_path / "drive.mcap"
    r = run_graph("drive", "--scenario", "straight", "--driver", "expert", "--json",
                  "--pattern", str(PATTERN),
                  "--region", "early", "--record", str(bag), timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads(r.stdout.strip().splitlines()[-1])
    ep = read_episode(bag)
    assert ep.counts[ct.IMAGE] == s["frames"]                # every frame, as campaigns' bags
    assert ep.counts[ct.PATTERN] >= 1 and ep.counts[ct.CANVAS] >= 1
    assert json.loads(ep.metadata["pattern"]) == load_pattern(PATTERN).to_dict()
    assert (ep.metadata["role"], ep.metadata["region"], ep.metadata["driver"]) == \
        ("drive", "early", "expert")
    again = run_graph("drive", "--record", str(bag), timeout=60)   # never overwrites
    assert again.returncode == 2 and "exists" in again.stderr


def test_region_without_a_pattern_is_a_usage_error():
    r = run_graph("drive", "--region", "early", timeout=60)
    assert r.returncode == 2 and r.stderr.strip() == \
        "run_graph.py: error: --region places a --pattern; give one"
