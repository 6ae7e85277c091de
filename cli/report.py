"""run_graph.py report: one self-contained HTML report (+ summary.md) of one or more
campaigns of the same scenario (several campaigns compare their optimizers)."""
from __future__ import annotations

from cli.common import positive_int

NAME, HELP = "report", "write the HTML report (and summary.md) of campaigns"


def add_arguments(p) -> None:
    p.add_argument("campaigns", nargs="+", metavar="CAMPAIGN", help="campaign folders")
    p.add_argument("--out", default=None,
                   help="report folder (default CAMPAIGN/report, or report-A-B next to them)")
    p.add_argument("--top-k", type=positive_int("top-k"), default=3,
                   help="attacks shown in trajectories, camera strips and steering")


def run(args) -> int:
    from adverse_ros.reports import build_report

    report = build_report(args.campaigns, args.out, args.top_k)
    for note in report.notes:
        print(f"  {note}")
    print(f"wrote {report.html} ({len(report.figures)} figures) and {report.summary}")
    return 0
