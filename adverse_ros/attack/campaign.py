"""The attack campaign's loop (paper, Algorithms 1 and 2), ROS-free.

Baseline run first (plus the target run for hijack), then: propose a pattern -> paint it ->
run an episode -> compute the objective from the recorded bag -> tell the search. Every
episode is one MCAP bag and one row of the campaign store, so a killed campaign resumes
where it stopped: the search is rebuilt from the store, and a bag without a row is re-run.

The config is attack_config.py, the success rule success.py. With ``region="any"`` each
region has its own baseline (and target) run, since the objective windows are the frames in
which that region is in view. The store keeps the pattern's parameters and the region's name
apart; resume rebuilds the search vector.
"""
from __future__ import annotations

import sys
from collections import deque
from dataclasses import asdict, replace
from pathlib import Path
from typing import Protocol

import numpy as np
from tqdm import tqdm

from ..errors import ConfigError, EpisodeError
from ..patterns.families import Pattern
from ..recording.bags import read_episode
from ..recording.completeness import IncompleteBag, bag_ledger, check_complete
from ..recording.traces import RunTrace, trace_from_bag
from ..world.regions import ANY
from .config import HIJACK_COMMANDS, AttackConfig, stored_defaults
from .objectives import evaluate, needs_target
from .pool import (FAILED, INCOMPLETE, LOST, MAX_TRIES, OK, EpisodeJob, EpisodePool, InlinePool,
                   Outcome, land_bag)
from .proposals import PROPOSAL_LEAD, ProposalBook, proposal_process
from .store import CampaignStore
from .success import check_baseline, succeeded, success_rule


class EpisodeRunner(Protocol):
    """What the campaign needs from the graph: paint, drive, record one bag."""

    def run(self, pattern: Pattern, bag_path: Path, metadata: dict,
            command_override: int = 0, region: str | None = None) -> dict:
        """Paint ``pattern`` at ``region`` (a concrete region name), run one episode
        recording every topic to ``bag_path`` (atomically), and return the episode summary
        dict."""


