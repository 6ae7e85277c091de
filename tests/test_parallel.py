"""Campaigns on a pool of workers, without a simulator: the order rule (same seed and N, same
proposals, whatever order episodes finish in), resume after a kill, incomplete bags re-run
and never stored, lost workers, stop_on_success."""
from dataclasses import replace

import numpy as np
import pytest

from adverse_ros import contract as ct
from adverse_ros.recording.bags import read_episode
from adverse_ros.attack.config import AttackConfig
from adverse_ros.attack.campaign import Campaign
from adverse_ros.recording.completeness import IncompleteBag, bag_ledger, check_complete
from adverse_ros.errors import AdverseError, EpisodeError
from adverse_ros.patterns.families import Pattern
from adverse_ros.attack.pool import (FAILED, INCOMPLETE, LOST, EpisodeJob, InlinePool, WorkerLost,
                                     land_bag)
from adverse_ros.attack.proposals import ProposalBook
from fake_episodes import FRAMES, FakePool, FakeRunner, write_episode


BO = AttackConfig(scenario="right_turn", optimizer="bo", warmup=2, budget=6, seed=3)


def rows(folder, cfg=BO):
    c = Campaign(cfg, folder, FakeRunner())
    return [(r.index, r.region, r.parameters) for r in c.store.attacks()]


def run(cfg, folder, pool, workers=None, **kw):
    lines = []
    out = Campaign(cfg, folder, pool=pool, workers=workers, log=lines.append).run(
        progress=False, **kw)
    return out, lines


def test_proposals_depend_on_the_seed_and_n_not_on_the_finishing_order(tmp_path, fast_bo):
    cfg = replace(BO, budget=4)
    for order in (0, 1):
        run(cfg, tmp_path / f"n2-{order}", FakePool(2, seed=order))
    two = rows(tmp_path / "n2-0", cfg)
    assert [i for i, _, _ in two] == list(range(4))
    assert rows(tmp_path / "n2-1", cfg) == two
    run(cfg, tmp_path / "n1", FakePool(1))
    Campaign(cfg, tmp_path / "seq", FakeRunner()).run(progress=False)
    one = rows(tmp_path / "n1", cfg)
    assert one == rows(tmp_path / "seq", cfg)       # a pool of one is the in-process campaign
    assert one[:2] == two[:2]                        # the warm-up: the same Sobol rows
    assert one[3:] != two[3:]                        # then BO, conditioned on pending points


def test_random_and_grid_proposals_are_the_same_for_any_number_of_workers(tmp_path):
    for optimizer in ("random", "grid"):
        cfg = AttackConfig(optimizer=optimizer, budget=5, grid_resolution=2, seed=5)
        run(cfg, tmp_path / f"{optimizer}-1", FakePool(1))
        run(cfg, tmp_path / f"{optimizer}-3", FakePool(3, seed=9))
        assert rows(tmp_path / f"{optimizer}-1", cfg) == rows(tmp_path / f"{optimizer}-3", cfg)


class KilledPool(FakePool):
    """Dies (KeyboardInterrupt, as a kill -9 of the campaign would) at its k-th wait."""

    def __init__(self, n, k, **kw):
        super().__init__(n, **kw)
        self.k = k

    def wait(self):
        self.k -= 1
        if self.k == 0:
            raise KeyboardInterrupt
        return super().wait()


def test_a_killed_parallel_campaign_resumes_with_nothing_lost_or_duplicated(tmp_path, fast_bo):
    run(BO, tmp_path / "whole", FakePool(2, seed=1))
    with pytest.raises(KeyboardInterrupt):
        run(BO, tmp_path / "cut", KilledPool(2, k=6, seed=5))    # baseline + 4 attacks stored
    cut = [i for i, _, _ in rows(tmp_path / "cut")]
    assert cut == [0, 1, 2, 4]                         # out of order: a gap to fill
    summary, _ = run(BO, tmp_path / "cut", FakePool(2, seed=7))
    assert rows(tmp_path / "cut") == rows(tmp_path / "whole")
    assert summary["attacks"] == 6
    bags = sorted(p.name for p in (tmp_path / "cut" / "bags").iterdir())
    assert bags == sorted(["baseline.mcap"] + [f"attack_{i:04d}.mcap" for i in range(6)])


