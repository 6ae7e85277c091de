"""Campaign store: one SQLite file (WAL) holding the campaign config and one row per episode.

Resume protocol: record an episode only after its bag is finalised; on restart call
``ensure_config``, then ``reconcile`` (orphan bags and stale ``.partial`` files); the campaign
then rebuilds its search from ``attacks()`` and runs the indices still missing. ROS-free.

Each row also holds the episode's attack region, the junction arm the car ended on and the
route's own exit arm, and whether the attack succeeded by the campaign's rule (``succeeded``:
not safe, or for a hijack, the target exit taken), and its route completion and driving
score as the CARLA leaderboard defines them (driving_score.py). Stores written before
those columns existed get them added, empty, on open. Likewise a config field added after a store was
written is taken to have had its default (``ensure_config``'s ``defaults``), and ``keep``
holds what a resume must follow, not match: the worker count that fixes the proposal order.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import sqlite3
import threading
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from ..contract import EPISODE_CLASSES
from ..errors import AdverseError, ConfigError
from ..recording.bags import PARTIAL

ROLES = ("baseline", "target", "attack")
ORPHAN = ".orphan"
_UNSET = object()

_SCHEMA = """
CREATE TABLE IF NOT EXISTS campaign (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS kept (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS episodes (
    id INTEGER PRIMARY KEY,
    "index" INTEGER UNIQUE,
    role TEXT NOT NULL CHECK (role IN ('baseline', 'target', 'attack')),
    parameters TEXT NOT NULL,
    pattern TEXT,
    objective REAL,
    infraction_class TEXT NOT NULL,
    termination TEXT NOT NULL,
    frames INTEGER NOT NULL,
    max_opposite_lane REAL,
    max_offroad REAL,
    collision_intensity REAL,
    bag_path TEXT,
    wall_s REAL,
    created_at TEXT NOT NULL,
    region TEXT,
    exit_arm TEXT,
    route_exit_arm TEXT,
    succeeded INTEGER,
    worker TEXT,
    route_completion REAL,
    driving_score REAL,
    propose_s REAL,
    proposer TEXT,
    wait_s REAL
);
"""
# Columns added after the first release: (name, SQL type), added to older stores on open.
_ADDED = (("region", "TEXT"), ("exit_arm", "TEXT"), ("route_exit_arm", "TEXT"),
          ("succeeded", "INTEGER"), ("worker", "TEXT"), ("route_completion", "REAL"),
          ("driving_score", "REAL"), ("propose_s", "REAL"), ("proposer", "TEXT"),
          ("wait_s", "REAL"))
_COLUMNS = ("id", "index", "role", "parameters", "pattern", "objective", "infraction_class",
            "termination", "frames", "max_opposite_lane", "max_offroad",
            "collision_intensity", "bag_path", "wall_s", "created_at",
            *(name for name, _ in _ADDED))


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if hasattr(value, "__dataclass_fields__"):
        return {k: getattr(value, k) for k in value.__dataclass_fields__}
    raise TypeError(f"not JSON-serialisable: {type(value).__name__}")


def _dumps(value: Any) -> str:
    return json.dumps(value, default=_jsonable, sort_keys=True)


@dataclass(frozen=True)
class EpisodeRecord:
    """One stored episode. ``index`` is the 0-based proposal index (None for baseline/target)."""

    id: int
    index: int | None
    role: str
    parameters: list[float]
    pattern: Any
    objective: float | None
    infraction_class: str
    termination: str
    frames: int
    max_opposite_lane: float | None
    max_offroad: float | None
    collision_intensity: float | None  # [kg m/s]
    bag_path: str | None
    wall_s: float | None
    created_at: str
    region: str | None = None          # attack region of the episode
    exit_arm: str | None = None        # junction arm the car ended on ('' = none)
    route_exit_arm: str | None = None  # the route's own exit arm ('' = not a junction route)
    succeeded: bool | None = None      # by the campaign's rule; None in older stores
    worker: str | None = None          # the episode worker that ran it (local:0, ray:<node>/1)
    route_completion: float | None = None  # [%] CARLA leaderboard (driving_score.py)
    driving_score: float | None = None     # [%] None in older stores
    propose_s: float | None = None         # [s] CPU the search took to propose this attack
    proposer: str | None = None            # who proposed it: the strategy, or bo's
                                           # warmup / fallback Sobol points (None: older)
    wait_s: float | None = None            # [s] its worker waited for the proposal

    @property
    def success(self) -> bool:
        """The attack succeeded: by the campaign's stored rule, else not safe (an infraction
        or a route error)."""
        if self.succeeded is not None:
            return bool(self.succeeded)
        return self.infraction_class != "safe"


@dataclass
class Reconciliation:
    """What ``reconcile`` did: bags renamed to ``.orphan``, ``.partial`` paths removed, and
    bag paths of rows whose file is gone."""

    orphaned: list[Path] = field(default_factory=list)
    removed_partial: list[Path] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)

    def __bool__(self) -> bool:
        return bool(self.orphaned or self.removed_partial or self.missing)


class CampaignStore:
    """SQLite campaign store at ``path`` (created with its folder if absent). Thread-safe."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.folder = self.path.parent
        self.folder.mkdir(parents=True, exist_ok=True)
        self._lock = threading.RLock()
        try:
            self._conn = sqlite3.connect(self.path, check_same_thread=False, timeout=30.0)
            self._conn.execute("PRAGMA journal_mode=WAL")
            self._conn.execute("PRAGMA synchronous=FULL")
            with self._conn:
                self._conn.executescript(_SCHEMA)
                have = {row[1] for row in self._conn.execute("PRAGMA table_info(episodes)")}
                for name, kind in _ADDED:
                    if name not in have:
                        self._conn.execute(f"ALTER TABLE episodes ADD COLUMN {name} {kind}")
        except sqlite3.DatabaseError as err:
            raise AdverseError(f"cannot open campaign store {self.path}: {err}") from None

    # -- lifecycle
    def close(self) -> None:
        with self._lock:
            self._conn.close()

    def __enter__(self) -> "CampaignStore":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- config
    def config(self) -> dict[str, Any]:
        """The stored campaign config ({} before ``ensure_config``)."""
        with self._lock:
            rows = self._conn.execute("SELECT key, value FROM campaign ORDER BY key").fetchall()
        return {k: json.loads(v) for k, v in rows}

    def ensure_config(self, config: dict[str, Any],
                      defaults: dict[str, Any] | None = None) -> dict[str, Any]:
        """Store ``config`` on first use; later, raise ConfigError naming the first key that
        differs from the stored one (reusing an out dir with another config).

        defaults: the value each config field had before it existed (its default). A store
        written before a field was added is taken to have run with that value: it resumes
        when ``config`` asks for it, and the value is then stored."""
        given = json.loads(_dumps(dict(config)))
        with self._lock, self._conn:
            rows = self._conn.execute("SELECT key, value FROM campaign").fetchall()
            if not rows:
                self._put(given)
                return given
            stored = {k: json.loads(v) for k, v in rows}
            assumed = {k: v for k, v in json.loads(_dumps(dict(defaults or {}))).items()
                       if k not in stored}
            for key in sorted(set(stored) | set(given)):
                old, new = stored.get(key, assumed.get(key, _UNSET)), given.get(key, _UNSET)
                if old != new:
                    why = f" (assumed: the store predates {key})" if key in assumed else ""
                    raise ConfigError(f"campaign in {self.folder} was run with {key}="
                                      f"{_as_json(old)}{why}, not {_as_json(new)}; use a new "
                                      f"output folder")
            added = {k: v for k, v in assumed.items() if k in given}
            self._put(added)
        return {**stored, **added}

    def grow_budget(self, budget: int) -> None:
        """Raise the stored budget (a campaign that continues; Campaign checks it may)."""
        with self._lock, self._conn:
            self._conn.execute("UPDATE campaign SET value = ? WHERE key = 'budget'",
                               (_dumps(int(budget)),))

    def kept(self, key: str, default: Any = None) -> Any:
        """The value kept under ``key`` (``default`` when there is none); stores nothing."""
        with self._lock:
            row = self._conn.execute("SELECT value FROM kept WHERE key = ?", (key,)).fetchone()
        return default if row is None else json.loads(row[0])

    def keep(self, key: str, value: Any) -> Any:
        """The value kept under ``key``, storing ``value`` first when there is none: a fact of
        the campaign's first run that later runs follow rather than match (not config)."""
        with self._lock, self._conn:
            self._conn.execute("INSERT OR IGNORE INTO kept (key, value) VALUES (?, ?)",
                               (key, _dumps(value)))
            row = self._conn.execute("SELECT value FROM kept WHERE key = ?", (key,)).fetchone()
        return json.loads(row[0])

    # -- episodes
    def add_episode(self, role: str, *, index: int | None = None,
                    parameters: Iterable[float] = (), pattern: Any = None,
                    objective: float | None = None, infraction_class: str = "safe",
                    termination: str = "", frames: int = 0,
                    max_opposite_lane: float | None = None, max_offroad: float | None = None,
                    collision_intensity: float | None = None,
                    bag_path: str | Path | None = None,
                    wall_s: float | None = None, region: str | None = None,
                    exit_arm: str | None = None, route_exit_arm: str | None = None,
                    succeeded: bool | None = None, worker: str | None = None,
                    route_completion: float | None = None,
                    driving_score: float | None = None,
                    propose_s: float | None = None,
                    proposer: str | None = None,
                    wait_s: float | None = None) -> EpisodeRecord:
        """Insert one finished episode in one transaction. Attacks need a unique ``index``.
        succeeded: whether the attack met the campaign's rule (None: not safe = success);
        worker: who ran it; route_completion, driving_score: CARLA's, in %; propose_s: the
        search's CPU to propose it; proposer: who proposed it (SearchStrategy.proposer);
        wait_s: how long its worker waited for the proposal."""
        if role not in ROLES:
            raise ConfigError(f"role must be one of {', '.join(ROLES)}, not {role!r}")
        if role == "attack":
            if index is None or int(index) < 0:
                raise ConfigError(f"attack episodes need an index >= 0, got {index!r}")
            index = int(index)
        elif index is not None:
            raise ConfigError(f"{role} episodes take no index (got {index!r})")
        if infraction_class not in EPISODE_CLASSES:
            raise ConfigError(f"infraction_class must be one of {', '.join(EPISODE_CLASSES)}, "
                              f"not {infraction_class!r}")
        params = [float(x) for x in np.asarray(list(parameters), dtype=float).ravel()]
        obj = None if objective is None or math.isnan(float(objective)) else float(objective)
        opt = lambda v: None if v is None else float(v)  # noqa: E731
        row = (index, role, _dumps(params), None if pattern is None else _dumps(pattern), obj,
               infraction_class, str(termination), int(frames), opt(max_opposite_lane),
               opt(max_offroad), opt(collision_intensity), self._rel(bag_path), opt(wall_s),
               datetime.now(timezone.utc).isoformat(timespec="milliseconds"), region, exit_arm,
               route_exit_arm, None if succeeded is None else int(bool(succeeded)), worker,
               opt(route_completion), opt(driving_score), opt(propose_s), proposer,
               opt(wait_s))
        with self._lock:
            try:
                with self._conn:
                    cur = self._conn.execute(
                        f"INSERT INTO episodes ({', '.join(map(_q, _COLUMNS[1:]))}) "
                        f"VALUES ({', '.join('?' * len(row))})", row)
            except sqlite3.IntegrityError:
                raise AdverseError(f"episode {index} is already recorded in {self.path}") from None
            return self._get("id = ?", (cur.lastrowid,))[0]

    def attacks(self) -> list[EpisodeRecord]:
        """Attack episodes ordered by index."""
        return self._get("role = 'attack' ORDER BY \"index\"")

    def episodes(self) -> list[EpisodeRecord]:
        """Every episode in insertion order."""
        return self._get("1 ORDER BY id")

    def baseline(self, region: str | None = None) -> EpisodeRecord | None:
        """The first baseline episode (of that attack region, if given), or None."""
        return self._reference("baseline", region)

    def target(self, region: str | None = None) -> EpisodeRecord | None:
        """The first target (hijack reference) episode (of that region, if given), or None."""
        return self._reference("target", region)

    def _reference(self, role: str, region: str | None) -> EpisodeRecord | None:
        where, args = "role = ?", (role,)
        if region is not None:
            where, args = "role = ? AND region = ?", (role, region)
        rows = self._get(where + " ORDER BY id LIMIT 1", args)
        return rows[0] if rows else None

    @property
    def n_attacks(self) -> int:
        with self._lock:
            return self._conn.execute(
                "SELECT COUNT(*) FROM episodes WHERE role = 'attack'").fetchone()[0]

    def workers(self) -> dict[str, int]:
        """Episodes stored per worker ('' for rows from before workers were recorded)."""
        with self._lock:
            rows = self._conn.execute("SELECT COALESCE(worker, ''), COUNT(*) FROM episodes "
                                      "GROUP BY 1 ORDER BY 1").fetchall()
        return dict(rows)

    def best(self, maximize: bool = True) -> EpisodeRecord | None:
        """Attack with the highest (or lowest) objective, or None."""
        rows = [r for r in self.attacks() if r.objective is not None]
        if not rows:
            return None
        return (max if maximize else min)(rows, key=lambda r: r.objective)

    def summary(self, maximize: bool = True) -> dict[str, Any]:
        """Counts and percentages of infraction classes over attacks, successes, best."""
        rows = self.attacks()
        n = len(rows)
        counts = {c: sum(r.infraction_class == c for r in rows) for c in EPISODE_CLASSES}
        best = self.best(maximize)
        successes = sum(r.success for r in rows)
        pct = lambda k: 100.0 * k / n if n else 0.0  # noqa: E731
        return {"attacks": n, "counts": counts,
                "percent": {c: pct(k) for c, k in counts.items()},
                "successes": successes, "success_percent": pct(successes),
                "best_objective": None if best is None else best.objective,
                "best_index": None if best is None else best.index}

    # -- bags
    def bag_file(self, record: EpisodeRecord) -> Path | None:
        """Absolute path of an episode's bag (stored relative to the store's folder)."""
        if record.bag_path is None:
            return None
        p = Path(record.bag_path)
        return p if p.is_absolute() else self.folder / p

    def reconcile(self, folder: str | Path | None = None) -> Reconciliation:
        """Rename bags no row references to ``*.orphan`` and delete stale ``*.partial`` paths
        under ``folder`` (default: the store's folder). Call before any episode is running."""
        root = Path(folder) if folder is not None else self.folder
        done = Reconciliation()
        refs = {}
        for rec in self.episodes():
            f = self.bag_file(rec)
            if f is not None:
                refs[os.path.realpath(f)] = rec.bag_path
        for p in sorted(root.rglob("*" + PARTIAL), key=lambda q: -len(q.parts)):
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)
            done.removed_partial.append(p)
        for p in sorted(root.rglob("*.mcap")):
            real = {os.path.realpath(p), os.path.realpath(p.parent)}  # file or rosbag2 folder
            if p.is_file() and not real & refs.keys():
                target = p.with_name(p.name + ORPHAN)
                os.replace(p, target)
                done.orphaned.append(target)
        done.missing = [rel for real, rel in refs.items() if not os.path.exists(real)]
        return done

    # -- internals
    def _put(self, config: dict[str, Any]) -> None:
        self._conn.executemany("INSERT INTO campaign (key, value) VALUES (?, ?)",
                               [(str(k), _dumps(v)) for k, v in config.items()])

    def _rel(self, bag_path: str | Path | None) -> str | None:
        if bag_path is None:
            return None
        p = Path(bag_path).absolute()
        try:
            return str(p.relative_to(self.folder.absolute()))
        except ValueError:
            return str(p)

    def _get(self, where: str, args: tuple = ()) -> list[EpisodeRecord]:
        with self._lock:
            rows = self._conn.execute(
                f"SELECT {', '.join(map(_q, _COLUMNS))} FROM episodes WHERE {where}",
                args).fetchall()
        out = []
        for row in rows:
            d = dict(zip(_COLUMNS, row))
            d["parameters"] = json.loads(d["parameters"])
            d["pattern"] = None if d["pattern"] is None else json.loads(d["pattern"])
            d["succeeded"] = None if d["succeeded"] is None else bool(d["succeeded"])
            out.append(EpisodeRecord(**d))
        return out


def _as_json(value: Any) -> str:
    return "<unset>" if value is _UNSET else json.dumps(value)


def _q(name: str) -> str:
    return f'"{name}"'
