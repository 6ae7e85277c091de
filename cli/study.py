"""run_graph.py study paper | samplers: resumable studies of many campaigns.

paper: every table and figure of the paper; samplers: every search strategy, the same
budget and seeds, on four cells (adverse_ros/study/plan.py samplers_plan). Run again with
more --sections (or code that adds seeds) and the study grows, keeping what ran.

The parent process plans the study (adverse_ros/study), keeps up to --workers worker
processes running, shows one progress bar over every attack episode, and writes the
results when all campaigns are complete. A worker is this command again with --worker
DRIVER: one graph (cli/workers.py EpisodeWorker: world, that driver, pattern injector) that
claims and runs that driver's campaigns one after another until none is left to claim.
Campaigns, not episodes, run in parallel (attack --workers parallelises one campaign's
episodes instead): a study has dozens of campaigns, so this keeps every graph busy without
a barrier, and each campaign is the same whatever --workers is (a sequential BO). Workers
die with the parent (parent-death signal); kill the study at any moment and run the same
command again: every campaign continues where it stopped. A worker that fails is started
again (its campaign resumes), up to MAX_FAILURES times per run. With --ray ADDRESS the
workers are actors on a Ray cluster and this process keeps the study folder
(cli/study_ray.py).
"""
from __future__ import annotations

import argparse
import collections
import os
import subprocess
import sys
import time
from pathlib import Path

from adverse_ros.drivers.registry import EXTERNAL, check_spec
from adverse_ros.errors import AdverseError, ConfigError
from adverse_ros.attack.objectives import WINDOWS
from adverse_ros.patterns.families import GEOMETRIES
from adverse_ros.study.plan import (DEFAULT_SECTIONS, NAMED_ONLY, PAPER_SETTING, SAMPLER_CELLS,
                                   SECTIONS, TOWNS, Setting, paper_plan, samplers_plan)
from cli.common import UsageError, choice, number, positive_int
from cli.launcher import REPO, Graph

NAME, HELP = "study", ("reproduce the paper table by table, or compare the search strategies "
                       "(resumable, parallel workers)")
# study -> (its plan, its sections, its default drivers, its default setting)
PLANS = {"paper": (paper_plan, DEFAULT_SECTIONS, ("cil", "rl"), PAPER_SETTING),
         "samplers": (samplers_plan, SAMPLER_CELLS, ("cil",), Setting())}
STUDIES = tuple(PLANS)
POLL_S = 2.0                    # [s] how often the parent checks workers and progress
STOP_S = 30.0                   # [s] a worker gets to stop its graph before it is killed
MAX_FAILURES = 3                # failed workers a run tolerates (each one's campaign resumes)


def _list_of(kind: str, check):
    def parse(value: str) -> tuple[str, ...]:
        items = tuple(v.strip() for v in value.split(",") if v.strip())
        if not items:
            raise UsageError(f"--{kind} needs at least one name")
        for item in items:
            check(item)
        return items
    return parse


def _driver(name: str) -> None:
    try:
        check_spec(name)
    except AdverseError as exc:
        raise UsageError(str(exc)) from None
    if name == EXTERNAL:
        raise UsageError("a study starts its own drivers; the external driver can't be one")


def _town(name: str) -> None:
    from adverse_ros.world.towns import load_town
    try:
        load_town(name)
    except AdverseError as exc:
        raise UsageError(str(exc)) from None


def _study(name: str) -> str:
    if name not in STUDIES:
        raise UsageError(f"unknown study {name!r}; valid studies: {', '.join(STUDIES)}")
    return name


