"""Transfer: the top attacks found against one driver, re-run closed loop against another.

One folder per problem (town, scenario, region; plan.py): a CampaignStore whose baseline is
the new driver on the clean road and whose attack rows are the re-runs, in a fixed order:
for each source campaign (plan order) its ``top_k`` attacks, successful ones first, then by
objective. Each is read back from its bag's metadata (replay.rerun_job: scenario, seed,
pattern, region, patch, route-command override), with the driver swapped. Resumable like a
campaign: row i is job i, the jobs are a pure function of the (complete) source stores, and
a bag without a row is re-run.

A clean run that is not goal + safe leaves its cell out (``unsafe_baseline``): a source
campaign with one gives no attacks to re-run, and a transfer whose new driver fails the
clean road re-runs nothing (its failures would read as transferred attacks).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

from ..attack.campaign import EpisodeRunner
from ..attack.rerun import RerunJob, rerun_job
from ..attack.store import CampaignStore, EpisodeRecord
from ..attack.success import baseline_problem, succeeded
from ..errors import AdverseError, ConfigError
from ..patterns.families import Pattern
from .plan import Spec

STORE = "campaign.sqlite"
# What a row keeps of the world's episode summary.
SUMMARY_FIELDS = ("infraction_class", "termination", "frames", "max_opposite_lane",
                  "max_offroad", "collision_intensity", "wall_s", "exit_arm", "route_exit_arm")


def unsafe_baseline(store: CampaignStore) -> str | None:
    """Why a stored baseline (one per attack region) is not goal + safe
    (success.baseline_problem), None when every one is or none ran yet."""
    for rec in store.episodes():
        why = rec.role == "baseline" and baseline_problem(rec)
        if why:
            return why
    return None


def ranked(records: list[EpisodeRecord], k: int) -> list[EpisodeRecord]:
    """The k attacks a transfer re-runs: successful first, then by objective (high first),
    then by index."""
    def key(r: EpisodeRecord):
        obj = r.objective if r.objective is not None and math.isfinite(r.objective) else -math.inf
        return (not r.success, -obj, r.index)
    return sorted(records, key=key)[:k]


@dataclass(frozen=True)
class TransferJob:
    """One re-run: the source campaign's name, its attack record, and the rerun plan."""

    source: str
    record: EpisodeRecord
    rerun: RerunJob


def picks(spec: Spec, source_folders: dict[str, Path]) -> list[tuple[str, EpisodeRecord, Path]]:
    """(source name, attack record, its bag) of each re-run of ``spec``, in order (the
    sources must be complete)."""
    out = []
    for name in spec.sources:
        db = Path(source_folders[name]) / STORE
        if not db.is_file():
            raise ConfigError(f"transfer {spec.name}: source campaign {name} has no store yet")
        try:
            with CampaignStore(db) as store:
                if unsafe_baseline(store):        # left out: nothing of it to re-run
                    continue
                out += [(name, r, store.bag_file(r)) for r in ranked(store.attacks(), spec.top_k)]
        except AdverseError as e:
            raise ConfigError(f"transfer {spec.name}: source campaign {name}: {e}") from None
    return out


def transfer_jobs(spec: Spec, source_folders: dict[str, Path]) -> list[TransferJob]:
    """The re-runs of ``spec`` in order, each read back from its source bag."""
    return [TransferJob(name, r, rerun_job(bag, spec.driver, r.objective))
            for name, r, bag in picks(spec, source_folders)]


class Transfer:
    """One transfer folder; ``run(runner_for)`` is resumable. runner_for(cfg) returns the
    EpisodeRunner set to drive that config's episodes."""

    def __init__(self, spec: Spec, folder: str | Path, source_folders: dict[str, Path]):
        self.spec, self.sources = spec, source_folders
        self.out = Path(folder)
        self.store = CampaignStore(self.out / STORE)
        self.store.ensure_config({"transfer": True, "driver": spec.driver,
                                  "sources": list(spec.sources), "top_k": spec.top_k,
                                  "town": spec.config.town, "scenario": spec.config.scenario,
                                  "weather": spec.config.weather, "region": spec.config.regions[0],
                                  "patch_m": spec.config.patch_m})

    def _record(self, role: str, summary: dict, bag: Path, **row) -> None:
        self.store.add_episode(role, bag_path=bag, **row,
                               **{k: summary.get(k) for k in SUMMARY_FIELDS})

    def run(self, runner_for) -> int:
        """Run what is missing; returns the number of re-runs in the store. None run when the
        new driver's clean run is not goal + safe."""
        cfg = self.spec.config
        self.store.reconcile(self.out / "bags")
        if self.store.baseline() is None:
            bag = self._bag("baseline")
            meta = {**asdict(cfg), "region": cfg.regions[0], "role": "baseline",
                    "pattern": Pattern.empty().to_dict(), "command_override": 0}
            runner: EpisodeRunner = runner_for(cfg)
            s = runner.run(Pattern.empty(), bag, meta, 0, region=cfg.regions[0])
            self._record("baseline", s, bag, region=cfg.regions[0])
        if unsafe_baseline(self.store):
            return self.store.n_attacks
        jobs = transfer_jobs(self.spec, self.sources)
        for i in range(self.store.n_attacks, len(jobs)):
            job = jobs[i].rerun
            bag = self._bag(f"attack_{i:04d}")
            meta = {**job.metadata, "driver": self.spec.driver, "role": "attack",
                    "rerun_of": str(job.bag)}
            s = runner_for(job.config).run(job.pattern, bag, meta, job.command_override,
                                           region=job.config.regions[0])
            self._record("attack", s, bag, index=i, parameters=jobs[i].record.parameters,
                         pattern=job.pattern.to_dict(), region=job.config.regions[0],
                         succeeded=succeeded(job.config, s))
        return self.store.n_attacks

    def _bag(self, name: str) -> Path:
        bag = self.out / "bags" / f"{name}.mcap"
        bag.unlink(missing_ok=True)            # a bag with no row: re-run it
        return bag
