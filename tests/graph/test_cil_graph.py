"""The trained CIL network drives the default scenario cleanly through the real graph."""
from conftest import drive_json


def test_cil_completes_right_turn_in_town_a_without_infraction():
    s = drive_json("cil", "right_turn", "town_a")
    assert s["driver"] == "cil"
    assert (s["termination"], s["infraction_class"]) == ("goal", "safe")
    assert s["max_opposite_lane"] < 0.2 and s["max_offroad"] < 0.2