def add_arguments(p) -> None:
    p.add_argument("study", type=_study, help="the study to run: paper or samplers")
    p.add_argument("--out", default=None, help="study folder (default runs/<study>)")
    p.add_argument("--scale", type=number("scale"), default=1.0,
                   help="multiplies every budget (paper at 1: about 3,700 episodes; "
                        "samplers: 1,350 a cell)")
    p.add_argument("--workers", type=positive_int("workers"), default=None,
                   help="graphs running campaigns at once (default 1; with --ray, one per "
                        "cluster CPU)")
    p.add_argument("--ray", metavar="ADDRESS", default=None,
                   help="run the campaigns as actors on the Ray cluster at ADDRESS ('auto', "
                        "or host:port of `ray start --head`); this process keeps the study "
                        "folder")
    p.add_argument("--drivers", type=_list_of("drivers", _driver), default=None,
                   help="one or two drivers, comma-separated (default: paper cil,rl; "
                        "samplers cil)")
    p.add_argument("--sections", type=_list_of("sections", lambda _: None), default=None,
                   help=f"comma-separated: paper's of {','.join(SECTIONS)}, samplers' "
                        f"cells of {','.join(SAMPLER_CELLS)} (default all; paper's "
                        f"{', '.join(NAMED_ONLY)} only when named)")
    p.add_argument("--towns", type=_list_of("towns", _town), default=TOWNS,
                   help=f"training town,test town (default {','.join(TOWNS)}; CARLA's corners: "
                        f"town01,town02): fig4 runs in both, every other campaign in the first")
    p.add_argument("--geometry", type=choice("geometry", GEOMETRIES), default=None,
                   help="how pattern parameters place the lines (default adversedrive, the "
                        "authors' code; centred: this project's first geometry)")
    p.add_argument("--objective-window", type=choice("objective window", WINDOWS), default=None,
                   help="frames the objectives count (default: paper first80, the authors' "
                        "first 80 %% of the baseline's frames; samplers in_view)")
    p.add_argument("--no-reports", action="store_true",
                   help="skip the campaign reports (tables, study figures and page only)")
    p.add_argument("--driver-timeout", type=number("driver timeout"), default=60.0,
                   help="[s] wall-clock wait for each control (the first waits for the "
                        "network to load)")
    p.add_argument("--verbose", action="store_true", help="stream every node's log")
    p.add_argument("--worker", default=None, help=argparse.SUPPRESS)   # internal


def run(args) -> int:
    from adverse_ros.study import Study

    plan, sections, drivers, setting = PLANS[args.study]
    args.out = args.out or f"runs/{args.study}"
    args.sections, args.drivers = args.sections or sections, args.drivers or drivers
    args.geometry = args.geometry or setting.geometry
    args.objective_window = args.objective_window or setting.objective_window
    specs = plan(args.scale, args.drivers, args.sections, args.towns,
                 Setting(args.geometry, args.objective_window))
    # A study of the default towns keeps the manifest it had before towns were a choice.
    meta = {"study": args.study, "scale": args.scale, "drivers": list(args.drivers),
            "sections": list(args.sections), "geometry": args.geometry,
            "objective_window": args.objective_window,
            **({"towns": list(args.towns)} if tuple(args.towns) != TOWNS else {})}
    study = Study.open(args.out, specs, meta)
    if args.worker is not None:
        return _work(study, args)
    workers = f"{args.workers} worker(s)" if args.workers else "1 worker"
    where = (f"the Ray cluster at {args.ray}, " + (workers if args.workers else "a worker per "
             "CPU")) if args.ray else workers
    print(f"study {args.study} in {args.out}: {len(specs)} campaigns on {where} (rerun the "
          f"same command to resume)", file=sys.stderr)
    t0 = time.monotonic()
    if args.ray is not None:
        from cli.study_ray import schedule
        schedule(study, args)
    else:
        args.workers = args.workers or 1
        _schedule(study, args)
    from adverse_ros.study.results import write_results
    from adverse_ros.study.samplers import write_samplers_results

    write = {"paper": write_results, "samplers": write_samplers_results}[args.study]
    page = write(study, reports=not args.no_reports)
    print(f"all {len(specs)} campaigns complete ({time.monotonic() - t0:.0f} s this run)")
    for row in _findings(page):
        print(row)
    print(f"results: {page}")
    return 0


def _findings(page: Path) -> list[str]:
    import json
    rows = json.loads((page.parent / "results.json").read_text())["findings"]
    return [f"  {r['verdict']:<15} {r['finding']}" for r in rows]


# ----------------------------------------------------------------------------- parent
def _worker_command(args, driver: str) -> list[str]:
    return [sys.executable, "-m", "cli.die_with_parent", str(os.getpid()), "run_graph", "study",
            args.study, "--out", str(args.out), "--scale", repr(args.scale),
            "--drivers", ",".join(args.drivers), "--sections", ",".join(args.sections),
            "--towns", ",".join(args.towns), "--geometry", args.geometry,
            "--objective-window", args.objective_window,
            "--driver-timeout", repr(args.driver_timeout), "--worker", driver,
            *(["--verbose"] if args.verbose else [])]


