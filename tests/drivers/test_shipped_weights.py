"""The shipped weights: present, small enough to commit, loadable without pickle."""
from pathlib import Path

import numpy as np
import pytest
import torch

from adverse_ros.contract import LANE_FOLLOW, LEFT, RIGHT, Observation
from adverse_ros.drivers.learned import CILDriver, PilotNetDriver
from adverse_ros.drivers.models import load_weights
from adverse_ros.drivers.registry import WEIGHTS as DRIVER_WEIGHTS
from adverse_ros.recording.redrive import recorded_frames

WEIGHTS = Path(__file__).resolve().parents[2] / "weights"
SAMPLE = Path(__file__).resolve().parents[2] / "bags" / "sample_baseline.mcap"


SHIPPED = {name: w for name, w in DRIVER_WEIGHTS.items() if w[0] != "rl"}   # rl: tests/learning


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_weights_are_shipped_small_and_load_weights_only(name):
    arch, file = SHIPPED[name]
    path = WEIGHTS / file
    assert path.is_file(), "run `make train`"
    assert path.stat().st_size <= 25 * 2 ** 20
    blob = torch.load(path, map_location="cpu", weights_only=True)
    assert blob["arch"] == arch
    model, meta = load_weights(arch, path)
    assert meta["frames_per_command"]
    assert not {"town_b", "town02"} & set(meta["towns"])     # the test towns never train


def test_cil_reacts_to_the_route_command():
    d = CILDriver(num_threads=1)
    img = np.full((88, 200, 3), 90, np.uint8)
    follow = d.act(Observation(img, 5.0, LANE_FOLLOW))
    left = d.act(Observation(img, 5.0, LEFT))
    assert -1.0 <= follow.steer <= 1.0 and -1.0 <= left.steer <= 1.0
    assert left.steer != follow.steer                # a different branch answered


def test_pilotnet_drives_from_the_image_alone():
    # The sample baseline's camera frames (a right turn through a junction): PilotNet's steer
    # follows the steer recorded on them, and neither speed nor route command changes it.
    d = PilotNetDriver(num_threads=1)
    frames = [f for f in recorded_frames(SAMPLE) if f.steer is not None]
    recorded = np.array([f.steer for f in frames])
    steer = np.array([d.act(Observation(f.image, f.speed_mps, f.command)).steer for f in frames])
    assert np.isfinite(steer).all()
    assert np.corrcoef(recorded, steer)[0, 1] > 0.9              # the image turns it
    turning = recorded > 0.4
    assert turning.sum() >= 10 and (steer[turning] > 0.3).all()  # right, where the road bends
    assert (np.abs(steer[recorded < 0.05]) < 0.2).all()          # straight on, where it does not
    for f, s in zip(frames[::10], steer[::10]):                   # and the image alone
        for speed, command in ((0.0, LEFT), (12.0, RIGHT), (f.speed_mps, LANE_FOLLOW)):
            c = d.act(Observation(f.image, speed, command))
            assert c.steer == s, (f.stamp_ns, speed, command)
