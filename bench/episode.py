"""Frame time of one episode: render, physics, metrics and ROS transport, in-process vs graph.

Runs the same expert episodes (deterministic, so both loops do exactly the same frames) in
the core library alone, then through the real multi-process graph, in the same run.
Usage: python bench/episode.py [--episodes N] [--driver expert]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from adverse_ros.drivers.registry import make_driver  # noqa: E402
from adverse_ros.episode import run_episode  # noqa: E402
from adverse_ros.world.simulator import World  # noqa: E402

CASES = [("town_a", "right_turn"), ("town_a", "intersection_left"), ("town_b", "straight")]


def in_process(driver_spec: str, repeats: int) -> dict:
    world, driver = World(), make_driver(driver_spec)
    run_episode(world, driver, *CASES[0])                  # warm-up: town build, caches
    world.timings.clear()
    frames, t0 = 0, time.perf_counter()
    for _ in range(repeats):
        for town, sc in CASES:
            r = run_episode(world, _Timed(driver), town, sc)
            frames += r.summary["frames"]
    wall = time.perf_counter() - t0
    world.close()
    return {"frames": frames, "wall_s": wall, **{k: v for k, v in world.timings.items()},
            "driver": _Timed.grand}


class _Timed:
    """Wraps a driver and sums the time spent in act() over all episodes."""
    grand = 0.0

    def __init__(self, inner):
        self.inner, self.name = inner, inner.name
        self.uses_ground_truth = getattr(inner, "uses_ground_truth", False)

    def reset(self):
        self.inner.reset()

    def act(self, obs):
        t = time.perf_counter()
        c = self.inner.act(obs)
        dt = time.perf_counter() - t
        _Timed.grand += dt
        return c


def through_graph(driver_spec: str, repeats: int) -> dict:
    import rclpy
    from rosio.episode_client import EpisodeClient
    from cli.launcher import Graph

    with Graph() as graph:
        graph.start("world_node", driver_name=driver_spec)
        graph.start("driver_node", driver=driver_spec, use_sim_time=True)
        rclpy.init()
        node = rclpy.create_node("bench")
        try:
            client = EpisodeClient(node, graph.check)
            client.wait_ready()
            client.run(CASES[0][1], CASES[0][0], "clear_noon", 0)      # warm-up
            frames, wall = 0, 0.0
            for _ in range(repeats):
                for town, sc in CASES:
                    s = client.run(sc, town, "clear_noon", 0)
                    frames += s["frames"]
                    wall += s["wall_s"]       # measured inside the world: reset to summary
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    return {"frames": frames, "wall_s": wall}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--driver", default="expert")
    a = ap.parse_args()
    ip = in_process(a.driver, a.repeats)
    gr = through_graph(a.driver, a.repeats)
    n = ip["frames"]
    ms = lambda s: 1000.0 * s / n  # noqa: E731
    other = ip["wall_s"] - ip["render"] - ip["physics"] - ip["metrics"] - ip["driver"]
    frame_ip, frame_gr = ms(ip["wall_s"]), 1000.0 * gr["wall_s"] / gr["frames"]
    print(f"episodes: {len(CASES) * a.repeats} x ({', '.join(f'{t}/{s}' for t, s in CASES)}), "
          f"driver {a.driver}, {n} frames")
    print(f"{'stage':<28}{'ms/frame':>10}")
    for name, v in (("render (TinyRenderer)", ip["render"]), ("physics (bicycle+collision)", ip["physics"]),
                    ("metrics (infractions, view)", ip["metrics"]), (f"driver act ({a.driver})", ip["driver"]),
                    ("other (python loop)", other)):
        print(f"{name:<28}{ms(v):>10.2f}")
    print(f"{'in-process frame':<28}{frame_ip:>10.2f}")
    print(f"{'graph frame (lockstep DDS)':<28}{frame_gr:>10.2f}")
    print(f"{'ROS transport + conversion':<28}{frame_gr - frame_ip:>10.2f}   (graph - in-process)")
    print(f"graph / in-process ratio: {frame_gr / frame_ip:.2f}x")
    print(f"episodes per second: in-process {len(CASES) * a.repeats / ip['wall_s']:.2f}, "
          f"graph {len(CASES) * a.repeats / gr['wall_s']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
