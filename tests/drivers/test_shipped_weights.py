"""The shipped weights: present, small enough to commit, loadable without pickle."""
from pathlib import Path

import numpy as np
import pytest
import torch

from adverse_ros.contract import LANE_FOLLOW, LEFT, Observation
from adverse_ros.drivers.learned import CILDriver, PilotNetDriver
from adverse_ros.drivers.models import load_weights
from adverse_ros.drivers.registry import WEIGHTS as DRIVER_WEIGHTS

WEIGHTS = Path(__file__).resolve().parents[2] / "weights"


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
    d = PilotNetDriver(num_threads=1)
    c = d.act(Observation(np.zeros((88, 200, 3), np.uint8), 5.0, LEFT))
    assert np.isfinite([c.steer, c.throttle, c.brake]).all()
