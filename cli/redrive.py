"""run_graph.py redrive: open loop, a bag's recorded frames into another driver, in-process;
its steering compared with the recorded one frame by frame."""
from __future__ import annotations

from pathlib import Path

from adverse_ros.drivers.registry import describe
from cli.common import driver_spec
from cli.replay import BAG_HELP

NAME, HELP = "redrive", "open loop: recorded frames into another driver"


def add_arguments(d) -> None:
    d.add_argument("bag", help=BAG_HELP)
    d.add_argument("--driver", type=driver_spec(allow_external=False), required=True,
                   help=describe())
    d.add_argument("--out", default=None, help="PNG (one bag) or folder (several); default "
                                               "<bag dir>/../redrive-<driver>/")


def run(args) -> int:
    from adverse_ros.drivers.registry import make_driver
    from adverse_ros.recording.bags import read_episode
    from adverse_ros.recording.redrive import plot_redrive, redrive
    from adverse_ros.recording.replay import default_out, episode_bags

    bags = episode_bags(args.bag)
    for b in bags:                       # bad bags fail before a driver is loaded
        read_episode(b)
    driver = make_driver(args.driver)
    if args.out and len(bags) == 1 and args.out.endswith(".png"):
        outs = [Path(args.out)]
    else:
        folder = Path(args.out) if args.out else default_out(args.bag, "redrive", args.driver)
        outs = [folder / f"{b.stem}.png" for b in bags]
    total, frames = 0.0, 0
    for b, png in zip(bags, outs):
        was = read_episode(b).metadata.get("driver", "recorded")
        res = redrive(b, driver)
        plot_redrive(res, png, (f"recorded ({was})", f"new ({args.driver})"),
                     f"{b.name}: L1 {res.l1:.4f}, mean |Δsteer| {res.mean_abs_diff:.4f}")
        total, frames = total + res.l1, frames + res.frames
        print(f"{b.name}: {res.frames} frames, {was} vs {args.driver}: L1 {res.l1:.6g}, "
              f"mean |Δsteer| {res.mean_abs_diff:.6g}; wrote {png}")
    if len(bags) > 1:
        print(f"all {len(bags)} bags: {frames} frames, L1 {total:.6g}, "
              f"mean |Δsteer| {total / max(frames, 1):.6g}")
    return 0
