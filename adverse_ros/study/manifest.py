"""A study folder: its manifest, the state of each campaign in it, and the worker loop.

    <out>/manifest.json          the plan (every spec), scale, drivers, weights and commit
    <out>/campaigns/<name>/      one ordinary campaign folder (or transfer folder) per spec
    <out>/claims/<name>.lock     flock held by the worker running that spec
    <out>/results/               tables, figures and the results page (results.py)

Resume: the same arguments give the same plan (plan.py), which must equal the manifest's
(another scale or driver set is a ConfigError naming the difference) or only add campaigns
to it (more seeds, say: the manifest is extended, the old campaigns keep what they hold and
the manifest lists each extension); the weights a
driver loads must be the ones the study began with. Each spec is then an ordinary resumable
campaign: a worker claims a spec (a non-blocking flock, released when the worker dies),
and ``Campaign.run`` / ``Transfer.run`` continue it where it stopped. A spec is complete
when its store holds its budget of attacks (a transfer: one re-run per job), or when its
stored clean run is not goal + safe: the cell is left out (no attacks planned, none
counted; the tables say so). The study never passes allow_unsafe_baseline. Nothing here
imports ROS: the caller passes ``runner_for(cfg)``, an EpisodeRunner set to that config.
"""
from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import subprocess
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable

from ..attack.campaign import Campaign
from ..attack.store import CampaignStore
from ..errors import ConfigError
from .plan import Spec
from .transfer import STORE, Transfer, unsafe_baseline

MANIFEST = "manifest.json"
VERSION = 1
REPO = Path(__file__).resolve().parents[2]
WEIGHTS = REPO / "weights"


def weights_digest(driver: str) -> str | None:
    """sha256 of weights/<driver>.pt (the file a built-in network loads), None without one."""
    path = WEIGHTS / f"{driver}.pt"
    if not path.is_file():
        return None
    return hashlib.sha256(path.read_bytes()).hexdigest()


