"""run_graph.py list: the towns, scenarios, weathers and drivers there are."""
from __future__ import annotations

from adverse_ros.drivers.registry import describe
from adverse_ros.world.scenarios import SCENARIOS
from adverse_ros.world.towns import TOWNS
from adverse_ros.world.weather import WEATHERS

NAME, HELP = "list", "towns, scenarios, weathers and drivers"


def add_arguments(p) -> None:
    pass


def run(_args) -> int:
    print("towns:     ", ", ".join(TOWNS))
    print("scenarios: ", ", ".join(SCENARIOS))
    print("weathers:  ", ", ".join(WEATHERS))
    print("drivers:   ", describe())
    return 0
