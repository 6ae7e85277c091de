"""Explain: the reconstruction of the shipped networks lies on what is in the image, and the
Fig. 8 cases come from the frame where the attack departs most from the baseline."""
from pathlib import Path

import numpy as np
import pytest

from adverse_ros.errors import ConfigError
from adverse_ros.reports.explain import deconvnet, explain_cases, load_network, visual_backprop
from synthetic_campaigns import IN_VIEW, make_campaign

METHODS = {"cil": deconvnet, "pilotnet": visual_backprop}
SAMPLES = Path(__file__).resolve().parents[2] / "bags"


MARGIN = 8    # [px] both maps blur by about the receptive field of the second conv layer
              # (PilotNet 13 px, CIL 9 px)


def bar_image(col: int, row: int = 50):
    """Dark 88 x 200 image with one bright 10 x 50 px bar at (row, col), and the bar's mask
    grown by MARGIN (10 % of the image)."""
    img = np.full((88, 200, 3), 20, np.uint8)
    img[row:row + 10, col:col + 50] = 255
    near = np.zeros((88, 200), bool)
    near[row - MARGIN:row + 10 + MARGIN, max(col - MARGIN, 0):col + 50 + MARGIN] = True
    return img, near


@pytest.mark.parametrize("arch", ["cil", "pilotnet"])
def test_reconstruction_mass_lies_on_the_bright_bar_and_follows_it(arch):
    """Measured: CIL 0.81-0.82 of the mass on the bar, 0.00 on the other place; PilotNet
    0.57 and 0.10. (PilotNet's VisualBackProp has a vertical centre bias, its deepest map
    being one row high: a bar 20 px from the crop's top or bottom edge is not found; see
    adverse_ros.reports.explain.)"""
    model = load_network(arch)
    left, left_near = bar_image(20)
    right, right_near = bar_image(130)
    for img, near, other in ((left, left_near, right_near), (right, right_near, left_near)):
        m = METHODS[arch](model, img)
        assert m.shape == (88, 200) and m.min() >= 0 and m.max() == pytest.approx(1.0)
        on, off = m[near].sum() / m.sum(), m[other].sum() / m.sum()
        assert on > 0.5, (arch, on)
        assert off < on / 4, (arch, on, off)        # not where the other image's bar was


def test_deconvnet_rejects_a_layer_that_does_not_exist():
    with pytest.raises(ConfigError, match=r"layer=9 is out of range \[1, 8\]"):
        deconvnet(load_network("cil"), bar_image(20)[0], layer=9)


def test_cases_pick_the_in_view_frame_of_the_largest_steering_change(tmp_path):
    camp = make_campaign(tmp_path / "c", "random", [([100, 90], 1.2, "collision")])
    cases = explain_cases(camp / "bags" / "attack_0000.mcap", camp / "bags" / "baseline.mcap",
                          "cil")
    assert [c.title.split(",")[0] for c in cases] == ["baseline", "attack", "clean"]
    frame = int(cases[0].title.split("frame ")[1])
    assert frame == IN_VIEW[0]                      # all in-view frames differ alike: first
    assert cases[1].steer == pytest.approx(cases[0].steer - 1.2 / len(IN_VIEW), abs=1e-6)
    assert "no clean frame steers left" in cases[2].title   # the baseline only steers right
    with pytest.raises(ConfigError, match="frame 99 is out of range"):
        explain_cases(camp / "bags" / "attack_0000.mcap", camp / "bags" / "baseline.mcap",
                      "cil", frames=[99])


def test_explain_refuses_a_baseline_of_another_scenario_in_one_line(tmp_path, capsys):
    """The old sample baseline (right_turn) beside a junction attack: refused by the core
    before any network loads, and by the command in one line."""
    from adverse_ros.recording.bags import EpisodeWriter, read_episode
    from cli import main

    attack = SAMPLES / "sample_attack.mcap"
    other = tmp_path / "right_turn_baseline.mcap"
    meta = read_episode(SAMPLES / "sample_baseline.mcap").metadata
    with EpisodeWriter(other, {**meta, "scenario": "right_turn"}):
        pass                                    # its metadata is all the check reads
    with pytest.raises(ConfigError, match="is town_a/right_turn .* attack sample_attack.mcap "
                                          "is town_a/intersection_right"):
        explain_cases(attack, other, "cil")
    assert main(["explain", str(attack), "--baseline", str(other), "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "same town, scenario and weather" in err[0]
    assert not list(tmp_path.glob("explain_*.png"))
