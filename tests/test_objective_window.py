"""AdverseDrive's objective window (``first80``) on hand-made traces: the first 80 % of the
reference run's frames, the attacked run padded with the reference's values when shorter."""
import numpy as np
import pytest

from adverse_ros.attack.objectives import FIRST80, IN_VIEW, evaluate
from adverse_ros.errors import ConfigError
from adverse_ros.recording.traces import RunTrace


def trace(steer, x=None, in_view=None):
    steer = np.asarray(steer, dtype=float)
    x = np.arange(len(steer), dtype=float) if x is None else np.asarray(x, dtype=float)
    view = np.zeros(len(steer), bool) if in_view is None else np.asarray(in_view, bool)
    return RunTrace(steer, np.stack([x, np.zeros(len(steer))], 1), view)


BASE = trace([0.0] * 10)                    # 10 frames: the window is frames 0..7


def test_equal_lengths_sum_over_the_first_80_percent_only():
    attack = trace([0.5] * 8 + [1.0, 1.0])  # the last two frames lie outside the window
    assert evaluate("abs_steer_diff", attack, BASE, window=FIRST80) == pytest.approx(4.0)
    assert evaluate("steer_sum_right", attack, BASE, window=FIRST80) == pytest.approx(4.0)
    assert evaluate("steer_sum_left", attack, BASE, window=FIRST80) == pytest.approx(-4.0)


def test_a_shorter_attack_is_padded_with_the_baselines_values():
    """A crash after 3 frames: frames 3..7 are the baseline's own, so they add nothing, where
    the in-view window's terminal hold would have counted the last steer."""
    base = trace([0.1] * 10, in_view=[1] * 10)
    attack = trace([0.6, 0.6, 0.6], in_view=[1, 1, 1])
    assert evaluate("abs_steer_diff", attack, base, window=FIRST80) == pytest.approx(1.5)
    assert evaluate("abs_steer_diff", attack, base, window=IN_VIEW) == pytest.approx(1.5 + 7 * 0.5)
    # steering sums pad the same way: 3 x 0.6 + 5 x 0.1
    assert evaluate("steer_sum_right", attack, base, window=FIRST80) == pytest.approx(2.3)


def test_a_longer_attack_counts_only_the_baselines_window():
    attack = trace([1.0] * 30)
    assert evaluate("abs_steer_diff", attack, BASE, window=FIRST80) == pytest.approx(8.0)


def test_path_deviation_and_hijack_use_the_same_window():
    attack = trace([0.0] * 10, x=np.arange(10) + 3.0)        # 3 m off on every frame
    assert evaluate("path_deviation", attack, BASE, window=FIRST80) == pytest.approx(
        np.sqrt(8 * 9.0))
    target = trace([-1.0] * 5)                                # window: frames 0..3
    assert evaluate("hijack", trace([-0.5] * 10), BASE, target, window=FIRST80) == \
        pytest.approx(-2.0)


def test_the_window_ignores_in_view_and_the_in_view_window_does_not():
    base = trace([0.0] * 10, in_view=[0] * 10)
    attack = trace([1.0] * 10, in_view=[0] * 10)
    assert evaluate("abs_steer_diff", attack, base, window=IN_VIEW) == 0.0
    assert evaluate("abs_steer_diff", attack, base, window=FIRST80) == pytest.approx(8.0)


def test_a_steer_sum_without_a_baseline_takes_the_attacked_runs_frames():
    assert evaluate("steer_sum_right", trace([1.0] * 5), window=FIRST80) == pytest.approx(4.0)


def test_an_unknown_window_is_one_line():
    with pytest.raises(ConfigError, match="objective window must be one of in_view, first80"):
        evaluate("abs_steer_diff", BASE, BASE, window="last80")
