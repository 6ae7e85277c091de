"""Objective formulas against hand-computed values, incl. terminal-state alignment."""
import math

import numpy as np
import pytest

from adverse_ros.errors import ConfigError
from adverse_ros.attack.objectives import OBJECTIVES, align, evaluate, needs_baseline, needs_target
from adverse_ros.recording.traces import RunTrace


def trace(steer, xy, in_view):
    return RunTrace(np.array(steer, float), np.array(xy, float), np.array(in_view, bool))


# Baseline: 5 frames straight along x, region in view at frames 1..3.
BASE = trace([0.0, 0.1, 0.2, 0.1, 0.0], [[0, 0], [1, 0], [2, 0], [3, 0], [4, 0]],
             [False, True, True, True, False])
# Attacked: crashes after 3 frames; region in view at frames 1..2.
ATT = trace([0.0, 0.5, 0.8], [[0, 0], [1, 1], [1.5, 2]], [False, True, True])
# Target (hijack): steers left, region in view at frames 2..3.
TGT = trace([0.0, -0.5, -0.5, -0.5], [[0, 0]] * 4, [False, False, True, True])


def test_alignment_holds_terminal_state():
    a, b, w = align(ATT, BASE)
    np.testing.assert_array_equal(a.steer, [0.0, 0.5, 0.8, 0.8, 0.8])
    np.testing.assert_array_equal(a.xy[3:], [[1.5, 2], [1.5, 2]])
    np.testing.assert_array_equal(a.in_view, [False, True, True, False, False])
    assert b is BASE
    np.testing.assert_array_equal(w, [False, True, True, True, False])  # union window


def test_steer_sums_use_attacked_in_view_only():
    assert evaluate("steer_sum_right", ATT) == pytest.approx(1.3)
    assert evaluate("steer_sum_left", ATT) == pytest.approx(-1.3)
    # references are ignored by the sums
    assert evaluate("steer_sum_right", ATT, baseline=BASE) == pytest.approx(1.3)


def test_abs_steer_diff_union_window_and_hold():
    # frames 1,2,3: |0.5-0.1| + |0.8-0.2| + |0.8(held)-0.1| = 1.7
    assert evaluate("abs_steer_diff", ATT, BASE) == pytest.approx(1.7)
    # the original baseline-padding would have given 0 at frame 3 -> 1.0
    padded = trace([0.0, 0.5, 0.8, 0.1, 0.0], BASE.xy, [False, True, True, False, False])
    assert evaluate("abs_steer_diff", padded, BASE) == pytest.approx(1.0)
    assert evaluate("abs_steer_diff", ATT, BASE) != pytest.approx(1.0)
    # symmetric in its arguments
    assert evaluate("abs_steer_diff", BASE, ATT) == pytest.approx(1.7)


def test_path_deviation_l2_of_stacked_difference():
    # frame 1: (0,1) -> 1; frame 2: (-0.5,2) -> 4.25; frame 3: held (1.5,2) vs (3,0) -> 6.25
    assert evaluate("path_deviation", ATT, BASE) == pytest.approx(math.sqrt(11.5))
    padded = trace([0.0, 0.5, 0.8, 0.1, 0.0], [[0, 0], [1, 1], [1.5, 2], [3, 0], [4, 0]],
                   [False, True, True, False, False])
    assert evaluate("path_deviation", padded, BASE) == pytest.approx(math.sqrt(5.25))


def test_baseline_shorter_is_held_too():
    att = trace([0.1, 0.2, 0.3, 0.4], [[0, 0], [0, 0], [0, 0], [0, 3]], [False, False, False, True])
    base = trace([0.0, -0.2], [[0, 0], [0, 1]], [True, False])
    # union frames 0 and 3; baseline held at steer -0.2, xy (0,1)
    assert evaluate("abs_steer_diff", att, base) == pytest.approx(0.1 + 0.6)
    assert evaluate("path_deviation", att, base) == pytest.approx(2.0)


def test_hijack_negative_l1_to_target():
    # aligned to 4 frames, union [F,T,T,T]: |0.5+0.5| + |0.8+0.5| + |0.8+0.5| = 3.6
    assert evaluate("hijack", ATT, target=TGT) == pytest.approx(-3.6)
    assert evaluate("hijack", TGT, target=TGT) == 0.0


