"""The study folder: manifest checks, claims, the worker loop, resume after a kill, and the
transfer re-runs, with a fake episode runner that writes real bags (no ROS graph)."""
import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import fake_episodes  # noqa: E402
from fake_episodes import FRAMES, IN_VIEW, write_episode  # noqa: E402

from adverse_ros.recording.bags import EpisodeWriter  # noqa: E402
from adverse_ros.errors import ConfigError  # noqa: E402
from adverse_ros.attack.store import CampaignStore  # noqa: E402
from adverse_ros.study import Study, paper_plan  # noqa: E402
from adverse_ros.study import manifest as manifest_mod  # noqa: E402
from adverse_ros.study.results import collect  # noqa: E402

DRIVERS = ("expert", "cil")
SECTIONS = ("table4", "fig9", "transfer")


class _Writer(EpisodeWriter):
    """fake_episodes' bags with the metadata the recorder would store (rerun reads it)."""

    metadata_of_next: dict = {}

    def __init__(self, path, metadata=None, **kw):
        super().__init__(path, {**(metadata or {}), **self.metadata_of_next}, **kw)


@pytest.fixture(autouse=True)
def _bags_with_metadata(monkeypatch):
    monkeypatch.setattr(fake_episodes, "EpisodeWriter", _Writer)


class FakeRunner:
    """Writes a real bag per episode; the class follows the pattern's first parameter and
    the driver (so transfers differ from their sources). kill_after: raise
    KeyboardInterrupt before that many episodes more (a kill mid-study); offroad: the
    (driver, scenario) cells where that driver leaves the road on every run, clean or not."""

    def __init__(self, kill_after=None, offroad=()):
        self.kill_after, self.cfg, self.episodes = kill_after, None, 0
        self.offroad = set(offroad)

    def bind(self, cfg):
        self.cfg = cfg
        return self

    def run(self, pattern, bag_path, metadata, command_override=0, region=None):
        if self.kill_after is not None and self.episodes == self.kill_after:
            raise KeyboardInterrupt
        self.episodes += 1
        p = np.asarray(pattern.parameters, float)
        steer = np.zeros(FRAMES)
        if len(p):
            steer[list(IN_VIEW)] = p[0] / 200.0
        bag_path.parent.mkdir(parents=True, exist_ok=True)
        _Writer.metadata_of_next = metadata
        write_episode(bag_path, steer)
        threshold = 100.0 if self.cfg.driver == "expert" else 150.0
        hit = len(p) and p[0] > threshold
        if (self.cfg.driver, self.cfg.scenario) in self.offroad:
            return {"infraction_class": "offroad", "termination": "goal", "frames": FRAMES,
                    "max_opposite_lane": 0.0, "max_offroad": 0.2, "collision_intensity": 0.0,
                    "exit_arm": "", "route_exit_arm": "", "wall_s": 0.01}
        return {"infraction_class": "collision" if hit else "safe",
                "termination": "collision" if hit else "goal", "frames": FRAMES,
                "max_opposite_lane": 0.0, "max_offroad": 0.0, "collision_intensity": 0.0,
                "exit_arm": "", "route_exit_arm": "", "wall_s": 0.01}


def _study(folder, scale=0.02):
    meta = {"study": "paper", "scale": scale, "drivers": list(DRIVERS), "sections": list(SECTIONS)}
    return Study.open(folder, paper_plan(scale, DRIVERS, SECTIONS), meta)


def _run_all(study, runner):
    for driver in DRIVERS:
        study.work(driver, runner.bind, log=lambda _: None)


def _rows(study):
    out = {}
    for spec in study.specs:
        with CampaignStore(study.folder(spec) / "campaign.sqlite") as store:
            out[spec.name] = [(r.role, r.index, r.parameters, r.infraction_class)
                              for r in store.episodes()]
    return out


def test_a_killed_study_resumes_to_what_an_uninterrupted_one_holds(tmp_path):
    whole = _study(tmp_path / "whole")
    _run_all(whole, FakeRunner())
    assert not whole.pending()
    done, planned = whole.progress()
    assert done == planned > 0

    cut = _study(tmp_path / "cut")
    with pytest.raises(KeyboardInterrupt):
        _run_all(cut, FakeRunner(kill_after=7))
    partial = _study(tmp_path / "cut")
    assert 0 < partial.progress()[0] < planned and partial.pending()
    _run_all(partial, FakeRunner(kill_after=3 * planned))
    assert _rows(partial) == _rows(whole)                  # nothing lost, nothing twice
    for spec in partial.specs:
        folder = partial.folder(spec)
        with CampaignStore(folder / "campaign.sqlite") as store:
            bags = {p.name for p in (folder / "bags").glob("*.mcap")}
            assert bags == {Path(r.bag_path).name for r in store.episodes()}
            assert not list(folder.rglob("*.partial"))


def test_transfers_rerun_the_top_attacks_against_the_other_driver(tmp_path):
    study = _study(tmp_path)
    _run_all(study, FakeRunner())
    transfers = [s for s in study.specs if s.is_transfer]
    assert transfers and all(s.driver == "cil" for s in transfers)   # expert -> cil only
    for spec in transfers:
        with CampaignStore(study.folder(spec) / "campaign.sqlite") as store:
            rows = store.attacks()
            assert store.baseline() is not None
            sources = [CampaignStore(study.folder(study.by_name[n]) / "campaign.sqlite")
                       for n in spec.sources]
            assert len(rows) == sum(min(spec.top_k, s.n_attacks) for s in sources)
            # the fake cil needs position > 150 where the expert needed > 100
            for r in rows:
                assert r.infraction_class == ("collision" if r.parameters[0] > 150 else "safe")


