"""Frame time of the same episodes in-process and through the real graph, and where a graph
frame goes, hop by hop.

Both sides run the same plan: per town, one untimed warm-up episode (town build, texture
cache, driver warm-up, DDS discovery), then the timed episodes, with the same driver, seeds
and scenarios, so both do exactly the same frames (their trajectory hashes are compared).
Each side's frame time is the world's own episode clock (reset to summary), so the two
timers time the same work; weather effects are timed apart from render. A second graph,
whose world and driver log a monotonic stamp at every hop (a node parameter, off by
default), runs the same episodes, interleaved too: the per-hop table, and what the log
costs. CPU time per frame (all processes) is printed beside wall time: on a loaded machine
it is the less noisy of the two.

Usage: python bench/episode.py [--driver expert|cil] [--repeats 2] [--weather clear_noon]
"""
from __future__ import annotations

import argparse
import contextlib
import os
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from adverse_ros.contract import is_new_episode  # noqa: E402
from adverse_ros.drivers.registry import make_driver  # noqa: E402
from adverse_ros.closed_loop import run_episode  # noqa: E402
from adverse_ros.world.simulator import World  # noqa: E402

CASES = [("town_a", "right_turn"), ("town_a", "intersection_left"), ("town_b", "straight")]
STAGES = ("render", "weather", "physics", "metrics")
# (label, from event, to event) per frame; "next" is the publish of the following frame and
# "step" is when the world starts the step: "woke" where a hand-off exists, else "control".
HOPS = [("world publishes clock, odometry, command", "publish", "image_out"),
        ("image publish + transport -> driver callback", "image_out", "image"),
        ("driver: frame complete -> act", "image", "act"),
        ("driver act", "act", "acted"),
        ("control publish + transport -> world callback", "acted", "control"),
        ("world hand-off to the episode loop", "control", "woke"),
        ("world step (physics, render, metrics)", "step", "stepped"),
        ("step done -> next frame's publish", "stepped", "next")]


def plan(repeats: int):
    """(town, scenario, timed): per town, a warm-up episode, then the timed ones."""
    for town in dict.fromkeys(t for t, _ in CASES):
        mine = [sc for t, sc in CASES if t == town]
        yield town, mine[0], False
        for _ in range(repeats):
            for sc in mine:
                yield town, sc, True


class TimedDriver:
    """Wraps a driver and sums the time spent in act()."""

    def __init__(self, inner):
        self.inner, self.name, self.act_s = inner, inner.name, 0.0
        self.uses_ground_truth = getattr(inner, "uses_ground_truth", False)

    def reset(self):
        self.inner.reset()

    def act(self, obs):
        t = time.perf_counter()
        c = self.inner.act(obs)
        self.act_s += time.perf_counter() - t
        return c


class InProcess:
    """The core library alone: one World, the driver wrapped to time act()."""

    def __init__(self, driver_spec: str):
        self.world, self.driver = World(), TimedDriver(make_driver(driver_spec))

    def run(self, town: str, scenario: str, weather: str) -> dict:
        before, act0, cpu0 = dict(self.world.timings), self.driver.act_s, cpu_s()
        s = run_episode(self.world, self.driver, town, scenario, weather).summary
        return {"frames": s["frames"], "wall_s": s["wall_s"], "sha": s["trajectory_sha256"],
                "act": self.driver.act_s - act0, "cpu_s": cpu_delta(cpu0, cpu_s())["mission"],
                **{k: self.world.timings[k] - before.get(k, 0.0) for k in STAGES}}


