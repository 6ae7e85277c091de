"""The shipped weights of the RL pipeline's network (bc_small): small, loaded without pickle,
and a driver that answers the contract's observation with a bounded control that depends on
the route command; the rl name drives only weights that learned from reward."""
import numpy as np
import pytest
import torch

from adverse_ros.contract import LANE_FOLLOW, LEFT, RIGHT, Observation
from adverse_ros.drivers.registry import make_driver
from adverse_ros.drivers import rl
from adverse_ros.drivers.rl import (WEIGHTS_FILE, RLActor, controls_from_action, downsample,
                                    load_actor)
from adverse_ros.errors import WeightsError


def test_weights_are_shipped_small_and_load_weights_only():
    assert WEIGHTS_FILE.is_file(), "run `make train-rl`"
    assert WEIGHTS_FILE.stat().st_size <= 25 * 2 ** 20
    blob = torch.load(WEIGHTS_FILE, map_location="cpu", weights_only=True)
    assert blob["arch"] == "rl"
    actor, meta = load_actor(WEIGHTS_FILE)
    assert isinstance(actor, RLActor) and meta["stage"].startswith("behaviour cloning")
    assert sum(meta["frames_per_command"].values()) == meta["frames"] > 0


def test_registry_driver_answers_with_a_bounded_control_that_follows_the_command():
    d = make_driver("bc_small")
    assert d.name == "bc_small"
    img = np.random.default_rng(0).integers(0, 255, (88, 200, 3), dtype=np.uint8)
    img.flags.writeable = False                     # frames decoded from ROS are read-only
    controls = {c: d.act(Observation(img, 5.0, c)) for c in (LANE_FOLLOW, LEFT, RIGHT)}
    for c in controls.values():
        assert -1 <= c.steer <= 1 and 0 <= c.throttle <= 1 and 0 <= c.brake <= 1
        assert c.throttle == 0.0 or c.brake == 0.0
    assert len({c.steer for c in controls.values()}) == 3     # one branch per command


def test_downsample_is_a_2x2_box_average_and_action_mapping():
    img = np.zeros((88, 200, 3), np.uint8)
    img[0, 0], img[1, 1] = 200, 100                 # one 2x2 block: mean (200 + 100) / 4 = 75
    small = downsample(img)
    assert small.shape == (44, 100, 3) and small[0, 0, 0] == 75 and small[1:, 1:].max() == 0
    c = controls_from_action([0.3, -0.5])
    assert (c.steer, c.throttle, c.brake) == (0.3, 0.0, 0.5)
    c = controls_from_action([2.0, 0.7])
    assert (c.steer, c.throttle, c.brake) == (1.0, 0.7, 0.0)


def test_missing_or_foreign_weights_say_what_to_do(tmp_path):
    with pytest.raises(WeightsError, match="make train-rl"):
        load_actor(tmp_path / "none.pt")
    torch.save({"arch": "cil", "state_dict": {}}, tmp_path / "cil.pt")
    with pytest.raises(WeightsError, match="holds 'cil' weights, expected 'rl'"):
        load_actor(tmp_path / "cil.pt")


def test_rl_drives_only_weights_that_learned_from_reward(tmp_path, monkeypatch):
    path = tmp_path / "rl.pt"
    monkeypatch.setattr(rl, "REWARD_WEIGHTS_FILE", path)
    with pytest.raises(WeightsError, match="no policy trained from reward ships.*bc_small"):
        make_driver("rl")
    blob = torch.load(WEIGHTS_FILE, map_location="cpu", weights_only=True)
    torch.save(blob, path)                           # the cloned policy under the rl name
    with pytest.raises(WeightsError, match="learned from demonstrations only") as info:
        make_driver("rl")
    assert "\n" not in str(info.value)
    blob["meta"]["stage"] = "behaviour cloning + PPO"
    torch.save(blob, path)
    assert make_driver("rl").name == "rl"