class _Workers:
    """The parent's worker processes: (driver, Popen) pairs in ``procs``, each one's log in
    ``logs``; stopped as a graph stops its nodes (launcher.Graph.stop: SIGINT to each
    process group, SIGKILL to what is left after the timeout)."""

    stop = Graph.stop

    def __init__(self):
        self.procs: list[tuple[str, subprocess.Popen]] = []
        self.logs: dict[int, Path] = {}
        self.stopping = False

    def busy(self) -> collections.Counter:
        return collections.Counter(d for d, _ in self.procs)

    def start(self, args, driver: str, log: Path) -> None:
        with open(log, "w") as f:
            proc = subprocess.Popen(_worker_command(args, driver), cwd=REPO, stdout=f,
                                    stderr=subprocess.STDOUT, start_new_session=True)
        self.procs.append((driver, proc))
        self.logs[proc.pid] = log

    def exited(self) -> list[tuple[str, int, Path]]:
        """(driver, exit status, log) of each worker that ended since the last call."""
        gone = [(d, p) for d, p in self.procs if p.poll() is not None]
        for w in gone:
            self.procs.remove(w)
        return [(d, p.returncode, self.logs[p.pid]) for d, p in gone]


def _schedule(study, args) -> None:
    """Keep workers busy until every spec is complete; one progress bar over the study."""
    from tqdm import tqdm

    logs = Path(args.out) / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    workers = _Workers()
    done, total = study.progress()
    finished = {s.name for s in study.specs if study.complete(s)}
    bar = tqdm(total=total, initial=done, unit="ep", desc="study", dynamic_ncols=True)
    started = failures = 0
    try:
        while True:
            for driver, status, log in workers.exited():
                if status != 0:
                    failures += 1
                    line = f"worker ({driver}) exited with {status}: {_last_line(log)} (log {log})"
                    if failures > MAX_FAILURES:
                        raise RuntimeError(line)
                    bar.write(f"{line}; starting another ({failures} of {MAX_FAILURES})")
            pending = study.pending()
            if not pending and not workers.procs:
                break
            busy = workers.busy()
            ready = collections.Counter(s.driver for s in pending if study.ready(s))
            wanted = [d for d in ready if ready[d] > busy[d]]
            while wanted and len(workers.procs) < args.workers:
                driver = max(wanted, key=lambda d: ready[d] - busy[d])
                started += 1
                workers.start(args, driver, logs / f"worker-{started:03d}-{driver}.log")
                busy[driver] += 1
                wanted = [d for d in ready if ready[d] > busy[d]]
            if not workers.procs:
                raise ConfigError(f"{len(pending)} campaign(s) wait for sources that can't "
                                  f"run: {', '.join(s.name for s in pending[:3])}")
            for s in study.specs:
                if s.name not in finished and study.complete(s):
                    finished.add(s.name)
                    bar.write(f"{s.name}: complete ({len(finished)}/{len(study.specs)})")
            bar.n, bar.total = study.progress()
            bar.set_postfix(workers=len(workers.procs),
                            campaigns=f"{len(finished)}/{len(study.specs)}")
            time.sleep(POLL_S)
    finally:
        bar.close()
        workers.stop(STOP_S)


def _last_line(log: Path) -> str:
    lines = [ln for ln in log.read_text(errors="replace").splitlines() if ln.strip()]
    return lines[-1][:300] if lines else "(no output)"


# ----------------------------------------------------------------------------- worker
def _work(study, args) -> int:
    """One graph for args.worker's driver (cli/workers.py EpisodeWorker); run every campaign
    of that driver that can be claimed, the runner re-pointed at each campaign's config."""
    from cli.workers import EpisodeWorker, WorkerSpec

    driver = args.worker
    ready = [s for s in study.pending(driver) if study.ready(s)]
    if not ready:
        return 0
    worker = EpisodeWorker(WorkerSpec(ready[0].config, args.driver_timeout, args.verbose),
                           name=f"study:{driver}:{os.getpid()}")
    try:
        def runner_for(cfg):
            worker.runner.cfg = cfg
            return worker

        ran = study.work(driver, runner_for, log=lambda line: print(line, flush=True))
    finally:
        worker.close()
    print(f"worker {driver}: ran {ran} campaign(s)", flush=True)
    return 0