@contextlib.contextmanager
def graph_runner(driver_spec: str, hop_dir: Path | None = None):
    """A graph (world + driver node) on a domain of its own and a mission node in this
    process (in a context of its own, so two graphs can be up at once); yields
    run(town, scenario, weather). With hop_dir, world and driver log per-hop stamps there."""
    import rclpy
    from rclpy.context import Context
    from cli.common import start_graph
    from cli.launcher import Graph
    from rosio.episode_client import EpisodeClient

    world, driver = {}, {}
    if hop_dir is not None:
        world["hop_log"], driver["hop_log"] = str(hop_dir / "world.hops"), str(hop_dir / "driver.hops")
    with Graph() as graph:
        start_graph(graph, CASES[0][0], driver_spec, 30.0, world_params=world,
                    driver_params=driver)
        context = Context()
        graph.init_ros(context=context)
        node = rclpy.create_node("bench_hops" if hop_dir else "bench", context=context)
        try:
            client = EpisodeClient(node, graph.check)
            client.wait_ready()

            def run(town: str, scenario: str, weather: str) -> dict:
                t, cpu0 = time.perf_counter(), cpu_s(graph)
                s = client.run(scenario, town, weather, 0)
                return {"frames": s["frames"], "wall_s": s["wall_s"],   # the world's clock
                        "round_trip_s": time.perf_counter() - t, "sha": s["trajectory_sha256"],
                        **{f"cpu_{k}": v for k, v in cpu_delta(cpu0, cpu_s(graph)).items()}}
            yield run
        finally:
            node.destroy_node()
            rclpy.try_shutdown(context=context)


