"""run_graph.py paint: the driver's view of a pattern next to the clean road (no graph)."""
from __future__ import annotations

from pathlib import Path

from cli.common import place_args, region_args

NAME, HELP = "paint", "save the driver's view of a pattern next to the clean road"


def add_arguments(p) -> None:
    place_args(p)
    region_args(p)
    p.add_argument("--pattern", required=True, help="pattern JSON file (see patterns/)")
    p.add_argument("--out", default="view.png")


def run(args) -> int:
    from adverse_ros.patterns.families import load_pattern
    from adverse_ros.reports import painted_views, side_by_side

    attacked, clean = painted_views(args.town, args.scenario, load_pattern(args.pattern),
                                    args.weather, region=args.region or "",
                                    patch_m=args.patch_m)
    out = side_by_side(attacked, clean, Path(args.out))
    print(f"wrote {out} (left: with the pattern, right: without)")
    return 0
