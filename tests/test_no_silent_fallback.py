"""No silent fallback: who proposed each attack (BO, its warm-up or its Sobol fallback) is
stored per episode; a lock that fails for another reason than contention says so; a bag is
written uncompressed only when zstandard is missing, with a log line."""
import errno
import fcntl
import logging
from types import SimpleNamespace

import numpy as np
import pytest

from adverse_ros.attack.campaign import Campaign
from adverse_ros.attack.config import AttackConfig
from adverse_ros.attack.store import CampaignStore
from adverse_ros.errors import ConfigError
from adverse_ros.recording import bags
from adverse_ros.search.bo import BayesOpt
from adverse_ros.study.manifest import Study
from adverse_ros.study.plan import paper_plan
from adverse_ros.study.tables import optimizer_row
from cli import launcher
from fake_episodes import FakeRunner


def test_the_strategy_says_who_proposed():
    bo = BayesOpt(np.array([[0.0, 1.0], [0.0, 1.0]]), seed=1, warmup=2)
    bo.ask(1)
    assert bo.proposer == "warmup"
    bo.tell(np.array([[0.1, 0.2], [0.7, 0.9]]), np.array([0.0, 1.0]))
    bo.ask(1)
    assert bo.proposer == "bo"


def test_every_attack_stores_its_proposer_and_a_failed_model_reads_fallback(
        tmp_path, fast_bo, monkeypatch):
    cfg = AttackConfig(optimizer="bo", warmup=2, budget=4, seed=3)
    c = Campaign(cfg, tmp_path / "ok", FakeRunner())
    c.run(progress=False)
    # proposed one ahead (lag 2), attack 2 knows one result: still a Sobol point
    assert [r.proposer for r in c.store.attacks()] == ["warmup", "warmup", "warmup", "bo"]

    def broken(self, *a, **k):
        raise RuntimeError("cholesky failed")
    monkeypatch.setattr(BayesOpt, "_optimise", broken)
    with pytest.warns(RuntimeWarning, match="proposing Sobol points instead"):
        c = Campaign(cfg, tmp_path / "broken", FakeRunner())
        c.run(progress=False)
    recs = c.store.attacks()
    assert [r.proposer for r in recs] == ["warmup", "warmup", "warmup", "fallback"]


def test_the_study_counts_fallback_proposals_apart(tmp_path, fast_bo, monkeypatch):
    """The table row of an optimizer counts fallback and warm-up proposals by name."""
    cfg = AttackConfig(scenario="intersection_right", region="junction_turn", optimizer="bo",
                       budget=4, warmup=1)
    monkeypatch.setattr(BayesOpt, "_optimise",
                        lambda self, *a, **k: (_ for _ in ()).throw(RuntimeError("no fit")))
    with pytest.warns(RuntimeWarning):
        Campaign(cfg, tmp_path / "c", FakeRunner()).run(progress=False)

    loaded = SimpleNamespace(   # what optimizer_row reads of a loaded campaign
        problem=False, left_out="", spec=SimpleNamespace(config=cfg),
        attacks=CampaignStore(tmp_path / "c" / "campaign.sqlite").attacks())
    row = optimizer_row("bo", [loaded])
    # BO models from two told points on, and proposals are made one ahead (two told at
    # attack 3), so warm-up 1 still proposes three Sobol points first
    assert (row["fallback_proposals"], row["warmup_proposals"],
            row["unrecorded_proposals"]) == (1, 3, 0)


def test_a_lock_that_fails_for_another_reason_is_one_line(tmp_path, monkeypatch):
    def no_locks(f, mode):
        raise OSError(errno.ENOLCK, "No locks available")
    monkeypatch.setattr(fcntl, "flock", no_locks)
    with pytest.raises(ConfigError, match="cannot lock .*: No locks available"):
        launcher.claim_domain()
    spec = paper_plan(0.2, ("cil",), ("fig9",))[0]
    study = Study(tmp_path, [spec], {})
    with pytest.raises(ConfigError, match="cannot lock .*: No locks available"):
        with study.claim(spec):
            pass


def test_a_claim_held_elsewhere_is_not_an_error(tmp_path):
    """flock locks an open file: a second open of the claim file is refused (held)."""
    spec = paper_plan(0.2, ("cil",), ("fig9",))[0]
    study = Study(tmp_path, [spec], {})
    with study.claim(spec) as mine, study.claim(spec) as other:
        assert (mine, other) == (True, False)


def test_bags_fall_back_to_uncompressed_only_without_zstandard(tmp_path, monkeypatch, caplog):
    real = bags.Writer

    def writer(f, compression, enable_data_crcs):
        if compression != bags.CompressionType.NONE:
            raise ImportError("No module named 'zstandard'")
        return real(f, compression=compression, enable_data_crcs=enable_data_crcs)
    monkeypatch.setattr(bags, "Writer", writer)
    with caplog.at_level(logging.WARNING, logger=bags.__name__):
        with bags.EpisodeWriter(tmp_path / "a.mcap", {"scenario": "x"}):
            pass
    assert "writing a.mcap uncompressed: No module named 'zstandard'" in caplog.text

    def broken(f, compression, enable_data_crcs):
        raise ValueError("bad file")
    monkeypatch.setattr(bags, "Writer", broken)
    with pytest.raises(ValueError, match="bad file"):
        bags.EpisodeWriter(tmp_path / "b.mcap", {"scenario": "x"})