def test_reopening_with_other_arguments_or_weights_is_refused(tmp_path, monkeypatch):
    _study(tmp_path)
    with pytest.raises(ConfigError, match="scale"):
        _study(tmp_path, scale=0.5)
    monkeypatch.setattr(manifest_mod, "weights_digest", lambda d: "another" if d == "cil" else None)
    with pytest.raises(ConfigError, match="weights/cil.pt changed"):
        _study(tmp_path)


def test_a_plan_that_only_adds_campaigns_extends_the_study_and_keeps_what_ran(tmp_path):
    specs = paper_plan(0.02, DRIVERS, SECTIONS)
    meta = {"study": "paper", "scale": 0.02, "drivers": list(DRIVERS), "sections": list(SECTIONS)}
    first = [s for s in specs if not s.is_transfer][:2]
    small = Study.open(tmp_path, first, meta)
    small.work("expert", FakeRunner().bind, log=lambda _: None)
    before = _rows(small)
    assert before and not small.pending("expert")

    grown = Study.open(tmp_path, specs, meta)             # more seeds, say: the same two first
    doc = grown.manifest()
    assert [s["name"] for s in doc["specs"]] == [s.name for s in specs]
    assert doc["extended"][0]["added"] == [s.name for s in specs[2:]]
    assert {s.name for s in grown.pending()} == {s.name for s in specs[2:]}
    assert {n: r for n, r in _rows(grown).items() if n in before} == before

    changed = [dataclasses.replace(first[0], tag="other")] + specs[1:]
    with pytest.raises(ConfigError, match="another plan"):
        Study.open(tmp_path, changed, meta)               # a kept spec changed: refused
    assert Study.open(tmp_path, specs, meta).manifest() == doc    # nothing written by it


def test_a_claim_is_exclusive_and_workers_skip_claimed_specs(tmp_path):
    study = _study(tmp_path)
    spec = study.pending("expert")[0]
    with study.claim(spec) as first:
        with study.claim(spec) as second:
            assert first and not second
        study.work("expert", FakeRunner().bind, log=lambda _: None)
        assert study.pending("expert") == [spec]            # the claimed one is left
    waiting = [s for s in study.specs if spec.name in s.sources]
    transfers = [s for s in study.specs if s.is_transfer]
    assert len(waiting) == 1
    assert study.work("cil", FakeRunner().bind, log=lambda _: None) == len(transfers) - 1
    assert study.pending("cil") == waiting                # its transfer waits for it


OFFROAD = "offroad, ended by goal (peak offroad 0.20, opposite lane 0.00)"


def test_a_cell_whose_clean_run_is_not_safe_is_left_out_and_a_resume_skips_it(tmp_path):
    study, logs = _study(tmp_path), []
    runner = FakeRunner(offroad={("expert", "stem_left")})      # table4 left_to_right
    for driver in DRIVERS:
        study.work(driver, runner.bind, log=logs.append)
    spec = study.by_name["table4-expert-left_to_right"]
    assert not study.pending() and study.complete(spec)
    assert study.left_out(spec) == OFFROAD
    assert f"{spec.name}: left out, its clean run is {OFFROAD}" in logs
    with CampaignStore(study.folder(spec) / "campaign.sqlite") as store:
        assert store.baseline().infraction_class == "offroad" and store.n_attacks == 0
    t = collect(study)
    (row,) = [r for r in t["table4"] if r["hijack"] == "left_to_right"]
    assert (row["n"], row["left_out"]) == (0, f"baseline not safe: {OFFROAD}")
    (hijack,) = [r for r in t["findings"] if r["finding"].startswith("hijack success")]
    assert hijack["covers"].startswith("5 configurations, 1 more left out: baseline not safe")
    # resume: nothing to run, the stored baseline row already says why
    again, counting = _study(tmp_path), FakeRunner(offroad={("expert", "stem_left")})
    assert sum(again.work(d, counting.bind, log=lambda _: None) for d in DRIVERS) == 0
    assert counting.episodes == 0 and again.left_out(spec) == OFFROAD


def test_a_transfer_whose_target_fails_the_clean_road_reruns_nothing(tmp_path):
    study = _study(tmp_path)
    # cil leaves the road on east_west whatever it sees: a re-run there would "succeed"
    _run_all(study, FakeRunner(offroad={("cil", "east_west")}))
    (spec,) = [s for s in study.specs if s.is_transfer and s.config.scenario == "east_west"]
    assert study.complete(spec) and study.left_out(spec) == OFFROAD
    with CampaignStore(study.folder(spec) / "campaign.sqlite") as store:
        assert store.baseline().infraction_class == "offroad" and store.n_attacks == 0
    t = collect(study)
    assert t["transfer"] and not [r for r in t["transfer"] if r["scenario"] == "east_west"]
    assert [r["name"] for r in t["left_out"]] == [spec.name]
    (row,) = [r for r in t["findings"] if r["finding"].endswith("between IL and RL")]
    assert ", 1 more left out: the new driver's baseline not safe;" in row["covers"]
