"""run_graph.py attack: a resumable search for a physical attack through the real graph."""
from __future__ import annotations

import sys
from pathlib import Path

from adverse_ros.attack.config import ACQUISITIONS, HIJACK_COMMANDS, OPTIMIZERS
from adverse_ros.attack.objectives import OBJECTIVES, WINDOWS
from adverse_ros.patterns.families import FAMILIES, GEOMETRIES
from adverse_ros.world.scenarios import ATTACK_SCENARIOS
from cli.common import (UsageError, choice, episode_args, foxglove_arg, grid_levels,
                        positive_int, region_args)

NAME, HELP = "attack", "search for a physical attack (resumable)"


def add_arguments(a) -> None:
    episode_args(a, ATTACK_SCENARIOS)
    region_args(a, allow_any=True)
    a.add_argument("--pattern-family", type=choice("pattern family", FAMILIES), default="two_lines")
    a.add_argument("--n-lines", type=int, default=3, help="lines of the n_lines family")
    a.add_argument("--geometry", type=choice("geometry", GEOMETRIES), default=None,
                   help="how the parameters place the lines: adversedrive (the authors' code; "
                        "the default of a new campaign) or centred (a campaign folder keeps "
                        "the one it was started with)")
    a.add_argument("--objective", type=choice("objective", tuple(OBJECTIVES)),
                   default="abs_steer_diff")
    a.add_argument("--objective-window", type=choice("objective window", WINDOWS), default=None,
                   help="frames the objective counts: in_view (the patch in view; the default "
                        "of a new campaign) or first80 (the first 80 %% of the baseline's "
                        "frames, as the authors' code; a campaign folder keeps its own)")
    a.add_argument("--optimizer", type=choice("optimizer", OPTIMIZERS), default="bo")
    a.add_argument("--budget", type=int, default=20, help="attack episodes after the baseline")
    a.add_argument("--warmup", type=int, default=5, help="random episodes before BO")
    a.add_argument("--acquisition", type=choice("acquisition", tuple(ACQUISITIONS)), default=None,
                   help="BO's acquisition: qlogei (default), qlogei_fewer, qlogei_cheap (fewer "
                        "restarts and samples), logei (analytic; pending points believed)")
    a.add_argument("--grid-resolution", type=grid_levels, default=None,
                   help="grid levels for every parameter (default 5), or one per parameter in "
                        "the family's order (single_line 11x34: position x rotation); a "
                        "campaign folder keeps its own")
    a.add_argument("--hijack-command", type=choice("hijack command", tuple(HIJACK_COMMANDS)),
                   default="left")
    a.add_argument("--out", default=None, help="campaign folder (default runs/<scenario>-...)")
    a.add_argument("--workers", type=positive_int("workers"), default=None,
                   help="episode workers, each a complete graph on its own ROS domain (default "
                        "1, in this process; with --ray: one per cluster CPU). The same seed "
                        "and the same number give the same proposals; a resume keeps the "
                        "number the campaign started with for their order")
    a.add_argument("--proposal-lead", type=int, choices=(0, 1), default=1,
                   help="proposals computed ahead of the workers: 1 (default) proposes attack "
                        "i beside the episodes before it, from the results through i - N - 1, "
                        "so no worker waits for the search; 0 waits for the results through "
                        "i - N (a campaign folder keeps the lead it was started with)")
    a.add_argument("--ray", metavar="ADDRESS", default=None,
                   help="run the workers as Ray actors on the cluster at ADDRESS ('auto', or "
                        "host:port of a head started with `ray start --head`)")
    a.add_argument("--allow-unsafe-baseline", action="store_true",
                   help="attack a cell whose clean run is not goal + safe (refused by default: "
                        "every attack would count the driver's own failure)")
    a.add_argument("--stop-on-success", action="store_true",
                   help="stop at the first successful attack (episodes in flight are kept)")
    foxglove_arg(a)


