"""Expert demonstrations with Codevilla-style noise injection, written to shards.

The expert drives every route of the training towns (town_a by default; the six scenarios
plus extra junction movements and curves) in every weather, from jittered starts. In most episodes temporally correlated
perturbations (steering pulses, throttle cuts) alter what the car executes, while the label
recorded is the expert's own, corrective action: the network learns to recover. The test towns (town_b, town02) are never used.
"""
from __future__ import annotations

import argparse
import sys
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Iterator

import numpy as np
from tqdm import tqdm

from ..contract import COMMAND_NAMES, Control
from ..drivers.expert import ExpertDriver
from ..closed_loop import run_episode
from ..errors import AdverseError
from ..world.towns import load_town
from ..world.weather import WEATHERS
from .dataset import write_shard

TRAIN_TOWN = "town_a"


@dataclass(frozen=True)
class Job:
    route: str
    weather: str
    variant: int
    episode: int            # global episode id
    town: str = TRAIN_TOWN


class DrivingNoise:
    """Perturbations of what the car executes; the recorded label stays the expert's own.

    Steering: triangular pulses of random sign, length and height (Codevilla et al. 2018).
    Speed: short throttle cuts with some brake, so the demonstrations also show the expert
    pulling away again from slow states, in turns too (without them a network never sees a
    slow car mid-turn and learns to crawl through it).
    """

    def __init__(self, rng: np.random.Generator, rate: float = 0.08, max_amp: float = 0.35,
                 slow_rate: float = 0.03):
        self.rng, self.rate, self.max_amp, self.slow_rate = rng, rate, max_amp, slow_rate
        self._pulse: np.ndarray = np.zeros(0)
        self._slow, self._brake = 0, 0.0

    def __call__(self, k: int, control: Control) -> Control:
        if not len(self._pulse) and self.rng.random() < self.rate:
            n = int(self.rng.integers(5, 16))
            amp = self.rng.uniform(0.1, self.max_amp) * self.rng.choice([-1.0, 1.0])
            self._pulse = amp * (1 - np.abs(np.linspace(-1, 1, n)))
        if not self._slow and self.rng.random() < self.slow_rate:
            self._slow, self._brake = int(self.rng.integers(5, 16)), self.rng.uniform(0.1, 0.5)
        if len(self._pulse):
            delta, self._pulse = self._pulse[0], self._pulse[1:]
            control = replace(control, steer=float(np.clip(control.steer + delta, -1, 1)))
        if self._slow:
            self._slow -= 1
            control = replace(control, throttle=0.0, brake=self._brake)
        return control


def jobs(variants: int, towns: tuple[str, ...] = (TRAIN_TOWN,)) -> list[Job]:
    """Every town x route x weather x variant; junction routes get twice the variants, since
    turn commands are only a short part of each episode. Episode ids run town after town, so
    adding a town keeps the ids (and shards) of the ones before."""
    out = []
    for town_name in towns:
        town = load_town(town_name)
        routes = {**town.scenarios, **town.training_routes}
        for name in sorted(routes):
            n = variants * (2 if routes[name].commands else 1)
            for weather in WEATHERS:
                for v in range(n):
                    out.append(Job(name, weather, v, len(out), town_name))
    return out


def _collect(job: Job) -> dict:
    from ..world.simulator import World  # one world per worker process
    world = _collect.world = getattr(_collect, "world", None) or World()
    rng = np.random.default_rng([job.episode, 7])
    offset = (0.0, 0.0) if job.variant == 0 else (rng.uniform(-0.9, 0.9), rng.uniform(-0.12, 0.12))
    noise = DrivingNoise(rng) if job.variant % 3 != 0 else None
    r = run_episode(world, ExpertDriver(), job.town, job.route, job.weather, seed=job.episode,
                    start_offset=offset, route_name=job.route, perturb=noise)
    frames = r.frames[:len(r.controls)]      # the terminal frame has no answer
    return {
        "images": np.stack([f.image for f in frames]),
        "speed_mps": np.array([f.state.speed_mps for f in frames]),
        "command": np.array([f.command for f in frames]),
        "steer": np.array([c.steer for c in r.controls]),
        "throttle": np.array([c.throttle for c in r.controls]),
        "brake": np.array([c.brake for c in r.controls]),
        "episode": np.full(len(frames), job.episode),
        "town": np.full(len(frames), job.town), "weather": np.full(len(frames), job.weather),
        "scenario": np.full(len(frames), job.route),
        "infraction_class": r.summary["infraction_class"],
    }


def record_shards(out_dir: str | Path, variants: int, workers: int, record: Callable[[Job], dict],
                  desc: str, towns: tuple[str, ...] = (TRAIN_TOWN,)) -> Iterator[dict]:
    """Run ``record`` (a job -> its shard's arrays, in a worker process) for every job not yet
    in out_dir/episode_XXXX.npz, write each shard as it comes, and yield its arrays. Skipping
    the shards already there makes an interrupted collection resume."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    todo = [j for j in jobs(variants, towns) if not (out_dir / f"episode_{j.episode:04d}.npz").exists()]
    frames = 0
    with ProcessPoolExecutor(workers) as pool, tqdm(total=len(todo), unit="ep", desc=desc) as bar:
        for job, data in zip(todo, pool.map(record, todo)):
            data.pop("infraction_class")
            write_shard(out_dir / f"episode_{job.episode:04d}.npz", compress=False, **data)
            frames += len(data["images"])
            bar.update()
            bar.set_postfix(frames=frames)
            yield data


def collect(out_dir: str | Path, variants: int = 6, workers: int = 2,
            towns: tuple[str, ...] = (TRAIN_TOWN,)) -> Counter:
    """Collect every job into out_dir/episode_XXXX.npz (record_shards). Returns frames per
    command."""
    per_command: Counter = Counter()
    for data in record_shards(out_dir, variants, workers, _collect, "demos", towns):
        per_command.update(COMMAND_NAMES[int(c)] for c in data["command"])
    return per_command


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m adverse_ros.learning.demonstrations",
                                 description="Record expert demonstrations in the training towns.")
    ap.add_argument("--out", default="data/demos")
    ap.add_argument("--variants", type=int, default=6, help="episodes per route and weather")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--towns", default=TRAIN_TOWN,
                    help=f"comma-separated training towns (default {TRAIN_TOWN}); never the "
                         f"test towns")
    a = ap.parse_args(argv)
    try:
        towns = tuple(t for t in a.towns.split(",") if t)
        for t in towns:
            load_town(t)                  # an unknown town fails here, in one line
        counts = collect(a.out, a.variants, a.workers, towns)
    except AdverseError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print("frames collected per command:", dict(counts) or "(all shards already present)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