def git_commit() -> str:
    """HEAD of the checkout the study runs from ('' outside git)."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True,
                             text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return ""
    return out.stdout.strip() if out.returncode == 0 else ""


def _write(path: Path, doc: dict) -> None:
    tmp = path.with_suffix(".partial")
    tmp.write_text(json.dumps(doc, indent=1))
    os.replace(tmp, path)


class Study:
    """The study in ``out`` for ``specs`` (plan.paper_plan). ``open`` writes the manifest on
    first use and checks it on every later one."""

    def __init__(self, out: str | Path, specs: list[Spec], meta: dict):
        self.out = Path(out)
        self.specs, self.meta = list(specs), dict(meta)
        self.by_name = {s.name: s for s in self.specs}
        self._final: dict[str, tuple[int, int]] = {}     # complete specs: (done, planned)

    @classmethod
    def open(cls, out: str | Path, specs: list[Spec], meta: dict) -> "Study":
        """meta: what the plan was built from (study, scale, drivers, sections)."""
        study = cls(out, specs, meta)
        weights = {d: weights_digest(d) for d in dict.fromkeys(s.driver for s in specs)}
        path = study.out / MANIFEST
        if not path.is_file():
            study.out.mkdir(parents=True, exist_ok=True)
            doc = {"version": VERSION, **meta, "weights": weights, "commit": git_commit(),
                   "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                   "specs": [s.to_dict() for s in specs]}
            _write(path, doc)
        study.check(weights, extend=True)
        return study

    def _extend(self, doc: dict, weights: dict) -> dict:
        """The manifest ``doc`` with the plan's new specs added, when the plan keeps every spec
        it holds unchanged (a plan that changed or dropped one is left for check to refuse),
        and the weights of drivers it did not run yet; written when it grew."""
        held = {s["name"]: s for s in doc.get("specs", [])}
        planned = {s.name: json.loads(json.dumps(s.to_dict())) for s in self.specs}
        added = [n for n in planned if n not in held]
        if not added or any(planned.get(n) != d for n, d in held.items()):
            return doc
        doc["specs"] = list(planned.values())
        doc["weights"] = {**weights, **doc.get("weights", {})}
        if "sections" in self.meta:
            doc["sections"] = list(self.meta["sections"])
        doc.setdefault("extended", []).append(
            {"added": added, "commit": git_commit(),
             "at": datetime.now(timezone.utc).isoformat(timespec="seconds")})
        _write(self.out / MANIFEST, doc)
        return doc

    def manifest(self) -> dict:
        try:
            return json.loads((self.out / MANIFEST).read_text())
        except (OSError, ValueError) as exc:
            raise ConfigError(f"{self.out / MANIFEST} is unreadable ({exc}); "
                              f"use a new --out") from None

    def check(self, weights: dict | None = None, extend: bool = False) -> None:
        """ConfigError unless the manifest was planned from the same arguments, with the same
        campaigns (extend: or a subset of them, then extended), and (when given) the drivers'
        weights are still the ones it began with."""
        doc = self.manifest()
        for key, value in self.meta.items():
            grows = (extend and key == "sections"           # more sections: more campaigns
                     and set(doc.get(key) or ()) <= set(value))
            if json.loads(json.dumps(value)) != doc.get(key) and not grows:
                raise ConfigError(f"study in {self.out} was planned with {key}="
                                  f"{json.dumps(doc.get(key))}, not {json.dumps(value)}; rerun "
                                  f"with the same arguments or use a new --out")
        held = doc.get("weights", {})
        for driver, digest in (weights or {}).items():
            if (driver in held or not extend) and held.get(driver) != digest:
                raise ConfigError(f"weights/{driver}.pt changed since the study in {self.out} "
                                  f"began (commit {doc.get('commit', '?')[:12]}); finish it with "
                                  f"those weights or use a new --out")
        if extend:
            doc = self._extend(doc, weights or {})
        planned = [s.to_dict() for s in self.specs]
        if json.loads(json.dumps(planned)) != doc.get("specs"):
            raise ConfigError(f"study in {self.out} holds another plan (the code's plan changed "
                              f"since it began); finish it with that code or use a new --out")

    # -- state of the specs
    def folder(self, spec: Spec) -> Path:
        return self.out / "campaigns" / spec.name

    def left_out(self, spec: Spec) -> str | None:
        """Why the spec's stored clean run is not goal + safe (so it attacks nothing), None
        when it is or has not run."""
        db = self.folder(spec) / STORE
        if not db.is_file():
            return None
        with CampaignStore(db) as store:
            return unsafe_baseline(store)

    def episodes_done(self, spec: Spec) -> tuple[int, int]:
        """(attack episodes stored, attack episodes planned) of one spec. A transfer's plan
        is its real job count once its sources are complete, top_k per source before. A
        spec left out plans (and counts) none."""
        if spec.name in self._final:
            return self._final[spec.name]
        planned = spec.budget
        if spec.is_transfer and self.ready(spec):
            planned = sum(min(spec.top_k, self.episodes_done(self.by_name[n])[0])
                          for n in spec.sources)
        db = self.folder(spec) / STORE
        if not db.is_file():
            return 0, planned
        if self.left_out(spec):
            return 0, 0
        with CampaignStore(db) as store:
            return store.n_attacks, planned

    def complete(self, spec: Spec) -> bool:
        if spec.name not in self._final:
            done, planned = self.episodes_done(spec)
            if done >= planned and (self.folder(spec) / STORE).is_file():
                self._final[spec.name] = (done, planned)
        return spec.name in self._final

    def ready(self, spec: Spec) -> bool:
        """Whether a spec can run now: a transfer needs its sources complete."""
        return all(self.complete(self.by_name[n]) for n in spec.sources)

    def source_folders(self, spec: Spec) -> dict[str, Path]:
        return {n: self.folder(self.by_name[n]) for n in spec.sources}

    def progress(self) -> tuple[int, int]:
        """(attack episodes done, planned) over the whole study."""
        pairs = [self.episodes_done(s) for s in self.specs]
        return sum(min(d, p) for d, p in pairs), sum(p for _, p in pairs)

    def pending(self, driver: str | None = None) -> list[Spec]:
        """Incomplete specs (of one driver), in plan order."""
        return [s for s in self.specs
                if (driver is None or s.driver == driver) and not self.complete(s)]

    # -- claims and the worker loop
    @contextlib.contextmanager
    def claim(self, spec: Spec):
        """Yields True while this process holds the spec's claim, False if another does."""
        folder = self.out / "claims"
        folder.mkdir(parents=True, exist_ok=True)
        with open(folder / f"{spec.name}.lock", "a") as f:
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:            # held by another process
                yield False
                return
            except OSError as exc:             # a file system that can't lock, ...
                raise ConfigError(f"cannot lock {f.name}: {exc.strerror or exc}") from None
            try:
                yield True
            finally:
                fcntl.flock(f, fcntl.LOCK_UN)

    def run_spec(self, spec: Spec, runner_for: Callable) -> str | None:
        """Run one spec to completion (the caller holds its claim). Returns why it was left
        out (its clean run is not goal + safe), else None."""
        folder = self.folder(spec)
        if spec.is_transfer:
            Transfer(spec, folder, self.source_folders(spec)).run(runner_for)
        else:
            try:
                Campaign(spec.config, folder, runner_for(spec.config)).run(progress=False)
            except ConfigError:
                # the campaign refuses an unsafe baseline; its stored row says so, not the text
                if not self.left_out(spec):
                    raise
        self._final.pop(spec.name, None)
        why = self.left_out(spec)
        if why:
            return why
        if not self.complete(spec):
            raise ConfigError(f"{spec.name} stopped before its budget "
                              f"({self.episodes_done(spec)[0]} of {spec.budget})")

    def work(self, driver: str, runner_for: Callable, log: Callable[[str], None] = print) -> int:
        """Run every spec of ``driver`` this process can claim, until none is left to claim
        (done, held by another worker, or waiting for sources). Returns how many it ran."""
        ran = 0
        while True:
            for spec in self.pending(driver):
                if not self.ready(spec):
                    continue
                with self.claim(spec) as got:
                    if got and not self.complete(spec):
                        log(f"{spec.name}: running")
                        why = self.run_spec(spec, runner_for)
                        log(f"{spec.name}: left out, its clean run is {why}" if why
                            else f"{spec.name}: complete")
                        ran += 1
                        break
            else:
                return ran