def cpu_s(graph=None) -> dict[str, float]:
    """CPU seconds (user + system) of this process ("mission") and of each node process."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    out = {"mission": r.ru_utime + r.ru_stime}
    for name, proc in (graph.procs if graph is not None else []):
        fields = Path(f"/proc/{proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
        out[name] = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    return out


def cpu_delta(before: dict, after: dict) -> dict:
    return {k: after[k] - before[k] for k in after}


def total(rows: list[dict], key: str) -> float:
    return sum(r[key] for r in rows)


def hop_table(hop_dir: Path, timed: list[bool]) -> list[str]:
    """Mean, median and p90 of each hop over the frames of the timed episodes (``timed``:
    one flag per episode logged, in order)."""
    from rosio.hops import read_hops

    frames = read_hops(hop_dir / "world.hops", hop_dir / "driver.hops")
    episodes, last = [], None
    for t in sorted(frames):
        if is_new_episode(last, t):
            episodes.append([])
        episodes[-1].append(frames[t])
        last = t
    assert len(episodes) == len(timed), f"{len(episodes)} episodes in the hop log, {len(timed)} run"
    ep, period = [], []
    for frames_of, keep in zip(episodes, timed):
        if not keep:
            continue
        for f, nxt in zip(frames_of, frames_of[1:]):
            f["next"] = nxt.get("publish")
            period.append((nxt["publish"] - f["publish"]) / 1e6)
        for f in frames_of:
            f["step"] = f.get("woke", f.get("control"))
        ep += frames_of
    rows = [f"{'hop (' + str(sum(timed)) + ' episodes, ' + str(len(ep)) + ' frames)':<50}"
            f"{'mean':>8}{'median':>8}{'p90':>8}   ms"]
    means = []
    for label, a, b in HOPS:
        d = sorted((f[b] - f[a]) / 1e6 for f in ep if f.get(a) and f.get(b))
        if d:
            means.append(statistics.mean(d))
            rows.append(f"{label:<50}{means[-1]:>8.2f}{statistics.median(d):>8.2f}"
                        f"{d[int(0.9 * (len(d) - 1))]:>8.2f}")
    rows.append(f"{'sum of the hop means':<50}{sum(means):>8.2f}")
    rows.append(f"{'frame period (publish to next publish)':<50}{statistics.mean(period):>8.2f}"
                f"{statistics.median(period):>8.2f}")
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--driver", default="expert", choices=("expert", "cil"))
    ap.add_argument("--weather", default="clear_noon")
    a = ap.parse_args()
    load0 = os.getloadavg()[0]
    ip, gr, hopped = [], [], []
    hop_dir = Path(tempfile.mkdtemp(prefix="bench_hops_"))
    schedule = list(plan(a.repeats))
    with graph_runner(a.driver) as graph, graph_runner(a.driver, hop_dir) as graph_hops:
        local = InProcess(a.driver)
        for town, sc, timed in schedule:          # interleaved: the same load on all three
            runs = local.run(town, sc, a.weather), graph(town, sc, a.weather), \
                graph_hops(town, sc, a.weather)
            if timed:
                for rows, r in zip((ip, gr, hopped), runs):
                    rows.append(r)
        local.world.close()
    n, episodes = total(ip, "frames"), len(gr)
    ms = lambda s: 1000.0 * s / n  # noqa: E731
    frame_ip, frame_gr = ms(total(ip, "wall_s")), 1000.0 * total(gr, "wall_s") / total(gr, "frames")
    other = total(ip, "wall_s") - total(ip, "act") - sum(total(ip, k) for k in STAGES)
    same = sum(x["sha"] == y["sha"] for x, y in zip(ip, gr))
    ratios = [(g["wall_s"] / g["frames"]) / (i["wall_s"] / i["frames"]) for i, g in zip(ip, gr)]
    print(f"{episodes} timed episodes ({', '.join(f'{t}/{s}' for t, s in CASES)} x {a.repeats}, "
          f"in-process and graph interleaved), driver {a.driver}, {a.weather}: {n} frames "
          f"in-process, {total(gr, 'frames')} through the graph; "
          f"{same}/{episodes} trajectories bit-identical across the two")
    print(f"{'stage (in-process)':<42}{'ms/frame':>10}")
    for name, k in (("render (TinyRenderer)", "render"), ("weather effects", "weather"),
                    ("physics (bicycle + collision)", "physics"),
                    ("metrics (infractions, attack in view)", "metrics"),
                    (f"driver act ({a.driver})", "act")):
        print(f"{name:<42}{ms(total(ip, k)):>10.2f}")
    print(f"{'other (python loop)':<42}{ms(other):>10.2f}")
    print(f"{'in-process frame':<42}{frame_ip:>10.2f}")
    print(f"{'graph frame (world clock, lockstep DDS)':<42}{frame_gr:>10.2f}")
    print(f"{'graph - in-process':<42}{frame_gr - frame_ip:>10.2f}")
    print(f"graph / in-process: {frame_gr / frame_ip:.2f}x over all frames, median of the "
          f"per-episode ratios {statistics.median(ratios):.2f}x "
          f"(min {min(ratios):.2f}, max {max(ratios):.2f})")
    parts = {k.removeprefix("cpu_"): total(gr, k) for k in gr[0] if k.startswith("cpu_")}
    cpu_gr = sum(parts.values())
    print(f"CPU per frame, all processes: in-process {ms(total(ip, 'cpu_s')):.2f} ms, graph "
          f"{1000 * cpu_gr / total(gr, 'frames'):.2f} ms ({cpu_gr / total(ip, 'cpu_s'):.2f}x: "
          + ", ".join(f"{k} {1000 * v / total(gr, 'frames'):.2f}" for k, v in parts.items()) + ")")
    print(f"per-episode overhead (action round trip beyond the world's clock): "
          f"{(total(gr, 'round_trip_s') - total(gr, 'wall_s')) / episodes:.3f} s")
    print(f"episodes per second: in-process {episodes / total(ip, 'wall_s'):.2f}, "
          f"graph {episodes / total(gr, 'round_trip_s'):.2f}")
    print()
    for row in hop_table(hop_dir, [timed for *_, timed in schedule]):
        print(row)
    print(f"(the graph with the hop log on, same episodes, interleaved: "
          f"{1000 * total(hopped, 'wall_s') / total(hopped, 'frames'):.2f} ms/frame by the "
          f"world's clock, against {frame_gr:.2f} with it off)")
    print(f"load average (1 min) at start {load0:.2f}, at end {os.getloadavg()[0]:.2f} "
          f"on {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":
    sys.exit(main())
