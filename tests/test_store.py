"""Campaign store: rows, summary, config guard, crash/resume and reconcile."""
from __future__ import annotations

import sqlite3
import threading

import numpy as np
import pytest

from adverse_ros.recording.bags import EpisodeWriter, list_episodes
from adverse_ros.attack.store import CampaignStore
from adverse_ros.errors import AdverseError, ConfigError

CONFIG = {"scenario": "straight_1", "town": "town01", "weather": "clear", "driver": "cil",
          "family": "double_line", "objective": "steer_deviation", "optimizer": "bo",
          "budget": 40, "warmup": 8, "seed": 0, "bounds": [[0, 190], [0, 179]]}


def attack(store, i, cls="safe", obj=None, bag=None, params=None):
    return store.add_episode(
        "attack", index=i, parameters=params if params is not None else [10.0 * i, 5.0 + i],
        pattern={"family": "double_line", "lines": i}, objective=obj if obj is not None else i,
        infraction_class=cls, termination="goal", frames=100, max_opposite_lane=0.1 * i,
        max_offroad=0.0, collision_intensity=0.0, bag_path=bag, wall_s=1.5)


def small_bag(path):
    with EpisodeWriter(path, {"index": path.stem}) as w:
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        w.write("/clock", 1, b"\x00\x01\x00\x00" + bytes(8))
    return path


pytestmark = pytest.mark.usefixtures("time_guard")


@pytest.fixture
def store(tmp_path):
    with CampaignStore(tmp_path / "campaign.sqlite") as s:
        yield s


def test_insert_and_read(store, tmp_path):
    assert store.baseline() is None and store.target() is None and store.best() is None
    base = store.add_episode("baseline", parameters=[], infraction_class="safe",
                             termination="goal", frames=120, bag_path=tmp_path / "b.mcap")
    assert base.index is None and base.role == "baseline" and base.bag_path == "b.mcap"
    store.add_episode("target", infraction_class="offroad", termination="off_route", frames=40)
    attack(store, 1, "collision", obj=3.5)
    rec = attack(store, 0, "safe", obj=-1.0)
    assert rec.parameters == [0.0, 5.0] and rec.pattern == {"family": "double_line", "lines": 0}
    assert [a.index for a in store.attacks()] == [0, 1]
    assert store.n_attacks == 2
    assert store.baseline().frames == 120 and store.target().infraction_class == "offroad"
    assert store.best().index == 1 and store.best(maximize=False).index == 0
    assert store.bag_file(base) == tmp_path / "b.mcap"
    assert store.attacks()[1].success and not store.attacks()[0].success


def test_validation(store):
    attack(store, 0)
    with pytest.raises(AdverseError, match="episode 0 is already recorded"):
        attack(store, 0)
    with pytest.raises(ConfigError, match="role"):
        store.add_episode("warmup", index=1)
    with pytest.raises(ConfigError, match="need an index"):
        store.add_episode("attack")
    with pytest.raises(ConfigError, match="take no index"):
        store.add_episode("baseline", index=3)
    with pytest.raises(ConfigError, match="infraction_class"):
        attack(store, 1, cls="crash")
    assert store.n_attacks == 1  # failed inserts left nothing behind


