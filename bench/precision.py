"""Which numeric form each shipped network should run in: fp32 against bf16 (channels_last and
folded batch norm on both, as the drivers load them), on the camera frames of every scenario
of both towns (the expert's episodes, recorded in-process), one frame at a time.

Per network: the largest steering and throttle difference over all frames, and the time per
call of each form on one thread (median over a fixed subset of the frames, after a warm-up).
bf16 is the default only where it is faster and steers like fp32; this prints the verdict.

Usage: python bench/precision.py [--timed 60] [--towns town_a town_b]
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from adverse_ros.drivers.expert import ExpertDriver  # noqa: E402
from adverse_ros.drivers.learned import (CILDriver, PilotNetDriver,  # noqa: E402
                                         prepare_image, to_tensor)
from adverse_ros.drivers.rl import RLDriver, downsample, observation_tensors  # noqa: E402
from adverse_ros.closed_loop import run_episode  # noqa: E402
from adverse_ros.world.scenarios import SCENARIOS  # noqa: E402
from adverse_ros.world.simulator import World  # noqa: E402

STEER_TOL = 0.01        # what "steers like fp32" means: under 1 % of the steering range [-1, 1]


def frames_of(towns) -> list[tuple[np.ndarray, float, int]]:
    """(image, speed, command) of every frame the expert drives in every scenario."""
    world, out = World(), []
    try:
        for town in towns:
            for sc in SCENARIOS:
                for f in run_episode(world, ExpertDriver(), town, sc).frames:
                    out.append((f.image, f.state.speed_mps, f.command))
    finally:
        world.close()
    return out


def learned_forward(driver):
    """frame -> (steer, throttle) of a CIL / PilotNet driver, one frame a call, raw output."""
    def forward(image, speed, command):
        return driver.predict(prepare_image(image)[None], [speed], [command])[0][:2]
    return forward


def rl_forward(actor, bf16: bool):
    """The RL actor's (steer, acceleration). bf16 by autocast: its command routing is a float
    matmul that a whole-net cast would break."""
    @torch.inference_mode()
    def forward(image, speed, command):
        x = observation_tensors(downsample(image)[None], [speed], [command])
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            return actor(*x)[0].float().numpy()
    return forward


def networks():
    """name -> {precision: forward}."""
    small = RLDriver(num_threads=1).actor
    return {
        "cil": {p: learned_forward(CILDriver(num_threads=1, precision=p)) for p in ("fp32", "bf16")},
        "pilotnet": {p: learned_forward(PilotNetDriver(num_threads=1, precision=p))
                     for p in ("fp32", "bf16")},
        "bc_small": {"fp32": rl_forward(small.float(), False),
                     "bf16": rl_forward(small.float(), True)},
    }


def time_per_call(forward, frames, warmup: int = 10) -> float:
    for f in frames[:warmup]:
        forward(*f)
    times = []
    for f in frames:
        t = time.perf_counter()
        forward(*f)
        times.append(time.perf_counter() - t)
    return 1000.0 * statistics.median(times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--timed", type=int, default=60, help="frames timed per form")
    ap.add_argument("--towns", nargs="+", default=["town_a", "town_b"])
    a = ap.parse_args()
    torch.set_num_threads(1)
    frames = frames_of(a.towns)
    timed = frames[:: max(1, len(frames) // a.timed)][: a.timed]
    print(f"torch {torch.__version__}, CPU capability {torch.backends.cpu.get_cpu_capability()}, "
          f"1 thread; {len(frames)} frames of {len(SCENARIOS)} scenarios x {len(a.towns)} towns "
          f"(expert episodes); {len(timed)} frames timed per form")
    print(f"{'network':<10}{'max |d steer|':>14}{'max |d throttle|':>17}{'fp32 ms':>9}"
          f"{'bf16 ms':>9}  verdict")
    for name, forms in networks().items():
        d = np.array([np.abs(forms["bf16"](*f) - forms["fp32"](*f)) for f in frames])
        ms = {p: time_per_call(fwd, timed) for p, fwd in forms.items()}
        faster, agrees = ms["bf16"] < ms["fp32"], d[:, 0].max() < STEER_TOL
        verdict = "bf16" if faster and agrees else "fp32 (" + ", ".join(
            (["bf16 slower here"] if not faster else []) +
            ([f"steering differs by >= {STEER_TOL}"] if not agrees else [])) + ")"
        print(f"{name:<10}{d[:, 0].max():>14.4f}{d[:, 1].max():>17.4f}{ms['fp32']:>9.2f}"
              f"{ms['bf16']:>9.2f}  {verdict}", flush=True)
    print(f"load average (1 min) at end {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":
    sys.exit(main())
