"""Before/after of the lockstep: another checkout's graph against this one's, interleaved
episode by episode with the in-process loop, so all three see the same machine load.

    git archive f76f712 | tar -x -C /tmp/before     # the lockstep before the lean rework
    python bench/lockstep_ab.py --baseline /tmp/before [--driver cil] [--repeats 3]

The baseline's world and driver nodes run from its own folder (its code, this venv), started
the way its CLI started them (the driver with use_sim_time, as before); this checkout's graph
starts through cli.common.start_graph. The same plan as bench/episode.py: per town one
untimed warm-up, then the timed episodes, whose order among the three rotates per episode.
Frame time is each world's own clock (reset to summary); CPU time is summed over processes.
"""
from __future__ import annotations

import argparse
import contextlib
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.episode import CASES, InProcess, cpu_delta, cpu_s, plan, total  # noqa: E402


@contextlib.contextmanager
def mission(graph, name: str):
    """A mission node in this process on ``graph``'s domain; yields run(town, sc, weather)."""
    import rclpy
    from rclpy.context import Context
    from rosio.episode_client import EpisodeClient

    context = Context()
    graph.init_ros(context=context)
    node = rclpy.create_node(name, context=context)
    try:
        client = EpisodeClient(node, graph.check)
        client.wait_ready(timeout_s=90.0)

        def run(town: str, scenario: str, weather: str) -> dict:
            t, cpu0 = time.perf_counter(), cpu_s(graph)
            s = client.run(scenario, town, weather, 0)
            cpu = cpu_delta(cpu0, cpu_s(graph))
            return {"frames": s["frames"], "wall_s": s["wall_s"], "sha": s["trajectory_sha256"],
                    "round_trip_s": time.perf_counter() - t, "cpu_s": sum(cpu.values()),
                    **{f"cpu_{k}": v for k, v in cpu.items()}}
        yield run
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def start_baseline(graph, folder: Path, driver: str) -> None:
    """The baseline's world and driver as processes of ``graph``, from ``folder``."""
    env = {**graph.env, "PYTHONPATH": str(folder)}
    for module, params in (("world_node", {"town": CASES[0][0], "driver_timeout_s": 30.0,
                                           "driver_name": driver}),
                           ("driver_node", {"driver": driver, "use_sim_time": "true"})):
        args = [sys.executable, "-m", f"nodes.{module}", "--ros-args"]
        for k, v in params.items():
            args += ["-p", f"{k}:={v}"]
        name = module.removesuffix("_node")
        with open(graph.log_dir / f"{name}.log", "w") as log:
            proc = subprocess.Popen(args, cwd=folder, env=env, stdout=log,
                                    stderr=subprocess.STDOUT, start_new_session=True)
        graph.procs.append((name, proc))


def summary(label: str, rows: list[dict], ip: list[dict]) -> list[str]:
    n = total(rows, "frames")
    frame = 1000 * total(rows, "wall_s") / n
    frame_ip = 1000 * total(ip, "wall_s") / total(ip, "frames")
    ratios = [(g["wall_s"] / g["frames"]) / (i["wall_s"] / i["frames"]) for i, g in zip(ip, rows)]
    parts = ", ".join(f"{k.removeprefix('cpu_')} {1000 * total(rows, k) / n:.2f}"
                      for k in rows[0] if k.startswith("cpu_") and k != "cpu_s")
    over = (total(rows, "round_trip_s") - total(rows, "wall_s")) / len(rows)
    return [f"{label:<10}{frame:>9.2f}{frame / frame_ip:>8.2f}x{statistics.median(ratios):>8.2f}x"
            f"{1000 * total(rows, 'cpu_s') / n:>9.2f}{over:>10.3f}   ({parts})"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--baseline", type=Path, required=True, help="folder of the other checkout")
    ap.add_argument("--driver", default="expert", choices=("expert", "cil"))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--weather", default="clear_noon")
    a = ap.parse_args()
    from cli.common import start_graph
    from cli.launcher import Graph

    load0 = os.getloadavg()[0]
    rows = {"in-process": [], "before": [], "after": []}
    schedule = list(plan(a.repeats))
    with Graph() as before_graph, Graph() as after_graph:
        start_baseline(before_graph, a.baseline.resolve(), a.driver)
        start_graph(after_graph, CASES[0][0], a.driver, 30.0)
        with mission(before_graph, "ab_before") as before, mission(after_graph, "ab_after") as after:
            local = InProcess(a.driver)
            for k, (town, sc, timed) in enumerate(schedule):
                runners = [("in-process", local.run), ("before", before), ("after", after)]
                runners = runners[k % 3:] + runners[:k % 3]       # rotate the order
                for name, run in runners:
                    r = run(town, sc, a.weather)
                    if timed:
                        rows[name].append(r)
            local.world.close()
    ip = rows["in-process"]
    same = sum(b["sha"] == c["sha"] for b, c in zip(rows["before"], rows["after"]))
    print(f"{len(ip)} timed episodes ({', '.join(f'{t}/{s}' for t, s in CASES)} x {a.repeats}), "
          f"driver {a.driver}, {a.weather}; before = {a.baseline}, after = this checkout; "
          f"{same}/{len(ip)} trajectories bit-identical before and after")
    print(f"in-process frame {1000 * total(ip, 'wall_s') / total(ip, 'frames'):.2f} ms, "
          f"CPU {1000 * total(ip, 'cpu_s') / total(ip, 'frames'):.2f} ms")
    print(f"{'graph':<10}{'ms/frame':>9}{'ratio':>9}{'median':>9}{'CPU ms':>9}{'ovh s/ep':>10}"
          f"   (CPU ms/frame by process)")
    for name in ("before", "after"):
        for line in summary(name, rows[name], ip):
            print(line)
    print("ratio: graph / in-process over all frames; median: of the per-episode ratios; "
          "ovh: action round trip beyond the world's clock")
    print(f"load average (1 min) at start {load0:.2f}, at end {os.getloadavg()[0]:.2f} "
          f"on {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":
    sys.exit(main())
