"""The trained CIL network drives the default scenario cleanly through the real graph."""
import json

from conftest import run_graph


def test_cil_completes_right_turn_in_town_a_without_infraction():
    r = run_graph("drive", "--scenario", "right_turn", "--town", "town_a", "--driver", "cil",
                  "--json", timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads(r.stdout.strip().splitlines()[-1])
    assert s["driver"] == "cil"
    assert (s["termination"], s["infraction_class"]) == ("goal", "safe")
    assert s["max_opposite_lane"] < 0.2 and s["max_offroad"] < 0.2
