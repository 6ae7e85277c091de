"""run_graph.py explain: what the network looked at (the paper's Fig. 8). DeConvNet for CIL,
VisualBackProp for PilotNet, for the baseline and the attack at the same frames, plus a clean
frame that steers the way the attack pushed."""
from __future__ import annotations

from pathlib import Path

from cli.common import choice

NAME, HELP = "explain", "show the input regions behind the network's steering (Fig. 8)"
NETWORKS = ("cil", "pilotnet")


def add_arguments(p) -> None:
    p.add_argument("bag", help="an attack episode .mcap (of a campaign folder's bags/)")
    p.add_argument("--baseline", default=None,
                   help="the clean episode of the same town, scenario and weather "
                        "(default: the *baseline*.mcap of BAG's cell beside it)")
    p.add_argument("--frames", type=int, nargs="+", metavar="K", default=None,
                   help="frame indices (default: where the steering departs most from the "
                        "baseline's while the patch is in view)")
    p.add_argument("--other", default=None, metavar="BAG",
                   help="clean episode for the turn-the-other-way frame (default: the baseline)")
    p.add_argument("--driver", type=choice("network driver", NETWORKS), default="cil")
    p.add_argument("--weights", default=None, help="weights file (default: the shipped ones)")
    p.add_argument("--out", default=None, help="folder (default: the bag's folder)")


def run(args) -> int:
    import matplotlib.pyplot as plt

    from adverse_ros.recording.replay import baseline_beside
    from adverse_ros.reports.explain import explain_cases, explain_figure

    bag = Path(args.bag)
    baseline = Path(args.baseline) if args.baseline else baseline_beside(bag)
    cases = explain_cases(bag, baseline, args.driver, args.frames, args.other, args.weights)
    out = Path(args.out) if args.out else bag.parent
    out.mkdir(parents=True, exist_ok=True)
    png = out / f"explain_{bag.stem}_{args.driver}.png"
    fig = explain_figure(cases, args.driver)
    fig.savefig(png, dpi=100)
    plt.close(fig)
    for c in cases:
        driven = "-" if c.steer is None else f"{c.steer:+.3f}"
        print(f"  {c.title}: steer driven {driven}, {args.driver} {c.net_steer:+.3f}")
    print(f"wrote {png}")
    return 0