def run(args) -> int:
    from adverse_ros.attack.campaign import Campaign
    from adverse_ros.attack.config import AttackConfig
    from adverse_ros.attack.store import CampaignStore
    from adverse_ros.attack.table import summary_table
    from adverse_ros.drivers.registry import EXTERNAL
    from adverse_ros.recording.traces import trace_from_bag
    from adverse_ros.reports import attack_view, build_report, trajectories
    from adverse_ros.world.regions import regions_of
    from adverse_ros.world.towns import load_town
    from cli.pools import open_pool
    from cli.workers import WorkerSpec

    parallel = args.ray is not None or (args.workers or 1) > 1
    if parallel and args.driver == EXTERNAL:
        raise UsageError("--workers > 1 and --ray start a driver in every graph; "
                         "an external driver joins one graph: use --workers 1")
    if parallel and args.foxglove is not None:
        raise UsageError("--foxglove shows one graph: use it with --workers 1")

    region = args.region or regions_of(args.scenario)[0]      # the folder name's
    out = args.out or f"runs/{args.town}-{args.scenario}-{region}-{args.driver}-" \
                      f"{args.pattern_family}-{args.objective}-{args.optimizer}-s{args.seed}"
    cfg = AttackConfig(scenario=args.scenario, town=args.town, weather=args.weather,
                       driver=args.driver, pattern_family=args.pattern_family,
                       n_lines=args.n_lines, objective=args.objective, optimizer=args.optimizer,
                       budget=args.budget, warmup=args.warmup, seed=args.seed,
                       hijack_command=args.hijack_command, region=args.region or "",
                       patch_m=args.patch_m, allow_unsafe_baseline=args.allow_unsafe_baseline,
                       **kept_or_default(out, geometry=args.geometry,
                                         objective_window=args.objective_window,
                                         acquisition=args.acquisition,
                                         grid_resolution=args.grid_resolution))
    spec = WorkerSpec(cfg, args.driver_timeout, args.verbose, args.foxglove)
    print(f"campaign folder {out} (rerun the same command to resume)", file=sys.stderr)
    with open_pool(spec, args.workers or (None if args.ray else 1), args.ray) as pool:
        for name, pids in pool.pids.items():
            print(f"worker {name}: " + ", ".join(f"{k} pid {v}" for k, v in pids.items()),
                  file=sys.stderr, flush=True)
        summary = Campaign(cfg, out, pool=pool, workers=args.workers or pool.size,
                           lead=args.proposal_lead).run(stop_on_success=args.stop_on_success)
    print(summary_table(summary))
    print("episodes by worker: " + ", ".join(f"{k or '?'} {v}"
                                             for k, v in summary["workers"].items()))
    store = CampaignStore(f"{out}/campaign.sqlite")
    best = _shown(store)
    base = None if best is None else store.baseline(best.region)
    if best is not None and base is not None:
        view = attack_view(store.bag_file(best), store.bag_file(base),
                           Path(out) / "best_attack_view.png")
        runs = {"baseline": trace_from_bag(store.bag_file(base)).xy,
                f"attack #{best.index} ({best.infraction_class})":
                    trace_from_bag(store.bag_file(best)).xy}
        patch = load_town(args.town).region(args.scenario, best.region, cfg.patch_m)
        top = trajectories(args.town, runs, Path(out) / "trajectories.png", patch.corners(),
                           f"{args.town} {args.scenario} ({best.region}): {args.optimizer}, "
                           f"{args.objective}")
        print(f"wrote {view} and {top}")
    report = build_report([out])
    print(f"report: {report.html}")
    return 0


def kept_or_default(out: str | None, **given) -> dict:
    """Each of ``given`` that the command line left unset (None): the value the campaign in
    ``out`` was run with (stores older than the field: its stored default), else the field's
    default. So the same command resumes a folder, whatever the defaults are today."""
    from adverse_ros.attack.config import AttackConfig, stored_defaults
    from adverse_ros.attack.store import CampaignStore

    unset = [k for k, v in given.items() if v is None]
    kept = {}
    db = Path(out) / "campaign.sqlite" if out else None
    if unset and db is not None and db.is_file():
        with CampaignStore(db) as store:
            stored = store.config()
        if stored:
            kept = {k: stored.get(k, stored_defaults()[k]) for k in unset}
    defaults = AttackConfig.__dataclass_fields__
    return {k: v if v is not None else kept.get(k, defaults[k].default) for k, v in given.items()}


def _shown(store):
    """The attack the pictures show: the best successful one, else the best by objective."""
    hits = [r for r in store.attacks() if r.success and r.objective is not None]
    return max(hits, key=lambda r: r.objective) if hits else store.best()