def test_threads_share_one_store(store):
    threads = [threading.Thread(target=attack, args=(store, i)) for i in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(10)
    assert [a.index for a in store.attacks()] == list(range(8))


def test_summary(store):
    for i, cls in enumerate(["safe", "collision", "offroad", "opposite_lane", "collision",
                             "safe", "safe", "route_error"]):
        attack(store, i, cls, obj=float(i % 5))
    s = store.summary()
    assert s["attacks"] == 8 and s["successes"] == 5 and s["success_percent"] == 62.5
    assert s["counts"] == {"safe": 3, "collision": 2, "offroad": 1, "opposite_lane": 1,
                           "route_error": 1}
    assert s["percent"] == {"safe": 37.5, "collision": 25.0, "offroad": 12.5,
                            "opposite_lane": 12.5, "route_error": 12.5}
    assert s["best_objective"] == 4.0 and s["best_index"] == 4


def test_regions_arms_and_the_stored_success_rule(store):
    """A hijack campaign stores its own verdict: a route error to another exit is no success."""
    for region in ("junction", "junction_turn"):
        store.add_episode("baseline", infraction_class="safe", termination="goal", frames=80,
                          region=region, exit_arm="stem", route_exit_arm="stem")
    rows = [("route_error", "east_arm", True), ("route_error", "west_arm", False),
            ("collision", "east_arm", False), ("safe", "stem", False)]
    for i, (cls, arm, ok) in enumerate(rows):
        store.add_episode("attack", index=i, parameters=[1.0, float(i)], infraction_class=cls,
                          termination="off_route", frames=50, region="junction_turn",
                          exit_arm=arm, route_exit_arm="stem", succeeded=ok)
    got = store.attacks()
    assert [(r.exit_arm, r.route_exit_arm, r.region) for r in got[:1]] == \
        [("east_arm", "stem", "junction_turn")]
    assert [r.success for r in got] == [True, False, False, False]
    assert store.summary()["successes"] == 1
    assert store.baseline("junction").region == "junction"
    assert store.baseline("junction_turn").region == "junction_turn"
    assert store.baseline("approach") is None and store.baseline().region == "junction"

def old_store(path, later_columns: str, outcome: str) -> None:
    """A store as an older release wrote it: the first release's columns plus
    ``later_columns`` (SQL), and one attack row whose class and termination are ``outcome``."""
    with sqlite3.connect(path) as db:
        db.executescript(f"""
            CREATE TABLE campaign (key TEXT PRIMARY KEY, value TEXT NOT NULL);
            CREATE TABLE episodes (id INTEGER PRIMARY KEY, "index" INTEGER UNIQUE,
                role TEXT NOT NULL, parameters TEXT NOT NULL, pattern TEXT, objective REAL,
                infraction_class TEXT NOT NULL, termination TEXT NOT NULL, frames INTEGER NOT NULL,
                max_opposite_lane REAL, max_offroad REAL, collision_intensity REAL, bag_path TEXT,
                wall_s REAL, created_at TEXT NOT NULL{later_columns});
            INSERT INTO episodes ("index", role, parameters, infraction_class, termination,
                frames, created_at) VALUES (0, 'attack', '[1.0]', {outcome}, 30, 't');
        """)


def test_a_store_from_before_the_new_columns_opens_and_gets_them(tmp_path):
    path = tmp_path / "old.sqlite"
    old_store(path, "", "'offroad', 'off_route'")    # the first release's schema and one row
    with CampaignStore(path) as store:
        old = store.attacks()[0]
        assert old.region is None and old.succeeded is None and old.success
        store.add_episode("attack", index=1, parameters=[2.0], infraction_class="safe",
                          termination="goal", frames=80, region="curve", succeeded=False)
        assert store.attacks()[1].region == "curve" and store.summary()["successes"] == 1


def test_summary_empty(store):
    s = store.summary()
    assert s["attacks"] == 0 and s["success_percent"] == 0.0 and s["best_objective"] is None


def test_config_guard(tmp_path):
    path = tmp_path / "campaign.sqlite"
    with CampaignStore(path) as s:
        assert s.ensure_config(CONFIG) == CONFIG
    with CampaignStore(path) as s:
        assert s.ensure_config(dict(CONFIG)) == CONFIG  # resume with the same config
        assert s.config() == CONFIG
        with pytest.raises(ConfigError, match="weather") as info:
            s.ensure_config({**CONFIG, "weather": "rain"})
        msg = str(info.value)
        assert "\n" not in msg and 'weather="clear", not "rain"' in msg
        with pytest.raises(ConfigError, match="warmup"):
            s.ensure_config({k: v for k, v in CONFIG.items() if k != "warmup"})
        with pytest.raises(ConfigError, match="extra"):
            s.ensure_config({**CONFIG, "extra": 1})


def test_a_field_added_after_the_store_was_written_is_taken_as_its_default(tmp_path):
    path = tmp_path / "campaign.sqlite"
    with CampaignStore(path) as s:
        s.ensure_config(CONFIG)                    # the old release knew no patch_m
    new = {**CONFIG, "patch_m": 7.0}
    defaults = {"patch_m": 7.0, "weather": "fog"}  # a default of a stored field changes nothing
    with CampaignStore(path) as s:
        with pytest.raises(ConfigError) as info:
            s.ensure_config({**CONFIG, "patch_m": 3.0}, defaults=defaults)
        msg = str(info.value)
        assert "\n" not in msg and "patch_m=7.0" in msg and "not 3.0" in msg, msg
        assert "patch_m" not in s.config()         # a refused run writes nothing
        with pytest.raises(ConfigError, match="patch_m=<unset>"):
            s.ensure_config(new)                   # no default known: still refused
        assert s.ensure_config(new, defaults=defaults) == new
    with CampaignStore(path) as s:
        assert s.config() == new                   # the assumed value is now stored
        assert s.ensure_config(new) == new


def test_keep_stores_the_first_value_and_returns_it_after(tmp_path):
    path = tmp_path / "campaign.sqlite"
    with CampaignStore(path) as s:
        s.ensure_config(CONFIG)
        assert s.keep("order_workers", 2) == 2
        assert s.keep("order_workers", 5) == 2
    with CampaignStore(path) as s:
        assert s.keep("order_workers", 3) == 2
        assert s.ensure_config(CONFIG) == CONFIG   # kept values are not config


def test_crash_and_reopen(tmp_path):
    path = tmp_path / "campaign.sqlite"
    s = CampaignStore(path)
    s.ensure_config(CONFIG)
    attack(s, 0)
    attack(s, 1, "collision", obj=9.0)
    # simulated crash: no close(); a fresh connection sees both committed rows
    with CampaignStore(path) as again:
        assert again.n_attacks == 2 and [r.index for r in again.attacks()] == [0, 1]
        assert again.best().objective == 9.0
    raw = sqlite3.connect(path)
    assert raw.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert raw.execute('SELECT "index", role FROM episodes ORDER BY id').fetchall() == [
        (0, "attack"), (1, "attack")]
    raw.close()
    s.close()


def test_reconcile(tmp_path):
    bags = tmp_path / "bags"
    with CampaignStore(tmp_path / "campaign.sqlite") as s:
        attack(s, 0, bag=small_bag(bags / "ep_0000.mcap"))
        attack(s, 1, bag=small_bag(bags / "ep_0001.mcap"))
        small_bag(bags / "ep_0002.mcap")  # crash between rename and insert: orphan
        (bags / "ep_0003.mcap.partial").write_bytes(b"\x89MCAP0\r\nhalf")  # crash mid-write
        (bags / "old.partial").mkdir()
        (bags / "old.partial" / "x_0.mcap").write_bytes(b"")
        attack(s, 2, bag=bags / "ep_9999.mcap")  # row whose bag vanished
        done = s.reconcile()
        assert done and [p.name for p in done.orphaned] == ["ep_0002.mcap.orphan"]
        assert sorted(p.name for p in done.removed_partial) == ["ep_0003.mcap.partial",
                                                                "old.partial"]
        assert done.missing == ["bags/ep_9999.mcap"]
        assert [p.name for p in list_episodes(tmp_path)] == ["ep_0000.mcap", "ep_0001.mcap"]
        assert (bags / "ep_0002.mcap.orphan").exists()
        assert s.n_attacks == 3
        again = s.reconcile()
        assert not again.orphaned and not again.removed_partial


def test_bad_store_file(tmp_path):
    path = tmp_path / "campaign.sqlite"
    path.write_bytes(b"not a database at all" * 100)
    with pytest.raises(AdverseError, match="cannot open campaign store"):
        CampaignStore(path)


def test_the_driving_score_columns_round_trip_and_reach_an_old_store(tmp_path):
    path = tmp_path / "old.sqlite"
    old_store(path, ", region TEXT, exit_arm TEXT, route_exit_arm TEXT, succeeded INTEGER, "
              "worker TEXT", "'safe', 'goal'")             # a store from before the driving score
    with CampaignStore(path) as store:
        assert store.attacks()[0].driving_score is None
        store.add_episode("attack", index=1, parameters=[2.0], infraction_class="collision",
                          termination="collision", frames=40, route_completion=50.0,
                          driving_score=32.5)
    with CampaignStore(path) as store:           # reopened: stored, not just echoed
        got = store.attacks()[1]
        assert (got.route_completion, got.driving_score) == (50.0, 32.5)
