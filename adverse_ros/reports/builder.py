"""The campaign report: one self-contained HTML file (figures embedded as PNG data URIs, no
network access needed) plus ``summary.md`` and the figures as PNG files, from one or more
campaign folders of the same problem (several campaigns are how optimizers are compared)."""
from __future__ import annotations

import base64
import io
import math
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from jinja2 import Environment, FileSystemLoader, StrictUndefined, select_autoescape  # noqa: E402

from ..errors import AdverseError  # noqa: E402
from .campaigns import CampaignData, load_campaigns  # noqa: E402
from .episode_figures import camera_strip_figure, steering_figure, trajectories_figure  # noqa: E402
from .search_figures import (SURFACE_MAX_DIM, histograms_figure, objective_figure,  # noqa: E402
                             surfaces_figure, unique_successes_figure)
from .stats import class_rows, driving_scores, success_row, top_attacks  # noqa: E402

TEMPLATES = Path(__file__).resolve().parent / "templates"
DPI = 100


@dataclass(frozen=True)
class Figure:
    key: str            # file stem and HTML id
    title: str
    caption: str
    png: Path
    data_uri: str = field(repr=False)


@dataclass(frozen=True)
class Report:
    """What ``build_report`` wrote."""

    html: Path
    summary: Path
    figures: tuple[Figure, ...]
    notes: tuple[str, ...]      # sections left out, and why


def _save(fig, key: str, title: str, caption: str, folder: Path) -> Figure:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    plt.close(fig)
    data = buf.getvalue()
    png = folder / f"{key}.png"
    png.write_bytes(data)
    return Figure(key, title, caption, png,
                  "data:image/png;base64," + base64.b64encode(data).decode("ascii"))


def _explain(camps: list[CampaignData], picks):
    """Fig. 8 for the best attack, or (None, why not)."""
    from .explain import EXPLAINABLE, explain_cases, explain_figure

    camp0 = camps[0]
    arch = camp0.config.get("driver")
    if arch not in EXPLAINABLE:
        return None, f"no explain figure: driver {arch!r} is not a network ({', '.join(EXPLAINABLE)})"
    if not picks or camp0.baseline is None:
        return None, "no explain figure: no scored attack or no baseline"
    camp, best = picks[0]
    bag, base = camp.bag(best), camp0.bag(camp0.baseline)
    if bag is None or base is None:
        return None, "no explain figure: the best attack's or the baseline's bag is missing"
    return explain_figure(explain_cases(bag, base, arch), arch), None


def _figures(camps, picks, folder: Path) -> tuple[list[Figure], list[str]]:
    n_top = len(picks)
    plan = [
        ("objective", "Objective per episode", "thin line and dots: the objective of each "
         "attack episode (dot colour = infraction class); thick: best so far",
         lambda: objective_figure(camps)),
        ("unique_successes", "Unique successful attacks over iterations (Fig. 6)",
         "distinct successful parameter vectors among the first i attacks, per campaign",
         lambda: unique_successes_figure(camps)),
        ("surfaces", "Objective and infraction surfaces (Fig. 5)", "every evaluated point "
         "of each parameter pair: objective (left) and class (right)",
         lambda: (surfaces_figure(camps), f"no surfaces figure: Fig. 5 is drawn for families "
                  f"of at most {SURFACE_MAX_DIM} parameters")),
        ("histograms", "Parameters of successful attacks (Fig. 9)", "grey: all attacks; red: "
         "the successful ones", lambda: histograms_figure(camps)),
        ("trajectories", f"Trajectories of the baseline and the top {n_top} attacks",
         "top-down, on the town map; colour = infraction class, x = where the episode ended",
         lambda: trajectories_figure(camps, picks)),
        ("camera_strips", f"Camera of the top {n_top} attacks against the baseline",
         "frames where the patch is in view; below each attack row, the baseline at the same "
         "frames", lambda: camera_strip_figure(camps, picks)),
        ("steering", "Steering against the baseline", "the driver's steering per frame; "
         "grey: frames where the best attack's patch is in view",
         lambda: steering_figure(camps, picks)),
        ("explain", "Why the network was fooled (Fig. 8)", "top: camera input of the baseline "
         "and the best attack at the frame where their steering differs most, and a clean frame "
         "steering the way the attack pushed; bottom: the input regions behind the decision",
         lambda: _explain(camps, picks)),
    ]
    figures, notes = [], []
    for key, title, caption, make in plan:
        fig, why = (lambda got: got if isinstance(got, tuple) else (got, None))(make())
        if fig is None:  # the reason a section is missing goes into the report
            notes.append(why or f"no {key} figure: nothing to draw")
            continue
        figures.append(_save(fig, key, title, caption, folder))
    return figures, notes


def default_out(folders) -> Path:
    """<campaign>/report for one campaign; <parent>/report-<a>-<b>... for several."""
    paths = [Path(f) for f in folders]
    if len(paths) == 1:
        return paths[0] / "report"
    return paths[0].resolve().parent / ("report-" + "-".join(p.resolve().name for p in paths))


def _environment() -> Environment:
    env = Environment(loader=FileSystemLoader(TEMPLATES), undefined=StrictUndefined,
                      autoescape=select_autoescape(["html"]), trim_blocks=True,
                      lstrip_blocks=True, keep_trailing_newline=True)
    env.filters["num"] = lambda v, fmt="{:.4f}": "-" if v is None or (
        isinstance(v, float) and not math.isfinite(v)) else fmt.format(v)
    return env


def build_report(folders, out: str | Path | None = None, top_k: int = 3) -> Report:
    """Write report.html, summary.md and figures/*.png for the campaigns in ``folders``
    (one problem: same town, scenario, weather, driver) to ``out``."""
    if top_k < 1:
        raise AdverseError(f"top-k must be >= 1, got {top_k}")
    camps = load_campaigns(folders)
    out = Path(out) if out is not None else default_out(folders)
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    scored = [(c, r) for c in camps for r in top_attacks(c.attacks, top_k)]
    picks = sorted(scored, key=lambda cr: -cr[1].objective)[:top_k]
    figures, notes = _figures(camps, picks, fig_dir)
    context = {
        "config": camps[0].config, "campaigns": [
            {"name": c.name, "label": c.label, "folder": str(c.folder), "config": c.config,
             "attacks": len(c.attacks), "rows": class_rows(c.attacks),
             "successes": sum(r.success for r in c.attacks), "success": success_row(c.attacks),
             "driving": driving_scores([c.baseline] if c.baseline else [], c.attacks),
             "best": top_attacks(c.attacks, 1)[0] if top_attacks(c.attacks, 1) else None}
            for c in camps],
        "picks": [{"campaign": c.name, "record": r} for c, r in picks],
        "figures": figures, "notes": notes,
        "generated": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
    }
    env = _environment()
    html = out / "report.html"
    html.write_text(env.get_template("report.html.j2").render(**context), encoding="utf-8")
    summary = out / "summary.md"
    summary.write_text(env.get_template("summary.md.j2").render(**context), encoding="utf-8")
    return Report(html, summary, tuple(figures), tuple(notes))
