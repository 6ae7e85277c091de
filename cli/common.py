"""What the subcommands share: argument checks that fail with one line, the episode
arguments, starting the graph's nodes, and a ROS session for the mission in this process."""
from __future__ import annotations

import argparse
import contextlib
import math
import sys
from pathlib import Path

from adverse_ros.drivers.registry import EXTERNAL, check_spec, describe
from adverse_ros.errors import AdverseError
from adverse_ros.world.scenarios import SCENARIOS
from adverse_ros.world.towns import TOWNS, load_town
from adverse_ros.world.weather import WEATHERS


class UsageError(Exception):
    """A bad command line: printed as one line, exit status 2."""


class Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(message)


def choice(kind: str, valid):
    def check(value: str) -> str:
        if value not in valid:
            raise UsageError(f"unknown {kind} {value!r}; valid {kind}s: {', '.join(valid)}")
        return value
    return check


def driver_spec(allow_external: bool = True):
    def check(value: str) -> str:
        try:
            check_spec(value)
        except AdverseError as exc:
            raise UsageError(str(exc)) from None
        if value == EXTERNAL and not allow_external:
            raise UsageError("this command runs the driver in-process: the external driver "
                             "is a separate node")
        return value
    return check


def number(kind: str, minimum: float = 0.0, strict: bool = True):
    """A finite float > minimum (>= when not strict)."""
    def check(value: str) -> float:
        try:
            x = float(value)
        except ValueError:
            x = math.nan
        ok = math.isfinite(x) and (x > minimum if strict else x >= minimum)
        if not ok:
            raise argparse.ArgumentTypeError(
                f"{kind} must be a number {'>' if strict else '>='} {minimum:g}, got {value!r}")
        return x
    return check


def positive_int(kind: str):
    def check(value: str) -> int:
        if not value.isdigit() or int(value) < 1:
            raise argparse.ArgumentTypeError(f"{kind} must be an integer >= 1, got {value!r}")
        return int(value)
    return check


def grid_levels(value: str) -> int | tuple[int, ...]:
    """--grid-resolution: levels for every parameter (5), or one per parameter (11x34)."""
    parts = value.lower().split("x")
    if not all(p.isdigit() and int(p) >= 1 for p in parts):
        raise argparse.ArgumentTypeError(
            f"grid resolution must be an integer >= 1 or one per parameter as 11x34, got {value!r}")
    return int(parts[0]) if len(parts) == 1 else tuple(int(p) for p in parts)


def town_arg(value: str) -> str:
    """A packaged town's name, or a town file (PATH.json, made absolute for the nodes)."""
    if not value.endswith((".json", ".xodr")):
        return choice("town", TOWNS)(value)
    path = str(Path(value).resolve())
    try:
        load_town(path)                 # a bad file fails here, in one line
    except AdverseError as exc:
        raise UsageError(str(exc)) from None
    return path


def place_args(p, scenarios=SCENARIOS) -> None:
    """--scenario --town (a name or PATH.json) --weather."""
    p.add_argument("--scenario", type=choice("scenario", scenarios), default="right_turn")
    p.add_argument("--town", type=town_arg, default="town_a",
                   help=f"{', '.join(TOWNS)}, a town file PATH.json or an OpenDRIVE map PATH.xodr (docs/architecture.md#towns-as-data)")
    p.add_argument("--weather", type=choice("weather", tuple(WEATHERS)), default="clear_noon")


def graph_args(p, driver_required: bool = False) -> None:
    """--driver --driver-timeout --verbose: what starting a graph needs."""
    p.add_argument("--driver", type=driver_spec(), required=driver_required,
                   default=None if driver_required else "cil", help=describe())
    p.add_argument("--driver-timeout", type=number("driver timeout"), default=10.0,
                   help="[s] wall-clock wait for each control")
    p.add_argument("--verbose", action="store_true", help="stream every node's log")


