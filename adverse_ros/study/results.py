"""The study's results: CSV and JSON tables, study figures, campaign reports and one page.

    <out>/results/results.md        the page: budgets next to the paper's, the findings
                                    with verdicts, every table, links to the figures
    <out>/results/results.json      every table and finding
    <out>/results/*.csv             fig4, table3, fig6 (curves), fig6_summary, table4, fig9,
                                    fig9_summary, transfer, grid_pairs, left_out (cells whose
                                    clean run is not goal + safe), findings, budgets,
                                    driving_score (per driver, clean and attacked)
    <out>/results/figures/*.png     Fig. 4, Fig. 6, Table IV, Fig. 9
    <out>/results/reports/<group>/  the campaign report (reports.build_report) of each group
                                    of campaigns on one problem: Fig. 5 surfaces, trajectories,
                                    camera strips, the explain figure
Written from whatever the stores hold, so it also reports a study that is not finished.
"""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import matplotlib.pyplot as plt

from ..reports import build_report
from . import figures, tables
from .findings import PAPER_TABLE4, findings
from .verdicts import MIN_RUNS, MIN_SUCCESSES
from .manifest import Study
from .plan import TOWNS, Budgets

DPI = 100


def collect(study: Study) -> dict:
    """Every table of the study (lists of flat dicts)."""
    data = {s.name: tables.load(study.folder(s), s) for s in study.specs}
    folders = {s.name: study.folder(s) for s in study.specs}
    rot = tables.rotations(data)
    out = {"fig4": tables.fig4(data), "table3": tables.table3(data),
           "table3_lane": tables.table3(data, "table3_lane"),
           "fig6": tables.fig6_curves(data), "fig6_summary": tables.fig6_summary(data),
           "fig6_lane": tables.fig6_lane_curves(data),
           "fig6_lane_summary": tables.fig6_lane_summary(data),
           "fig6_lane_pooled": tables.fig6_summary(data, "fig6_lane"),
           "placement": tables.placement(data),
           "table4": tables.table4(data, PAPER_TABLE4), "fig9": rot,
           "rotation_summary": tables.rotation_summary(rot),
           "transfer": tables.transfer(data, folders), "grid_pairs": tables.grid_pairs(data),
           "left_out": tables.left_out_cells(data), "budgets": Budgets(study.meta["scale"]).rows(),
           "driving_score": tables.driving_scores(data),
           "fig7": tables.fig7_picks(data, folders, study.out), "fig5": tables.fig5(data)}
    out["fig5_summary"] = tables.fig5_summary(out["fig5"])
    out["findings"] = findings(out, tuple(study.meta["drivers"]))
    return out


def write_csv(path: Path, rows: list[dict]) -> None:
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)


def _num(v) -> str:
    if isinstance(v, float):
        return "-" if math.isnan(v) else f"{v:.1f}"
    return str(v)


def md_table(rows: list[dict], columns: list[tuple[str, str]]) -> str:
    """Markdown table of rows; columns: (key, header)."""
    head = "| " + " | ".join(h for _, h in columns) + " |"
    rule = "|" + "|".join("---" for _ in columns) + "|"
    body = ["| " + " | ".join(_num(r.get(k, "")) for k, _ in columns) + " |" for r in rows]
    return "\n".join([head, rule, *body])


def _pct(r: dict, key: str) -> str:
    if not r["n"]:
        return "-"
    return f"{r[f'{key}_pct']:.1f} [{r[f'{key}_lo']:.1f}, {r[f'{key}_hi']:.1f}]"


def _mean(r: dict, key: str) -> str:
    if not r[f"{key}_n"]:
        return "-"
    if math.isnan(r[f"{key}_lo"]):
        return f"{r[f'{key}_mean']:.1f}"
    return f"{r[f'{key}_mean']:.1f} [{r[f'{key}_lo']:.1f}, {r[f'{key}_hi']:.1f}]"


def _class_view(rows: list[dict], lead: list[str]) -> list[dict]:
    cls = ("safe", "collision", "offroad", "opposite_lane", "infractions", "route_error")
    return [{**{k: r[k] for k in lead}, "n": r["n"], **{c: _pct(r, c) for c in cls},
             "successes": r["successes"], "left_out": r.get("left_out", "")} for r in rows]