def test_a_resume_with_another_worker_count_keeps_the_first_order(tmp_path, fast_bo):
    """Started on 2 workers, resumed on 3: the proposals are the uninterrupted 2-worker
    run's, and one line says the order of 2 is kept. Random proposals ignore the count."""
    cfg = replace(BO, scenario="intersection_right")     # unclipped steering: BO models it
    run(cfg, tmp_path / "whole", FakePool(2, seed=1))
    run(cfg, tmp_path / "three", FakePool(3, seed=1))
    assert rows(tmp_path / "three", cfg) != rows(tmp_path / "whole", cfg)   # N matters
    with pytest.raises(KeyboardInterrupt):
        run(cfg, tmp_path / "cut", KilledPool(2, k=4, seed=0))   # baseline + 2 attacks stored
    _, lines = run(cfg, tmp_path / "cut", FakePool(3, seed=7))
    assert rows(tmp_path / "cut", cfg) == rows(tmp_path / "whole", cfg)
    assert len(lines) == 1 and "2 workers" in lines[0] and "not 3" in lines[0], lines
    cfg = AttackConfig(optimizer="random", budget=3, seed=5)
    run(cfg, tmp_path / "random", FakePool(2))
    assert run(cfg, tmp_path / "random", FakePool(3))[1] == []


def test_an_incomplete_bag_is_rerun_and_scored_only_when_complete(tmp_path):
    cfg = AttackConfig(optimizer="random", budget=3)
    summary, lines = run(cfg, tmp_path / "a", FakePool(2, faults={"attack_0001": [INCOMPLETE]}))
    assert summary["attacks"] == 3
    assert any("attack_0001: bag attack_0001.mcap incomplete (/ego/applied_control 28 of 29)" in x
               for x in lines), lines
    assert read_episode(tmp_path / "a" / "bags" / "attack_0001.mcap").counts[ct.CONTROL] == FRAMES


def test_a_bag_incomplete_on_every_try_ends_the_campaign_without_a_row(tmp_path):
    cfg = AttackConfig(optimizer="random", budget=3)
    with pytest.raises(EpisodeError, match=r"attack_0001 gave up after 3 tries, no row stored; "
                                           r"last: bag attack_0001.mcap incomplete"):
        run(cfg, tmp_path / "a", FakePool(1, faults={"attack_0001": [INCOMPLETE] * 3}))
    c = Campaign(cfg, tmp_path / "a", FakeRunner())
    assert [r.index for r in c.store.attacks()] == [0]
    assert not (tmp_path / "a" / "bags" / "attack_0001.mcap").exists()
    assert not list((tmp_path / "a" / "bags").glob("*.partial"))


def test_a_lost_worker_episode_reruns_elsewhere_and_the_last_one_ends_the_campaign(tmp_path):
    cfg = AttackConfig(optimizer="random", budget=4)
    pool = FakePool(2, faults={"attack_0002": [LOST]})
    summary, lines = run(cfg, tmp_path / "two", pool, workers=2)
    assert summary["attacks"] == 4 and pool.size == 1
    assert pool.started.count("attack_0002") == 2
    assert any("running it on another worker, try 2 of 3" in x for x in lines)
    with pytest.raises(EpisodeError, match="world node exited with code -9 .*no episode worker "
                                           "left: rerun the same command to resume"):
        run(cfg, tmp_path / "one", FakePool(1, faults={"attack_0001": [LOST]}))
    run(cfg, tmp_path / "one", FakePool(1))
    assert rows(tmp_path / "one", cfg) == rows(tmp_path / "two", cfg)


def test_stop_on_success_starts_nothing_new_and_stores_what_was_in_flight(tmp_path):
    cfg = AttackConfig(optimizer="random", budget=20)
    pool = FakePool(3, seed=2, success={4: "collision"})
    summary, _ = run(cfg, tmp_path / "s", pool, stop_on_success=True)
    stored = [i for i, _, _ in rows(tmp_path / "s", cfg)]
    assert 4 in stored and summary["successes"] == 1 and len(stored) < 20
    assert sorted(pool.started[1:]) == sorted(f"attack_{i:04d}" for i in stored)   # none lost
    assert max(stored) <= 4 + 3                      # at most a pool's worth after the success


def test_proposal_book_waits_for_the_results_it_uses():
    from adverse_ros.search import make_strategy
    book = ProposalBook(lambda: make_strategy("random", np.array([[0.0, 1.0]])), lag=2)
    book.x[0] = book.propose(0)
    assert book.ready(1) and not book.ready(2)       # 2 needs the result of 0
    book.propose(1)
    book.y[0] = 0.5
    assert book.ready(2) and not book.ready(3)
    with pytest.raises(AdverseError, match=r"^proposal 3 is not ready \(results missing\)$"):
        book.propose(3)
    assert 3 not in book.x                           # a refused proposal leaves no point


def test_proposals_are_made_ahead_of_the_workers_and_each_wait_is_stored(tmp_path, fast_bo):
    """Lead 1 on 2 workers: proposal i reads the results through i - 3, and is computed before
    a worker asks for it; every attack stores how long its worker waited."""
    c = Campaign(BO, tmp_path / "a", pool=FakePool(2, seed=1))
    c.run(progress=False)
    assert (c.lead, c.book.lag) == (1, 3)
    assert c.book.made_ahead == set(range(BO.budget))
    assert all(r.wait_s is not None and r.wait_s >= 0 for r in c.store.attacks())
    assert c.store.baseline().wait_s is None
    c0 = Campaign(BO, tmp_path / "b", pool=FakePool(2, seed=1), lead=0)
    c0.run(progress=False)
    assert (c0.book.lag, c0.book.made_ahead) == (2, set())      # lead 0: made when asked
    assert rows(tmp_path / "b") != rows(tmp_path / "a")          # the lead is part of the rule