def params_file(value: str) -> str:
    """A ROS 2 parameter YAML (``node: {ros__parameters: {...}}``), made absolute for the nodes."""
    import yaml

    path = Path(value).resolve()
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise UsageError(f"--params-file {value}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise UsageError(f"--params-file {value}: not YAML ({' '.join(str(exc).split())})") \
            from None
    if not isinstance(doc, dict) or not all(isinstance(v, dict) and "ros__parameters" in v
                                            for v in doc.values()):
        raise UsageError(f"--params-file {value}: expected NODE: {{ros__parameters: {{...}}}} "
                         f"entries (NODE: world, driver, pattern_injector or /**)")
    return str(path)


def params_file_arg(p) -> None:
    """--params-file YAML: ROS 2 parameters for every node the graph starts."""
    p.add_argument("--params-file", type=params_file, default=None, metavar="YAML",
                   help="ROS 2 parameter file passed to every node (--ros-args --params-file); "
                        "parameters the command line sets win over it")


def episode_args(p, scenarios=SCENARIOS) -> None:
    """Where and with whom an episode runs."""
    place_args(p, scenarios)
    graph_args(p)
    p.add_argument("--seed", type=int, default=0)


def start_graph(graph, town: str, driver: str, timeout_s: float, injector: bool = False,
                world_params: dict | None = None, driver_params: dict | None = None) -> None:
    """world, the driver (unless external) and, for attacks, the pattern injector.
    world_params / driver_params: extra node parameters (e.g. the benches' hop_log)."""
    graph.start("world_node", town=town, driver_timeout_s=float(timeout_s), driver_name=driver,
                **(world_params or {}))
    if driver != EXTERNAL:
        graph.start("driver_node", driver=driver, **(driver_params or {}))
    else:
        print(f"waiting for an external driver on ROS_DOMAIN_ID={graph.domain}", file=sys.stderr)
    if injector:
        graph.start("pattern_injector_node")


@contextlib.contextmanager
def ros_session(graph, factory):
    """rclpy in this process, on ``graph``'s domain, for one mission node (``factory()``),
    always shut down. Ctrl-C stays a KeyboardInterrupt (no rclpy signal handler)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    graph.init_ros(signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = factory()
        yield node
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


FOXGLOVE_PORT = 8765


def port_number(value: str) -> int:
    if not value.isdigit() or not 1 <= int(value) <= 65535:
        raise argparse.ArgumentTypeError(f"port must be an integer in [1, 65535], got {value!r}")
    return int(value)


def foxglove_arg(p) -> None:
    """--foxglove [PORT]: a bridge node serving the graph's topics to Foxglove."""
    p.add_argument("--foxglove", nargs="?", type=port_number, const=FOXGLOVE_PORT, default=None,
                   metavar="PORT", help=f"serve the graph's topics live to Foxglove over its "
                   f"WebSocket protocol (default port {FOXGLOVE_PORT})")


def start_foxglove(graph, port: int | None) -> None:
    """Start the Foxglove bridge node in ``graph`` when a port was asked for."""
    if port is not None:
        graph.start("foxglove_bridge_node", port=port)
        print(f"Foxglove: open connection ws://127.0.0.1:{port}", file=sys.stderr)


def region_args(p, allow_any: bool = False) -> None:
    """--region and --patch-m: where on the road the pattern lies, and how big."""
    from adverse_ros.world.regions import ANY, PATCH_RANGE_M, REGIONS_BY_KIND

    names = sorted({n for kind in REGIONS_BY_KIND.values() for n in kind})
    valid = (*names, ANY) if allow_any else tuple(names)
    extra = f"; '{ANY}' searches over the scenario's regions" if allow_any else ""
    p.add_argument("--region", type=choice("region", valid), default=None,
                   help=f"attack region ({', '.join(names)}; default: the scenario's own, see "
                        f"adverse_ros/world/regions.py){extra}")
    p.add_argument("--patch-m", type=number("patch size", PATCH_RANGE_M[0], strict=False),
                   default=None, help=f"[m] side of the square patch "
                   f"({PATCH_RANGE_M[0]:g}-{PATCH_RANGE_M[1]:g}; default one road wide, 2 x the "
                   "town's lane width: 7 m in town_a, 8 m in town01; the canvas stays "
                   "200x200 px)")