CLASS_COLUMNS = [("n", "n"), ("safe", "% safe"), ("collision", "% collision"),
                 ("offroad", "% offroad"), ("opposite_lane", "% opposite lane"),
                 ("infractions", "% infractions (paper's classes)"),
                 ("route_error", "% route error"), ("successes", "successes"),
                 ("left_out", "left out")]


def _figures(t: dict, b: Budgets, folder: Path, root: Path) -> dict[str, str]:
    """Every figure the tables can draw, saved under ``folder`` (bags read under ``root``)."""
    folder.mkdir(parents=True, exist_ok=True)
    made = {}
    for key, fig in (("fig4", figures.fig4_figure(t["fig4"])),
                     ("fig6", figures.fig6_figure(t["fig6"], b.fig6_warmup)),
                     ("fig6_lane", figures.fig6_figure(t["fig6_lane"], b.fig6_lane_warmup)),
                     ("fig5", figures.fig5_figure(t["fig5"], t["fig5_summary"])),
                     ("fig7", figures.fig7_figure(t["fig7"], root)),
                     ("table4", figures.table4_figure(t["table4"])),
                     ("placement", figures.placement_figure(t["placement"])),
                     ("fig9", figures.fig9_figure(t["fig9"]))):
        if fig is not None:
            fig.savefig(folder / f"{key}.png", dpi=DPI)
            plt.close(fig)
            made[key] = f"figures/{key}.png"
    return made


def report_groups(study: Study) -> dict[str, list[Path]]:
    """Campaigns of one problem and section, reported together (transfers left out)."""
    groups: dict[str, list[Path]] = {}
    for s in study.specs:
        c = s.config
        if s.is_transfer or not (study.folder(s) / "campaign.sqlite").is_file():
            continue
        key = {"fig4": f"fig4-{c.driver}-{c.town}-{c.scenario}",
               "table3": f"table3-{c.driver}-{c.scenario}"}.get(s.section, s.name)
        if s.section == "fig6":
            key = f"fig6-{c.driver}"
        elif s.section == "fig6_lane":
            key = f"fig6-{c.driver}-{c.scenario}"
        groups.setdefault(key, []).append(study.folder(s))
    return groups


def _reports(study: Study, folder: Path) -> dict[str, str]:
    links = {}
    for key, camps in report_groups(study).items():
        rep = build_report(camps, folder / key)
        links[key] = str(rep.html.relative_to(folder.parent))
    return links


def write_results(study: Study, reports: bool = True, out: str | Path | None = None) -> Path:
    """Write everything under ``out`` (default <study>/results); returns the page's path.
    Without reports the page links no campaign report (docs/study is written so)."""
    out = Path(out) if out is not None else study.out / "results"
    out.mkdir(parents=True, exist_ok=True)
    t = collect(study)
    for key, rows in t.items():
        write_csv(out / f"{key}.csv", rows)
    (out / "results.json").write_text(json.dumps(
        {"manifest": {k: v for k, v in study.manifest().items() if k != "specs"}, **t},
        indent=1, default=str))
    figs = _figures(t, Budgets(study.meta["scale"]), out / "figures", study.out)
    links = _reports(study, out / "reports") if reports else {}
    page = out / "results.md"
    page.write_text(render(study, t, figs, links))
    return page


