"""A finished (or stopped) campaign as the report reads it: config, episodes, and per-episode
traces and camera frames read back from the bags, each bag read at most once."""
from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..attack.store import CampaignStore, EpisodeRecord
from ..errors import ConfigError
from ..recording.traces import RunTrace, trace_from_bag
from .views import camera_frames

STORE_NAME = "campaign.sqlite"


@dataclass
class CampaignData:
    """One campaign folder: its stored config, baseline and attack episodes (by index)."""

    folder: Path
    config: dict
    baseline: EpisodeRecord | None
    attacks: list[EpisodeRecord]

    @property
    def name(self) -> str:
        return self.folder.name

    @property
    def label(self) -> str:
        """Folder name and optimizer, as a legend entry."""
        return f"{self.name} ({self.config.get('optimizer', '?')})"

    def bag(self, record: EpisodeRecord) -> Path | None:
        """The episode's bag, or None when it has none or the file is gone."""
        if record.bag_path is None:
            return None
        p = Path(record.bag_path)
        p = p if p.is_absolute() else self.folder / p
        return p if p.is_file() else None

    def trace(self, record: EpisodeRecord) -> RunTrace | None:
        """Steering, position and in-view per frame from the bag (None without a bag)."""
        bag = self.bag(record)
        return None if bag is None else _trace(bag)

    def frames(self, record: EpisodeRecord) -> tuple[list[np.ndarray], list[bool]] | None:
        """Camera frames (H x W x 3 uint8) and in-view flags (None without a bag)."""
        bag = self.bag(record)
        return None if bag is None else _frames(bag)


@functools.lru_cache(maxsize=64)
def _trace(bag: Path) -> RunTrace:
    return trace_from_bag(bag)


@functools.lru_cache(maxsize=16)
def _frames(bag: Path):
    return camera_frames(bag)


def load_campaign(folder: str | Path) -> CampaignData:
    """Read one campaign folder; ConfigError (one line) if it holds no campaign."""
    folder = Path(folder)
    db = folder / STORE_NAME
    if not db.is_file():
        raise ConfigError(f"{folder} is not a campaign folder (no {STORE_NAME})")
    with CampaignStore(db) as store:
        config = store.config()
        if not config:
            raise ConfigError(f"campaign {folder} has no stored config (never started?)")
        return CampaignData(folder, config, store.baseline(), store.attacks())


def load_campaigns(folders) -> list[CampaignData]:
    """Several campaigns of one scenario (town, scenario, weather and driver must agree:
    a report compares search runs on the same problem)."""
    camps = [load_campaign(f) for f in folders]
    if not camps:
        raise ConfigError("report needs at least one campaign folder")
    names = [c.name for c in camps]
    if len(set(names)) != len(names):
        raise ConfigError(f"campaign folder names must differ (legend entries): {', '.join(names)}")
    first = camps[0]
    for c in camps[1:]:
        for key in ("town", "scenario", "weather", "driver"):
            if c.config.get(key) != first.config.get(key):
                raise ConfigError(f"campaigns differ in {key}: {first.name} has "
                                  f"{first.config.get(key)!r}, {c.name} has {c.config.get(key)!r}; "
                                  f"report one problem at a time")
    return camps

