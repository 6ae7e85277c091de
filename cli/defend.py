"""run_graph.py defend: fine-tune the CIL on its demonstrations with random line patterns
painted on the road (learning/defence.py), ship weights/cil_defended.pt, then run the
campaign's strongest attacks against it in the graph (rerun), and with --reattack the same
campaign (config, budget, seed) against it. Resumable: run the same command again."""
from __future__ import annotations

import json
import sys
from pathlib import Path

from adverse_ros.errors import ConfigError
from cli.common import Parser, graph_args, number, positive_int

NAME, HELP = "defend", "fine-tune the CIL on painted lines and re-run the attacks against it"
DEFENDED = "cil_defended"
# AttackConfig field -> the attack command's flag, for --reattack
ATTACK_FLAGS = {"scenario": "--scenario", "town": "--town", "weather": "--weather",
                "pattern_family": "--pattern-family", "n_lines": "--n-lines",
                "objective": "--objective", "optimizer": "--optimizer", "budget": "--budget",
                "warmup": "--warmup", "grid_resolution": "--grid-resolution", "seed": "--seed",
                "hijack_command": "--hijack-command", "region": "--region",
                "patch_m": "--patch-m"}


def add_arguments(p) -> None:
    graph_args(p)
    p.add_argument("--campaign", required=True,
                   help="the attack campaign folder whose attacks the defended driver faces")
    p.add_argument("--shards", default="data/defence_demos",
                   help="demonstration shards with poses (made with --collect)")
    p.add_argument("--collect", action="store_true",
                   help="record the demonstrations with poses first (skips shards present)")
    p.add_argument("--variants", type=positive_int("variants"), default=6,
                   help="demonstration episodes per route and weather, for --collect")
    p.add_argument("--minutes", type=number("minutes"), default=30.0,
                   help="wall-clock cap of this fine-tuning run (resume to go on)")
    p.add_argument("--epochs", type=number("epochs"), default=3.0)
    p.add_argument("--paint-probability", type=number("paint probability", strict=False),
                   default=0.5)
    p.add_argument("--run", default="runs/defence", help="checkpoint and log folder")
    p.add_argument("--out", default=None, help="weights file (default weights/cil_defended.pt)")
    p.add_argument("--top-k", type=positive_int("top-k"), default=3,
                   help="strongest attacks of the campaign to rerun")
    p.add_argument("--no-rerun", action="store_true", help="fine-tune only")
    p.add_argument("--reattack", action="store_true",
                   help="also run the campaign's own search against the defended driver "
                        "(folder <campaign>-cil_defended)")
    p.add_argument("--threads", type=positive_int("threads"), default=2, help="torch threads")


def _flag_value(value) -> str:
    """A stored config value as the attack command reads it (per-parameter grid levels:
    11x34)."""
    return "x".join(map(str, value)) if isinstance(value, list) else str(value)


def _campaign_config(folder: str) -> dict:
    from adverse_ros.attack.store import CampaignStore

    db = Path(folder) / "campaign.sqlite"
    if not db.is_file():
        raise ConfigError(f"{folder} is not a campaign folder (no campaign.sqlite)")
    with CampaignStore(db) as store:
        return store.config()


def _subcommand(module, argv: list[str]) -> int:
    p = Parser(prog=f"run_graph.py {module.NAME}")
    module.add_arguments(p)
    return module.run(p.parse_args(argv))


def run(args) -> int:
    import cli.attack  # by module, not from cli/__init__, which imports this one
    import cli.rerun
    from adverse_ros.drivers.learned import WEIGHTS_DIR
    from adverse_ros.learning.defence import DefenceConfig, PaintConfig, collect, finetune

    if args.driver != "cil":
        raise ConfigError(f"defend fine-tunes the CIL (--driver cil), not {args.driver!r}")
    config = _campaign_config(args.campaign)
    if config.get("driver") != "cil":
        raise ConfigError(f"campaign {args.campaign} attacked {config.get('driver')!r}; "
                          f"defend needs a campaign against cil")
    if args.paint_probability > 1.0:
        raise ConfigError(f"--paint-probability {args.paint_probability} is out of range [0, 1]")
    if args.collect:
        frames = collect(args.shards, args.variants)
        print(f"recorded {frames} demonstration frames with poses into {args.shards}",
              file=sys.stderr)
    out = args.out or str(WEIGHTS_DIR / f"{DEFENDED}.pt")
    cfg = DefenceConfig(shards=args.shards, out_weights=out, run_dir=args.run,
                        epochs=args.epochs, max_minutes=args.minutes, threads=args.threads,
                        paint=PaintConfig(probability=args.paint_probability))
    result = finetune(cfg)
    print(json.dumps({k: result[k] for k in ("stopped", "steps", "of_steps", "val_loss_before",
                                             "val_loss_after", "weights")}))
    if result["steps"] < result["of_steps"]:
        print(f"fine-tuning stopped after {result['steps']} of {result['of_steps']} steps "
              f"({result['stopped']}); run the same command to go on", file=sys.stderr)
        return 0
    if out != str(WEIGHTS_DIR / f"{DEFENDED}.pt"):
        print(f"weights in {out}; --driver {DEFENDED} reads {WEIGHTS_DIR / DEFENDED}.pt, so "
              f"no attack runs against them here", file=sys.stderr)
        return 0
    graph = ["--driver-timeout", str(args.driver_timeout)] + (["--verbose"] if args.verbose else [])
    if not args.no_rerun:
        status = _subcommand(cli.rerun, [args.campaign, "--driver", DEFENDED, "--top-k",
                                         str(args.top_k), *graph])
        if status:
            return status
    if args.reattack:
        argv = [flag for key, flag in ATTACK_FLAGS.items() if config.get(key) not in (None, "")
                for flag in (flag, _flag_value(config[key]))]
        folder = str(Path(args.campaign).resolve()) + f"-{DEFENDED}"
        return _subcommand(cli.attack, [*argv, "--driver", DEFENDED, "--out", folder, *graph])
    return 0