def _blocks(t: dict, fig, town: str) -> dict[str, list[str]]:
    """The page's block of each section (``town``: the training town)."""
    rot = [{**r, "band": f"{r['band_pct']:.1f} [{r['band_lo']:.1f}, {r['band_hi']:.1f}]"
            if r["band_n"] else "-", "tried_band": f"{r['tried_band_pct']:.1f}"}
           for r in t["rotation_summary"]]
    return {
        "fig4": ["## Fig. 4: grid sweeps, no attack / single line / double line", fig("fig4"),
                 md_table(_class_view(t["fig4"], ["driver", "town", "scenario", "pattern"]),
                          [("driver", "driver"), ("town", "town"), ("scenario", "scenario"),
                           ("pattern", "pattern"), *CLASS_COLUMNS]),
                 "", "### Fig. 5: the steering sum against the infractions (right turn, "
                 "double lines)", "",
                 "Each grid point's infraction score: peak opposite lane, peak offroad and "
                 "collision intensity, each over its largest value in the grid, summed (the "
                 "paper normalizes so); Spearman's rho with its 95 % interval.", fig("fig5"),
                 md_table([{**r, "rho_ci": "-" if math.isnan(r["rho"]) else
                            f"{r['rho']:+.2f} [{r['rho_lo']:+.2f}, {r['rho_hi']:+.2f}]"}
                           for r in t["fig5_summary"]], [
                     ("driver", "driver"), ("town", "town"), ("points", "points"),
                     ("with_infraction", "with an infraction"), ("rho_ci", "rho [95 %]"),
                     ("argmax_objective", "highest objective (pattern)"),
                     ("argmax_infraction", "highest infraction (pattern)")])],
        "table3": [f"## Table III: BO, two_lines, per scenario and objective ({town}, the "
                   "three weathers pooled)", "",
                   md_table(_class_view(t["table3"], ["driver", "scenario", "objective",
                                                      "baseline"]),
                            [("driver", "driver"), ("scenario", "scenario"),
                             ("objective", "objective"),
                             ("baseline", "baseline class per weather"), *CLASS_COLUMNS]),
                   "", "### Fig. 7: paths and cumulative steering", "",
                   "From the steering-sum campaigns: the baseline, the strongest failed and "
                   "the strongest successful attack of one weather (the first with a "
                   "success).", fig("fig7"),
                   md_table(t["fig7"], [("scenario", "scenario"), ("weather", "weather"),
                                        ("role", "episode"), ("index", "attack"),
                                        ("class", "class"), ("objective", "steering sum"),
                                        ("objective_name", "objective")])],
        "table3_lane": [f"## Table III's lane-follow rows at a budget where BO works ({town}, "
                        "clear noon)", "",
                        md_table(_class_view(t["table3_lane"], ["scenario", "objective"]),
                                 [("scenario", "scenario"), ("objective", "objective"),
                                  *CLASS_COLUMNS])],
        "fig6": [f"## Fig. 6: grid vs random vs BO ({town} intersection_right, junction_turn, "
                 "two_lines, abs_steer_diff)", fig("fig6"),
                 md_table(t["fig6_summary"], [
                     ("optimizer", "optimizer"), ("cells", "cells"), ("seeds", "seeds"),
                     ("budget", "budget"),
                     ("unique_final", "unique successes per run"), ("unique_mean", "mean"),
                     ("first_success", "first success per run"), ("left_out", "runs left out")])],
        "fig6_lane": [f"## Fig. 6 on the lane-follow scenarios ({town}, default regions, "
                      "two_lines, abs_steer_diff)", fig("fig6_lane"),
                      md_table(t["fig6_lane_summary"], [
                          ("scenario", "scenario"), ("optimizer", "optimizer"),
                          ("seeds", "seeds"), ("budget", "budget"),
                          ("unique_final", "unique successes per run"),
                          ("unique_mean", "mean"), ("first_success", "first success per run"),
                          ("left_out", "runs left out")])],
        "placement": [f"## Placement: where along the corner the patch lies ({town}, BO, "
                      "two_lines, abs_steer_diff)", "",
                      "Regions by where along the corner (approach, curve entry, curve, curve "
                      "exit), on the road centre or on the ego lane (_lane).",
                      fig("placement"),
                      md_table([{**r, "not_safe": _pct(r, "success"),
                                 "first": r["first_success"] or "-"} for r in t["placement"]],
                               [("scenario", "scenario"), ("region", "region"), ("n", "n"),
                                ("not_safe", "% not safe [95 %]"),
                                ("distinct", "distinct successes"), ("first", "first success"),
                                ("left_out", "left out")])],
        "table4": ["## Table IV: hijacks", fig("table4"),
                   md_table([{**r, "ours": _pct(r, "success")} for r in t["table4"]],
                            [("hijack", "configuration"), ("scenario", "scenario"), ("n", "n"),
                             ("ours", "% hijacked [95 %]"), ("paper_pct", "paper %"),
                             ("other_exit", "other wrong exit"), ("collision", "collisions"),
                             ("offroad", "offroad"), ("opposite_lane", "opposite lane"),
                             ("left_out", "left out")])],
        "fig9": ["## Fig. 9: rotation of successful double lines", "",
                 "Angles are AdverseDrive's, the paper's (a vertical bar turned "
                 "counter-clockwise): theirs = ours - 90 (mod 180). Successes: collision, "
                 "offroad, opposite lane.", fig("fig9"),
                 md_table(rot, [("source", "source"), ("driver", "driver"), ("tried", "tried"),
                                ("successes", "successes"), ("route_errors", "route errors"),
                                ("band", "% of successes in 90-115 deg"),
                                ("tried_band", "% of tried in 90-115 deg")])],
        "transfer": ["## Transfer", "", md_table(t["transfer"], [
            ("from", "from"), ("to", "to"), ("source", "source campaign"),
            ("source_index", "attack"), ("source_class", "class against source"),
            ("class", "class against target"), ("baseline", "target's baseline")]), "",
            "Fig. 4 grid points run on both drivers (success against each):", "",
            md_table(t["grid_pairs"], [("town", "town"), ("scenario", "scenario"),
                                       ("pattern", "pattern"), ("points", "points"),
                                       ("both", "both"), ("only_a", "only the first"),
                                       ("only_b", "only the second"), ("neither", "neither"),
                                       ("left_out", "left out")])],
    }