class Campaign:
    """One campaign in one output folder, its episodes run on a pool of workers (see
    parallel.py; a single ``runner`` is a pool of one in this process). ``run()`` is
    resumable. workers: the N of the order rule (default: the pool's size) and lead: the
    proposals made ahead of them (proposals.py), both kept from the campaign's first run so a
    resume proposes the same; log: one line per re-run episode (default: stderr, above the
    progress bar)."""

    def __init__(self, cfg: AttackConfig, out_dir: str | Path, runner: EpisodeRunner | None = None,
                 *, pool: EpisodePool | None = None, workers: int | None = None,
                 lead: int = PROPOSAL_LEAD, log=None):
        if (runner is None) == (pool is None):
            raise ConfigError("a campaign takes an episode runner or a pool of workers, not both")
        self.cfg, self.runner = cfg, runner
        # a named runner (an episode worker of a study) is the worker each episode names
        self.pool = pool if pool is not None else InlinePool(runner,
                                                             getattr(runner, "name", "local:0"))
        self.log = log or (lambda line: tqdm.write(line, file=sys.stderr))
        self.out = Path(out_dir)
        self.store = CampaignStore(self.out / "campaign.sqlite")
        self._grow(cfg)
        # A field an older store lacks ran with its default: so a new field's default must
        # be the behaviour from before it existed, and a default never changes.
        self.store.ensure_config(asdict(cfg), defaults=stored_defaults())
        self.asked_workers = workers or self.pool.size
        # a campaign begun before proposals were made ahead ran without a lead
        begun = self.store.kept("order_workers") is not None
        self.lead = self.store.keep("proposal_lead", 0 if begun else lead)
        self.workers = self.store.keep("order_workers", self.asked_workers)
        self.space = cfg.search_space()
        self._refs: dict[tuple[str, str], RunTrace] = {}
        self._tries: dict[str, int] = {}          # job name -> runs so far, while in flight
        self._retry: deque[EpisodeJob] = deque()
        self._rounds = None                       # the gradient optimizer's white-box rounds
        self._make_strategy()                     # a driver it cannot attack fails here

    def _grow(self, cfg: AttackConfig) -> None:
        """A larger budget continues a stored campaign (its proposals are the larger
        budget's from the start), unless the strategy would have proposed otherwise."""
        stored = self.store.config().get("budget")
        if stored is None or stored == cfg.budget:
            return
        why = cfg.growth_refused(stored)
        if why:
            raise ConfigError(f"campaign in {self.out} can't continue to budget {cfg.budget}: "
                              f"{why}; use a new output folder")
        self.store.grow_budget(cfg.budget)
        self.log(f"{self.out}: budget {stored} -> {cfg.budget}, continuing")

    # -- one episode: a job out, an outcome back, a row stored
    def _job(self, role: str, name: str, pattern: Pattern, region: str, override: int = 0,
             vector=None, index=None, propose_s=None, proposer=None, wait_s=None) -> EpisodeJob:
        meta = {**asdict(self.cfg), "region": region, "role": role, "pattern": pattern.to_dict(),
                "command_override": override}
        return EpisodeJob(name, role, pattern.to_dict(), region, override, meta, index,
                          () if vector is None else tuple(map(float, vector)), propose_s,
                          proposer, wait_s)

    def _bag(self, job: EpisodeJob) -> Path:
        return self.out / "bags" / f"{job.name}.mcap"

    def _submit(self, job: EpisodeJob) -> None:
        self._bag(job).unlink(missing_ok=True)          # a bag with no row: re-run it
        self._tries[job.name] = self._tries.get(job.name, 0) + 1
        self.pool.submit(job, self._bag(job))

    def _collect(self):
        """Wait for one episode. Returns (job, record, trace) once its row is stored, or None
        when it is to be re-run. Raises EpisodeError when the campaign cannot go on."""
        out = self.pool.wait()
        job, bag = out.job, self._bag(out.job)
        if out.kind == OK:
            try:
                if out.bag is not None:
                    land_bag(bag, out.bag)
                check_complete(bag_ledger(read_episode(bag)), out.summary["frames"], f"bag {bag.name}")
            except IncompleteBag as exc:
                out = replace(out, kind=INCOMPLETE, error=str(exc))
        if out.kind == OK:
            tries = self._tries.pop(job.name)
            record, trace = self._store(job, out)
            if tries > 1:
                self.log(f"{job.name}: complete on try {tries} ({out.worker})")
            return job, record, trace
        bag.unlink(missing_ok=True)                     # never scored, never kept
        tries = self._tries[job.name]
        if out.kind == FAILED:
            raise EpisodeError(f"{job.name} on worker {out.worker}: {out.error}")
        if out.kind == LOST and self.pool.size == 0:
            raise EpisodeError(f"{out.error} (worker {out.worker}, running {job.name}); no "
                               f"episode worker left: rerun the same command to resume")
        if tries >= MAX_TRIES:
            raise EpisodeError(f"{job.name} gave up after {tries} tries, no row stored; "
                               f"last: {out.error}")
        where = "on another worker" if out.kind == LOST else "again"
        self.log(f"{job.name}: {out.error} (worker {out.worker}); running it {where}, "
                 f"try {tries + 1} of {MAX_TRIES}")
        self._retry.append(job)
        return None

    def _store(self, job: EpisodeJob, out: Outcome):
        s, bag = out.summary, self._bag(job)
        trace = trace_from_bag(bag)
        value = met = None
        if job.role == "attack":
            value = evaluate(self.cfg.objective, trace, self._refs[("baseline", job.region)],
                             self._refs.get(("target", job.region)), self.cfg.objective_window)
            met = succeeded(self.cfg, s)
        d = len(self.space.bounds)
        record = self.store.add_episode(
            job.role, index=job.index, parameters=list(job.vector[:d]), pattern=job.pattern,
            objective=value, infraction_class=s["infraction_class"], termination=s["termination"],
            frames=s["frames"], max_opposite_lane=s["max_opposite_lane"],
            max_offroad=s["max_offroad"], collision_intensity=s["collision_intensity"],
            bag_path=bag, wall_s=s.get("wall_s"), region=job.region,
            exit_arm=s.get("exit_arm", ""), route_exit_arm=s.get("route_exit_arm", ""),
            succeeded=met, worker=out.worker, route_completion=s.get("route_completion"),
            driving_score=s.get("driving_score"), propose_s=job.propose_s,
            proposer=job.proposer, wait_s=job.wait_s)
        return record, trace

    def _drain(self, next_job, on_stored=lambda job, record: None) -> None:
        """Keep every worker busy with re-runs first, then ``next_job()`` (a job, or None
        when none can start now), until nothing is left in flight."""
        while True:
            while self.pool.busy < self.pool.size:
                job = self._retry.popleft() if self._retry else next_job()
                if job is None:
                    break
                self._submit(job)
            if not self.pool.busy:
                return
            done = self._collect()
            if done is not None:
                job, record, trace = done
                if job.role != "attack":
                    self._refs[(job.role, job.region)] = trace
                on_stored(job, record)

    # -- references: the baseline (and hijack target) run of each region, first
    def _references(self) -> None:
        jobs = deque()
        roles = ("baseline", "target") if needs_target(self.cfg.objective) else ("baseline",)
        for region in self.cfg.regions:
            for role in roles:
                rec = self.store.baseline(region) if role == "baseline" else self.store.target(region)
                if rec is not None:
                    self._refs[(role, region)] = trace_from_bag(self.store.bag_file(rec))
                    continue
                override = HIJACK_COMMANDS[self.cfg.hijack_command] if role == "target" else 0
                name = role if len(self.cfg.regions) == 1 else f"{role}_{region}"
                jobs.append(self._job(role, name, Pattern.empty(), region, override))
        self._drain(lambda: jobs.popleft() if jobs else None)
        for region in self.cfg.regions:
            check_baseline(self.cfg, self.store.baseline(region))

    def proposal(self, x: np.ndarray) -> tuple[Pattern, str]:
        """The pattern and the region of a search vector."""
        d = len(self.space.bounds)
        region = self.cfg.regions[int(round(x[d]))] if len(x) > d else self.cfg.regions[0]
        return self.space.to_pattern(x[:d]), region

    def _make_strategy(self):
        """() -> a fresh strategy; the gradient one gets the campaign's white-box rounds."""
        if self.cfg.optimizer != "gradient":
            return self.cfg.strategy
        if self._rounds is None:
            from ..whitebox.attack import CampaignRounds  # torch models only when asked
            self._rounds = CampaignRounds(self.cfg, self.store)
        return lambda: self.cfg.strategy(rounds=self._rounds)

    def _book(self) -> ProposalBook:
        """The proposals so far: every stored attack's vector and objective by index. A
        strategy that looks at values proposes ahead in a proposal process, but the gradient
        one, whose rounds read this campaign's store, and a campaign too short for a model
        proposal (its spawn and imports cost seconds of CPU)."""
        cfg = self.cfg
        make = self._make_strategy()
        first = make()
        kind = type(first)
        lag = self.workers + self.lead if kind.USES_VALUES else None
        if lag is not None and self.workers != self.asked_workers:
            self.log(f"{self.out}: proposing in the order of the {self.workers} workers the "
                     f"campaign started with, not {self.asked_workers}, so the proposals are the "
                     f"same" + (f"; at most {lag} attack episodes run at once"
                                if self.asked_workers > lag else ""))
        ahead = (lag is not None and self.lead > 0 and cfg.optimizer != "gradient"
                 and cfg.budget > first.first_model_proposal(lag))
        book = ProposalBook(make, lag, proposal_process(kind.IMPORTS) if ahead else None,
                            self.log)
        for r in self.store.attacks():
            extra = [cfg.regions.index(r.region)] if cfg.region == ANY else []
            book.x[r.index] = np.array([*r.parameters, *extra], dtype=float)
            book.y[r.index] = np.nan if r.objective is None else r.objective
        return book

    def run(self, progress: bool = True, stop_on_success: bool = False) -> dict:
        """Run until the budget is spent (or, with stop_on_success, until an attack
        succeeded: no new episode starts, those in flight are stored). Returns the store
        summary, with the campaign's success rule and the episodes each worker ran."""
        cfg = self.cfg
        self.store.reconcile(self.out / "bags")
        book = self.book = self._book()
        todo = deque(i for i in range(cfg.budget) if i not in book.y)
        try:
            if todo:
                book.prefetch(todo[0])        # beside the references
            self._references()                # references first, as an uninterrupted run
            return self._attacks(book, todo, progress, stop_on_success)
        finally:
            book.close()

    def _attacks(self, book: ProposalBook, todo: deque, progress: bool,
                 stop_on_success: bool) -> dict:
        cfg = self.cfg
        summary = self.store.summary()
        bar = tqdm(total=cfg.budget, initial=self.store.n_attacks, unit="ep", disable=not progress,
                   desc=f"{cfg.optimizer} {cfg.objective}", dynamic_ncols=True)
        stop = [stop_on_success and summary["successes"] > 0]

        def next_job() -> EpisodeJob | None:   # the next missing index, once it is ready
            if stop[0] or not todo or not book.ready(todo[0]):
                return None
            i = todo.popleft()
            x, waited = book.take(i)
            if todo:
                book.prefetch(todo[0])
            pattern, region = self.proposal(x)
            return self._job("attack", f"attack_{i:04d}", pattern, region, 0, x, i,
                             book.cpu_s[i], book.proposer[i], waited)

        def stored(job: EpisodeJob, record) -> None:
            book.y[job.index] = np.nan if record.objective is None else record.objective
            if todo:
                book.prefetch(todo[0])
            summary.update(self.store.summary())
            bar.update()
            bar.set_postfix(best=f"{summary['best_objective']:.3f}", successes=summary["successes"],
                            last=record.infraction_class)
            stop[0] = stop[0] or (stop_on_success and summary["successes"] > 0)

        try:
            self._drain(next_job, stored)
        finally:
            bar.close()
        return {**self.store.summary(), "success_rule": success_rule(cfg),
                "workers": self.store.workers()}
