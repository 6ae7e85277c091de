"""The gradient strategy's rounds, on a synthetic round optimiser (no simulator): which
episode each round is optimised on, candidate order, pending points, resume."""
import numpy as np
import pytest

from adverse_ros.errors import ConfigError
from adverse_ros.search import make_strategy

BOUNDS = np.array([[0.0, 10.0], [0.0, 1.0]])


class Rounds:
    """Candidates that encode the round's arguments: row k = (latest + 2 + k / 10, told)."""

    def __init__(self):
        self.calls = []

    def __call__(self, latest, seed, x_told, y_told):
        self.calls.append((latest, seed, len(x_told)))
        return np.array([[latest + 2 + k / 10, len(x_told) / 100] for k in range(5)])


def _run(strategy, n, value=lambda x: float(x[0])):
    out = []
    for _ in range(n):
        x = strategy.ask(1)[0]
        strategy.tell(x[None], [value(x)])
        out.append(x)
    return np.array(out)


def test_rounds_follow_the_latest_episode_and_rank_candidates():
    rounds = Rounds()
    s = make_strategy("gradient", BOUNDS, seed=3, rounds=rounds, per_round=3)
    xs = _run(s, 7)
    # round 0 on the baseline (-1), round 1 on attack 2, round 2 on attack 5
    assert xs[:, 0].tolist() == pytest.approx([1.0, 1.1, 1.2, 4.0, 4.1, 4.2, 7.0])
    assert xs[:, 1].tolist() == pytest.approx([0.0] * 3 + [0.03] * 3 + [0.06])
    assert {c[0] for c in rounds.calls} == {-1, 2, 5}
    assert all(c[1] == 3 for c in rounds.calls)


def test_resume_proposes_what_the_uninterrupted_run_did():
    a = make_strategy("gradient", BOUNDS, seed=1, rounds=Rounds(), per_round=2)
    xs = _run(a, 5)
    b = make_strategy("gradient", BOUNDS, seed=1, rounds=Rounds(), per_round=2)
    b.tell(xs[:3], xs[:3, 0])
    assert np.array_equal(b.ask(1)[0], xs[3])


def test_pending_points_push_the_round_back_and_take_later_candidates():
    rounds = Rounds()
    s = make_strategy("gradient", BOUNDS, seed=0, rounds=rounds, per_round=2)
    s.tell(np.array([[1.0, 0.0], [1.1, 0.0]]), [1.0, 1.1])
    # proposal 3 with proposal 2 in flight (two workers): round 1 on attack 0, second candidate
    x = s.ask(1, pending=np.array([[3.0, 0.0]]))
    assert x[0].tolist() == pytest.approx([2.1, 0.01])
    assert rounds.calls[-1] == (0, 0, 1)


def test_without_a_round_optimiser_or_with_categories_it_refuses():
    with pytest.raises(ConfigError, match="round optimiser"):
        make_strategy("gradient", BOUNDS)
    with pytest.raises(ConfigError, match="categorical"):
        make_strategy("gradient", np.array([[0.0, 1.0], [0.0, 2.0]]), categorical=(1,),
                      rounds=Rounds())
    bad = make_strategy("gradient", BOUNDS, rounds=lambda *a: np.zeros((0, 2)))
    with pytest.raises(ConfigError, match="returned shape"):
        bad.ask(1)


def test_a_gradient_campaign_needs_one_region_and_a_network_driver(tmp_path):
    from adverse_ros.attack.config import AttackConfig
    from adverse_ros.attack.campaign import Campaign
    from fake_episodes import FakeRunner
    with pytest.raises(ConfigError, match="one region"):
        AttackConfig(scenario="intersection_right", optimizer="gradient", region="any")
    cfg = AttackConfig(scenario="intersection_right", optimizer="gradient", driver="expert")
    with pytest.raises(ConfigError, match="network driver"):
        Campaign(cfg, tmp_path, FakeRunner())
