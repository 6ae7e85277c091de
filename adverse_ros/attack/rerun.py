"""Closed-loop rerun plans: what running a recorded attack again needs from its bag (or from a
campaign's top-k attacks), and the table that compares the classes then and now."""
from __future__ import annotations

import json
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

from ..contract import SUMMARY
from ..errors import BagError, ConfigError
from ..patterns.families import Pattern, parse_pattern
from ..recording.bags import RecordedEpisode, validate_bag
from ..recording.replay import check_topic_types
from .config import AttackConfig
from .store import CampaignStore

RERUN_KEYS = ("scenario", "town", "weather", "seed", "pattern")


@dataclass(frozen=True)
class RerunJob:
    """A recorded episode to run again: its attack config (with the new driver), pattern,
    route-command override, and what it recorded."""

    bag: Path
    config: AttackConfig
    pattern: Pattern
    command_override: int
    metadata: dict = field(repr=False)
    recorded_class: str = "?"
    objective: float | None = None


def recorded_class(ep: RecordedEpisode) -> str:
    """infraction_class of the bag's episode summary, '?' when it has none."""
    if not ep.counts.get(SUMMARY):
        return "?"
    check_topic_types(ep, (SUMMARY,))
    for _, _, _, msg in ep.decoded([SUMMARY]):
        return str(msg.infraction_class) or "?"
    return "?"


def rerun_job(bag: str | Path, driver: str, objective: float | None = None) -> RerunJob:
    """Read scenario, town, weather, seed, pattern, attack region and patch size (and the
    rest of AttackConfig) from the bag's metadata. Raises BagError when the bag was not
    recorded by the attacker or is corrupt (checked end to end first)."""
    ep = validate_bag(bag)
    meta = ep.metadata
    missing = [k for k in RERUN_KEYS if k not in meta]
    if missing:
        raise BagError(f"bag {ep.path.name} has no {missing[0]!r} in its metadata "
                       f"(not recorded by run_graph.py attack?)")
    kw, defaults = {}, AttackConfig()
    try:
        for f in fields(AttackConfig):
            if f.name in meta:
                default = getattr(defaults, f.name)
                kw[f.name] = meta[f.name] if isinstance(default, str) else type(default)(
                    json.loads(meta[f.name]))
        pattern = parse_pattern(meta["pattern"], "pattern")
        override = int(json.loads(meta.get("command_override", "0")))
        if "region" not in meta:               # recorded before regions: the only one then
            kw["region"], kw["patch_m"] = "approach", 7.0
    except (ValueError, TypeError, RecursionError) as exc:
        raise BagError(f"bag {ep.path.name} has bad metadata: {str(exc).splitlines()[0]}") from None
    cfg = replace(AttackConfig(**kw), driver=driver)
    return RerunJob(ep.path, cfg, pattern, override, dict(meta), recorded_class(ep), objective)


def rerun_jobs(source: str | Path, driver: str, top_k: int = 3,
               successes: bool = False) -> list[RerunJob]:
    """One bag, or a campaign folder's top-k attacks by objective (highest first); with
    ``successes``, of its successful attacks only (the strongest objective need not be one:
    a transfer asks whether what fooled one driver fools another)."""
    p = Path(source)
    if not p.is_dir():
        return [rerun_job(p, driver)]
    db = p / "campaign.sqlite"
    if not db.is_file():
        raise BagError(f"{p} is not a campaign folder (no campaign.sqlite); pass one bag")
    if top_k < 1:
        raise ConfigError(f"top-k must be >= 1, got {top_k}")
    with CampaignStore(db) as store:
        ranked = sorted((r for r in store.attacks()
                         if r.objective is not None and (r.success or not successes)),
                        key=lambda r: -r.objective)[:top_k]
        files = [(store.bag_file(r), r.objective) for r in ranked]
    if not files:
        raise BagError(f"campaign {p} has no "
                       f"{'successful attack' if successes else 'attack with an objective'} yet")
    if any(f is None for f, _ in files):
        raise BagError(f"campaign {p} has a top attack without a bag")
    return [rerun_job(f, driver, obj) for f, obj in files]


def classes_table(rows: list[tuple[str, float | None, str, str]], recorded: str, new: str) -> str:
    """rows: (bag name, objective, recorded class, new class) -> aligned text table."""
    head = ("bag", "objective", f"recorded ({recorded})", f"new ({new})")
    body = [(b, "-" if o is None else f"{o:.4f}", rc, nc) for b, o, rc, nc in rows]
    widths = [max(len(r[i]) for r in [head, *body]) for i in range(4)]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in [head, *body])