@pytest.mark.parametrize("warmup, lag", [(2, 1), (2, 3), (5, 3), (6, 2)])
def test_bo_fits_its_model_from_the_proposal_it_says(warmup, lag):
    """first_model_proposal(lag) is where BO's Sobol warm-up ends under the order rule."""
    cfg = replace(BO, warmup=warmup)
    first = cfg.strategy().first_model_proposal(lag)
    book = ProposalBook(cfg.strategy, lag)
    for i in range(first + 1):
        book.propose(i)
        book.y[i] = float(np.sin(3.0 * i))
    assert [book.proposer[i] for i in range(first + 1)] == ["warmup"] * first + ["bo"]


def test_a_campaign_too_short_for_a_model_proposal_spawns_no_proposal_process(tmp_path):
    short = replace(BO, budget=BO.strategy().first_model_proposal(3))     # 2 workers, lead 1
    c = Campaign(short, tmp_path / "short", pool=FakePool(2, seed=1))
    c.run(progress=False)
    assert c.book.made_ahead == set()               # every proposal made when asked, here
    assert [r.proposer for r in c.store.attacks()] == ["warmup"] * short.budget


def test_a_campaign_begun_before_the_lead_resumes_without_one(tmp_path):
    from adverse_ros.attack.store import CampaignStore
    CampaignStore(tmp_path / "old" / "campaign.sqlite").keep("order_workers", 2)
    assert Campaign(BO, tmp_path / "old", FakeRunner()).lead == 0
    assert Campaign(BO, tmp_path / "new", FakeRunner()).lead == 1
    assert Campaign(BO, tmp_path / "new", FakeRunner(), lead=0).lead == 1   # kept from its start


def test_the_proposal_process_proposes_what_the_campaign_process_would(tmp_path):
    """The spawned proposal process and a proposal made here agree to the bit, BO after its
    warm-up with a point pending; a lost proposal process falls back to proposing here."""
    from adverse_ros.attack.proposals import proposal_process
    cfg = replace(BO, warmup=2)
    lines = []
    ahead, here = (ProposalBook(cfg.strategy, 2, proposal_process(), lines.append),
                   ProposalBook(cfg.strategy, 2))
    try:
        rng = np.random.default_rng(0)
        for i in range(4):
            ahead.prefetch(i)
            x, waited = ahead.take(i)
            assert np.array_equal(x, here.propose(i)) and waited >= 0
            ahead.y[i] = here.y[i] = float(rng.random())
        assert ahead.made_ahead == {0, 1, 2, 3} and ahead.proposer[3] == "bo"
        ahead.executor.shutdown(wait=True)              # as if the process had gone
        ahead.prefetch(4)
        assert np.array_equal(ahead.take(4)[0], here.propose(4))
        assert 4 not in ahead.made_ahead and "proposal process stopped" in lines[0]
    finally:
        ahead.close()


def test_completeness_names_each_short_topic(tmp_path):
    full = write_episode(tmp_path / "full.mcap", np.zeros(5))
    assert bag_ledger(read_episode(full)).shortfall(5) == {}
    bag = write_episode(tmp_path / "b.mcap", np.zeros(4), drop=frozenset({(ct.IMAGE, 2)}))
    with pytest.raises(IncompleteBag, match=r"ep incomplete \(/ego/camera/image_raw 3 of 4\)"):
        check_complete(bag_ledger(read_episode(bag)), 4, "ep")


def test_land_bag_is_atomic_and_the_inline_pool_classifies_failures(tmp_path):
    path = land_bag(tmp_path / "x" / "a.mcap", b"data")
    assert path.read_bytes() == b"data" and not list((tmp_path / "x").glob("*.partial"))

    class Failing:
        def __init__(self, exc):
            self.exc = exc

        def run(self, *a, **k):
            raise self.exc

    job = EpisodeJob("attack_0000", "attack", Pattern.empty().to_dict(), "curve")
    for exc, kind in ((IncompleteBag("short"), INCOMPLETE), (WorkerLost("driver died"), LOST),
                      (EpisodeError("world rejected the goal"), FAILED), (ValueError("x"), FAILED)):
        pool = InlinePool(Failing(exc))
        pool.submit(job, tmp_path / "a.mcap")
        out = pool.wait()
        assert (out.kind, pool.size) == (kind, 0 if kind == LOST else 1)
        assert str(exc) in out.error