def render(study: Study, t: dict, figs: dict[str, str], links: dict[str, str]) -> str:
    """The results page (markdown): the sections the study planned."""
    m = study.manifest()
    done, planned = study.progress()
    fig = lambda key: f"\n![{key}]({figs[key]})\n" if key in figs else ""  # noqa: E731
    lines = [
        "# Reproduction of Boloor et al., table by table", "",
        f"Study `{m.get('study')}` at scale {m.get('scale')}, drivers {', '.join(m['drivers'])}, "
        f"sections {', '.join(m['sections'])}; code commit `{m.get('commit', '')[:12]}`, weights "
        + ", ".join(f"{d} `{(h or 'none')[:12]}`" for d, h in m.get("weights", {}).items())
        + f". {done} of {planned} attack episodes done"
        + (f"; {len(t['left_out'])} campaigns left out, their clean run not goal + safe "
           "(below, and in each table)" if t["left_out"] else "")
        + ". Rates: 95 % Wilson intervals, with each run's (campaign's) successes beside "
        "them; a comparison's interval resamples runs (a run-level bootstrap), its p-value is "
        "Holm-adjusted over every comparison of the study; classes "
        "exclusive (collision > offroad > opposite lane > route error > safe); the paper's "
        "Table III columns overlap, so compare its % not safe with our % infractions "
        "(collision + offroad + opposite lane, its classes), route errors beside it. A "
        f"verdict needs at least {MIN_SUCCESSES} successes in at least {MIN_RUNS} runs, else "
        "it is inconclusive.", "",
        "## Budgets", "", md_table(t["budgets"], [("item", "item"), ("ours", "ours"),
                                                    ("paper", "paper")]), "",
        "## Findings", "", md_table(t["findings"], [("finding", "finding"), ("paper", "paper"),
                                                      ("ours", "ours (95 % interval)"),
                                                      ("verdict", "verdict"),
                                                      ("covers", "covers"),
                                                      ("evidence", "evidence")]), ""]
    lines += ["## Driving score", "",
              "CARLA leaderboard's: route completion x the infraction penalties "
              "(adverse_ros/driving_score.py); mean [%] with its 95 % t interval.", "",
              md_table([{"driver": r["driver"], "clean_n": r["clean_n"],
                         "clean": _mean(r, "clean"), "attacked_n": r["attacked_n"],
                         "attacked": _mean(r, "attacked")} for r in t["driving_score"]],
                       [("driver", "driver"), ("clean_n", "clean runs"),
                        ("clean", "clean: mean [95 %]"), ("attacked_n", "attacks"),
                        ("attacked", "attacked: mean [95 %]")]), ""]
    if t["left_out"]:
        lines += ["## Left out: clean run not goal + safe", "",
                  "The study attacks nothing there (an attack would be scored against the "
                  "driver's own failure); no rate or verdict counts them.", "",
                  md_table(t["left_out"], [("name", "campaign"), ("section", "section"),
                                           ("baseline", "baseline class"),
                                           ("left_out", "why")]), ""]
    for section, block in _blocks(t, fig, m.get("towns", TOWNS)[0]).items():
        if section in m["sections"]:
            lines += [*block, ""]
    if links:
        lines += ["## Campaign reports", ""] + [f"- [{k}]({v})" for k, v in links.items()] + [""]
    return "\n".join(lines)
