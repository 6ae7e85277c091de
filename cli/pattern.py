"""run_graph.py pattern: a pattern file's 200 x 200 RGBA canvas as a PNG, to look at a
pattern before painting it (no graph, no world)."""
from __future__ import annotations

from pathlib import Path

NAME, HELP = "pattern", "write a pattern file's 200 x 200 RGBA canvas as a PNG"


def add_arguments(p) -> None:
    p.add_argument("pattern", help='pattern JSON file, e.g. {"family": "two_lines", '
                                   '"geometry": "adversedrive", "parameters": [...]}')
    p.add_argument("--out", default="canvas.png", help="PNG to write (default canvas.png)")


def run(args) -> int:
    import cv2

    from adverse_ros.patterns.canvas import render
    from adverse_ros.patterns.families import load_pattern

    pattern = load_pattern(args.pattern)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    canvas = render(pattern)
    if not cv2.imwrite(str(out), canvas[..., [2, 1, 0, 3]]):     # cv2 writes BGRA
        raise OSError(f"cannot write {out}")
    painted = int((canvas[..., 3] > 0).sum())
    print(f"wrote {out}: {pattern.family} ({pattern.geometry}), {painted} px painted")
    return 0
