"""bench/il_vs_rl.py: campaigns on disk take precedence over the logged counts seed by seed,
and the RL - IL verdict is decided over seeds."""
import csv
import importlib
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "bench"))
il_vs_rl = importlib.import_module("il_vs_rl")


def _row(driver, scenario, seed, k, section="table3", town="carla_town01", n=100):
    return {"section": section, "town": town, "driver": driver, "scenario": scenario,
            "seed": seed, "n": n, "k": k, "source": "test"}


def _counts(path: Path, rows) -> Path:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, il_vs_rl.FIELDS)
        w.writeheader()
        w.writerows(rows)
    return path


def test_runs_shadow_logged_counts_per_campaign(tmp_path, monkeypatch):
    logged = [_row("cil_carla", "right_turn", s, 40) for s in (1, 2, 3)] + \
             [_row("cil_carla", "left_turn", s, 7) for s in (1, 2, 3)] + \
             [_row("someone_else", "left_turn", 1, 99)]
    counts = _counts(tmp_path / "campaigns.csv", logged)
    fresh = [_row("cil_carla", "right_turn", s, 41) for s in (1, 2)]
    monkeypatch.setattr(il_vs_rl, "from_runs", lambda runs, drivers: list(fresh))
    rows = il_vs_rl.merged(tmp_path, counts, ("cil_carla", "rl_lanes"))
    right = sorted(r["k"] for r in rows if r["scenario"] == "right_turn")
    left = sorted(r["k"] for r in rows if r["scenario"] == "left_turn")
    assert right == [40, 41, 41]              # the runs' seeds 1-2, the log's seed 3
    assert left == [7, 7, 7]                  # campaigns the runs lack come from the log
    assert all(r["driver"] != "someone_else" for r in rows)


def test_verdict_over_seeds(tmp_path):
    strong = [_row("rl_lanes", "right_turn", s, 50) for s in (1, 2, 3)] + \
             [_row("cil_carla", "right_turn", s, 0) for s in (1, 2, 3)]
    lines = il_vs_rl.tables(strong, "cil_carla", "rl_lanes")
    assert any("right_turn" in ln and "confirmed" in ln for ln in lines), lines
    # ten successes, all in one seed: a verdict needs successes in 3 runs
    one_seed = [_row("rl_lanes", "right_turn", 1, 30), _row("rl_lanes", "right_turn", 2, 0),
                _row("rl_lanes", "right_turn", 3, 0)] + \
               [_row("cil_carla", "right_turn", s, 0) for s in (1, 2, 3)]
    lines = il_vs_rl.tables(one_seed, "cil_carla", "rl_lanes")
    assert any("right_turn" in ln and "inconclusive" in ln for ln in lines), lines


def test_saved_counts_read_back(tmp_path):
    rows = [_row("rl_lanes", "straight", 2, 3), _row("cil_carla", "straight", "", 0,
                                                     section="fig4", n=374)]
    path = il_vs_rl.save(rows, tmp_path / "out")
    back = il_vs_rl.read_counts(path)
    assert [(r["section"], r["driver"], r["n"], r["k"]) for r in back] == \
        [("table3", "rl_lanes", 100, 3), ("fig4", "cil_carla", 374, 0)]


def test_saved_transfers_read_back_with_their_classes(tmp_path):
    rows = [{"from": "rl_lanes", "to": "cil_carla", "source": "runs/x", "town": "t",
             "scenario": "right_turn", "region": "curve", "source_success": True,
             "success": False},
            {"from": "cil_carla", "to": "rl_lanes", "source": "runs/y", "town": "t",
             "scenario": "right_turn", "region": "curve", "source_success": True,
             "success": True},
            {"from": "cil", "to": "rl", "source": "runs/z", "town": "t",
             "scenario": "right_turn", "region": "curve", "source_success": True,
             "success": True}]
    path = il_vs_rl.save(rows, tmp_path, "transfer.csv", il_vs_rl.TRANSFER_FIELDS)
    back = il_vs_rl.read_transfers(path, "cil_carla", "rl_lanes")
    assert [(r["from"], r["success"]) for r in back] == [("rl_lanes", False), ("cil_carla", True)]