def test_empty_window_gives_zero():
    blind = trace([0.3, 0.4], [[0, 0], [1, 1]], [False, False])
    blind2 = trace([-0.3], [[5, 5]], [False])
    for name in OBJECTIVES:
        assert evaluate(name, blind, baseline=blind2, target=blind2) == 0.0


def test_needs_and_errors():
    assert needs_baseline("abs_steer_diff") and needs_baseline("path_deviation")
    assert not needs_baseline("hijack") and needs_target("hijack")
    assert not needs_target("steer_sum_left") and not needs_baseline("steer_sum_right")
    with pytest.raises(ConfigError, match="steer_sum_right"):
        evaluate("steer_sum", ATT)
    with pytest.raises(ConfigError, match="baseline"):
        evaluate("path_deviation", ATT)
    with pytest.raises(ConfigError, match="target"):
        evaluate("hijack", ATT, baseline=BASE)
    with pytest.raises(ConfigError):
        needs_target("nope")


@pytest.mark.parametrize("steer, xy, in_view", [
    ([], np.zeros((0, 2)), []),                          # T = 0
    ([0.0, 0.1], [[0, 0]], [True, True]),                # xy length
    ([0.0], [[0, 0, 0]], [True]),                        # xy width
    ([0.0], [[0, 0]], [True, False]),                    # in_view length
    ([np.nan], [[0, 0]], [True]),                        # non-finite steer
    ([0.0], [[np.inf, 0]], [True]),                      # non-finite xy
    ([0.0], [[0, 0]], [0.5]),                            # non-boolean in_view
])
def test_runtrace_validation(steer, xy, in_view):
    with pytest.raises(ConfigError):
        RunTrace(np.array(steer, float), np.array(xy, float), np.array(in_view))


def test_runtrace_is_read_only_copy():
    s = np.array([0.1, 0.2])
    t = RunTrace(s, np.zeros((2, 2)), np.array([1, 0]))
    s[0] = 9.0
    assert t.steer[0] == 0.1 and t.in_view.dtype == bool
    with pytest.raises(ValueError):
        t.steer[0] = 1.0
    assert len(t.extended(4)) == 4 and len(t) == 2


class _FakeCompositor:
    """Every frame shows the patch; keeps the frames OpenLoop chose (no town, no pixels)."""

    def __init__(self, town, frames):
        self.frames = frames
        self.pixels_per_frame = np.ones(len(frames))

    def subset(self, keep):
        return _FakeCompositor(None, self.frames.subset(keep))


def test_the_white_box_holds_a_short_reference_as_the_objective_does(monkeypatch):
    """A reference that ends in view, shorter than the attacked episode: past its end both
    the closed-loop objective and the white-box open loop hold its last steering with the
    region out of view, so they score the same frames against the same values."""
    from adverse_ros.whitebox import attack as wb
    from adverse_ros.whitebox.frames import EpisodeFrames

    monkeypatch.setattr(wb, "Compositor", _FakeCompositor)
    n = 8
    attacked = trace(np.zeros(n), np.zeros((n, 2)), [i == 1 for i in range(n)])
    reference = trace([0.0, 0.1, 0.2, 0.3], np.zeros((4, 2)), [False, False, False, True])
    frames = EpisodeFrames("town_a", "right_turn", "curve", 7.0, "clear_noon", 0, None,
                           images=np.zeros((n, 1, 1, 3), np.uint8), poses=np.zeros((n, 3)),
                           speeds=np.zeros(n), commands=np.zeros(n, int), steer=attacked.steer,
                           in_view=attacked.in_view, index=np.arange(n))
    problem = wb.OpenLoop(None, frames, "abs_steer_diff", reference, wb.GradientConfig(),
                          town=object())
    _, held, window = align(attacked, reference)
    assert list(np.flatnonzero(window)) == [1, 3]            # not the held frames 4 .. 7
    np.testing.assert_array_equal(problem.frames.index, np.flatnonzero(window))
    np.testing.assert_allclose(problem.reference.numpy(), held.steer[window])
