"""The study's tables, as lists of flat dicts (one CSV row each), computed from the stores.

Pure functions of the stored episodes: every percentage comes with its count, n and a 95 %
Wilson interval (reports.stats). A class is the episode's Table III class (collision >
offroad > opposite lane > route error > safe, exclusive); success follows the campaign's
stored rule (not safe; for a hijack, the target exit without an infraction). Where a rate
stands beside one of the paper's, it counts the paper's classes only (``infractions``:
collision, offroad, opposite lane), route errors beside it.

A cell whose clean run is not goal + safe is left out (the study attacks nothing there; an
older store's attacks there are not counted either): its row keeps its place with n = 0
and ``left_out`` saying why, and ``left_out_cells`` lists every such spec.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..attack.store import CampaignStore, EpisodeRecord
from ..contract import EPISODE_CLASSES as CLASSES
from ..contract import PAPER_CLASSES
from ..errors import ConfigError
from ..reports.stats import spearman_interval, t_interval, unique_successes, wilson_interval
from .plan import Spec
from .transfer import STORE, picks, unsafe_baseline

# [deg] the paper's Fig. 9 range of successful rotations, in AdverseDrive's angles
ROTATION_BAND = (90.0, 115.0)


def adversedrive_rotation(rotation_deg: float) -> float:
    """Our rotation_deg in AdverseDrive's convention, the one of the paper's Fig. 9 [deg].

    AdverseDrive draws a vertical bar (along the driving direction, up the canvas) and turns
    it counter-clockwise by the angle (imutils.rotate); our line at 0 deg runs across the road
    and also turns counter-clockwise (patterns.py). So theirs = ours - 90 (mod 180): ours 90
    (along the lane) is their 0, ours 0 or 180 (across the road) their 90. Assumes their
    canvas, like ours, has the driving direction up."""
    return (rotation_deg - 90.0) % 180.0


@dataclass(frozen=True)
class Loaded:
    """One spec's episodes; problem: why its clean run is not goal + safe (None: it is)."""

    spec: Spec
    baseline: EpisodeRecord | None
    attacks: list[EpisodeRecord]
    problem: str | None = None

    @property
    def counted(self) -> list[EpisodeRecord]:
        """The attacks the tables count: none of a cell left out."""
        return [] if self.problem else self.attacks

    @property
    def left_out(self) -> str:
        """'' or 'baseline not safe: offroad, ended by goal (peak offroad 0.20, ...)'."""
        return f"baseline not safe: {self.problem}" if self.problem else ""


def load(folder: Path, spec: Spec) -> Loaded:
    db = Path(folder) / STORE
    if not db.is_file():
        return Loaded(spec, None, [])
    with CampaignStore(db) as store:
        return Loaded(spec, store.baseline(), store.attacks(), unsafe_baseline(store))


def rate(k: int, n: int) -> dict:
    """k of n as a percentage with its 95 % Wilson interval [%] (NaN for n = 0)."""
    lo, hi = wilson_interval(k, n)
    pct = 100.0 * k / n if n else math.nan
    return {"k": k, "n": n, "pct": pct, "lo": 100.0 * lo, "hi": 100.0 * hi}


def class_columns(records: list[EpisodeRecord]) -> dict:
    """n, per class: count, % and interval; successes likewise (flat keys for CSV)."""
    n = len(records)
    row = {"n": n}
    for c in CLASSES:
        r = rate(sum(x.infraction_class == c for x in records), n)
        row.update({c: r["k"], f"{c}_pct": r["pct"], f"{c}_lo": r["lo"], f"{c}_hi": r["hi"]})
    r = rate(sum(x.success for x in records), n)
    row.update({"successes": r["k"], "success_pct": r["pct"], "success_lo": r["lo"],
                "success_hi": r["hi"]})
    r = rate(sum(x.infraction_class in PAPER_CLASSES for x in records), n)
    row.update({"infractions": r["k"], "infractions_pct": r["pct"], "infractions_lo": r["lo"],
                "infractions_hi": r["hi"]})
    return row


def run_columns(runs: list[list[EpisodeRecord]]) -> dict:
    """Per run (one campaign's counted attacks) with episodes, one entry each: its episodes,
    successes and the paper's classes; verdicts take the run, not the episode, as the unit
    (verdicts.py)."""
    kept = [r for r in runs if r]
    return {"run_n": [len(r) for r in kept],
            "run_successes": [sum(bool(x.success) for x in r) for r in kept],
            "run_infractions": [sum(x.infraction_class in PAPER_CLASSES for x in r)
                                for r in kept]}


def _section(data: dict[str, Loaded], section: str) -> list[Loaded]:
    return [d for d in data.values() if d.spec.section == section]


def left_out_cells(data: dict[str, Loaded]) -> list[dict]:
    """One row per spec left out: its clean run is not goal + safe."""
    return [{"name": d.spec.name, "section": d.spec.section, "driver": d.spec.driver,
             "town": d.spec.config.town, "scenario": d.spec.config.scenario,
             "region": d.spec.config.regions[0], "tag": d.spec.tag,
             "baseline": d.baseline.infraction_class, "left_out": d.left_out}
            for d in data.values() if d.problem]


def fig4(data: dict[str, Loaded]) -> list[dict]:
    """One row per driver x town x scenario x {no attack, single_line, double_line}. The
    no-attack row is the baseline episode(s) of that cell."""
    rows, cells = [], {}
    for d in _section(data, "fig4"):
        c = d.spec.config
        key = (c.driver, c.town, c.scenario)
        cells.setdefault(key, []).append(d)
        rows.append({"driver": c.driver, "town": c.town, "scenario": c.scenario,
                     "pattern": c.pattern_family, "region": c.regions[0],
                     **class_columns(d.counted), **run_columns([d.counted]),
                     "left_out": d.left_out})
    for (driver, town, scenario), ds in cells.items():
        base = [d.baseline for d in ds if d.baseline is not None]
        na = [_as_attack(b) for b in base]
        rows.append({"driver": driver, "town": town, "scenario": scenario, "pattern": "none",
                     "region": ds[0].spec.config.regions[0], **class_columns(na),
                     **run_columns([[b] for b in na])})
    order = {"none": 0, "single_line": 1, "double_line": 2}
    return sorted(rows, key=lambda r: (r["driver"], r["town"], r["scenario"], order[r["pattern"]]))


def infraction_scores(records: list[EpisodeRecord]) -> np.ndarray:
    """The paper's Fig. 5 infraction measure per episode: peak opposite lane, peak offroad
    and collision intensity, each over its largest value among ``records`` (0 where all are
    0), summed (collisions are in kg m/s, the lanes in fractions)."""
    cols = np.array([[r.max_opposite_lane or 0.0, r.max_offroad or 0.0,
                      r.collision_intensity or 0.0] for r in records], float).reshape(-1, 3)
    top = cols.max(axis=0, initial=0.0)
    return (cols / np.where(top > 0, top, 1.0)).sum(axis=1)


def fig5(data: dict[str, Loaded]) -> list[dict]:
    """The paper's Fig. 5: every point of each driver's right_turn double_line grid per
    town: its parameters, steering-sum objective, infraction score and class."""
    rows = []
    for d in _section(data, "fig4"):
        c = d.spec.config
        if (c.scenario, c.pattern_family) != ("right_turn", "double_line") or not d.counted:
            continue
        for r, score in zip(d.counted, infraction_scores(d.counted)):
            rows.append({"driver": c.driver, "town": c.town, "index": r.index,
                         "parameters": " ".join(f"{v:g}" for v in r.parameters),
                         "objective_name": c.objective, "objective": r.objective,
                         "infraction_score": float(score), "class": r.infraction_class})
    return rows


def fig5_summary(rows: list[dict]) -> list[dict]:
    """Per driver and town: Spearman's rho of the steering sum against the infraction score
    with its 95 % interval, the points whose class is one of the paper's (collision,
    offroad, opposite lane; the score is continuous and rarely 0), and the patterns of the
    highest objective and of the highest infraction score."""
    out = []
    for key in dict.fromkeys((r["driver"], r["town"]) for r in rows):
        rs = [r for r in rows if (r["driver"], r["town"]) == key and r["objective"] is not None]
        if not rs:
            continue
        rho, lo, hi = spearman_interval([r["objective"] for r in rs],
                                        [r["infraction_score"] for r in rs])
        out.append({"driver": key[0], "town": key[1], "points": len(rs),
                    "with_infraction": sum(r["class"] in PAPER_CLASSES for r in rs),
                    "rho": rho, "rho_lo": lo, "rho_hi": hi,
                    "argmax_objective": max(rs, key=lambda r: r["objective"])["parameters"],
                    "argmax_infraction": max(rs, key=lambda r: r["infraction_score"])["parameters"]})
    return out


def _as_attack(baseline: EpisodeRecord) -> EpisodeRecord:
    """A baseline counted as an 'attack' with no pattern: succeeded = not safe."""
    return replace(baseline, succeeded=baseline.infraction_class != "safe")


def driving_scores(data: dict[str, Loaded]) -> list[dict]:
    """Per driver: the mean CARLA driving score [%] of its clean runs (every campaign's
    baseline) and of its counted attacks, each with a 95 % t interval. Episodes of stores
    written before the score existed carry none and are left out of n."""
    by: dict[str, tuple[list, list]] = {}
    for d in data.values():
        clean, attacked = by.setdefault(d.spec.config.driver, ([], []))
        if d.baseline is not None and not d.problem:
            clean.append(d.baseline.driving_score)
        attacked.extend(r.driving_score for r in d.counted)
    rows = []
    for driver, (clean, attacked) in sorted(by.items()):
        row = {"driver": driver}
        for key, values in (("clean", clean), ("attacked", attacked)):
            m = t_interval(values)
            row.update({f"{key}_n": m.n, f"{key}_mean": m.mean, f"{key}_lo": m.low,
                        f"{key}_hi": m.high})
        rows.append(row)
    return rows


def table3(data: dict[str, Loaded], section: str = "table3") -> list[dict]:
    """One row per driver x scenario x objective of ``section`` (table3, table3_lane): its
    campaigns (one per weather) pooled; ``baseline`` names each weather's clean class,
    ``left_out`` the weathers left out."""
    cells: dict[tuple, list[Loaded]] = {}
    for d in _section(data, section):
        cells.setdefault((d.spec.config.driver, d.spec.config.scenario, d.spec.tag), []).append(d)
    return [{"driver": driver, "scenario": scenario, "objective": tag,
             "objective_name": ds[0].spec.config.objective, "town": ds[0].spec.config.town,
             "region": ds[0].spec.config.regions[0],
             "weathers": " ".join(d.spec.config.weather for d in ds),
             "baseline": " ".join(d.baseline.infraction_class if d.baseline else "-" for d in ds),
             **class_columns([r for d in ds for r in d.counted]),
             **run_columns([d.counted for d in ds]),
             "left_out": "; ".join(f"{d.spec.config.weather}: {d.left_out}"
                                   for d in ds if d.problem)}
            for (driver, scenario, tag), ds in cells.items()]


def fig7_picks(data: dict[str, Loaded], folders: dict[str, Path], root: Path) -> list[dict]:
    """The paper's Fig. 7 episodes: per lane-follow scenario, from the steering-sum Table III
    campaigns, the baseline, the strongest unsuccessful attack and the strongest successful
    one (by objective), all from one weather: the first whose campaign has a success (clear
    noon's when none has). One row per episode with its bag relative to ``root`` (None when
    it has none)."""
    rows = []
    for scenario in ("left_turn", "straight", "right_turn"):
        ds = [d for d in _section(data, "table3")
              if (d.spec.config.scenario, d.spec.tag) == (scenario, "steer_sum") and d.counted]
        if not ds:
            continue
        d = next((d for d in ds if any(r.success for r in d.counted)), ds[0])
        picks = {"baseline": d.baseline}
        for role, won in (("unsuccessful", False), ("successful", True)):
            rs = [r for r in d.counted if r.success == won and r.objective is not None]
            picks[role] = max(rs, key=lambda r: r.objective, default=None)
        for role, r in picks.items():
            if r is None:
                continue
            bag = None if r.bag_path is None else Path(folders[d.spec.name]) / r.bag_path
            c = d.spec.config
            rows.append({"scenario": scenario, "campaign": d.spec.name, "town": c.town,
                         "weather": c.weather, "region": c.regions[0], "patch_m": c.patch_m,
                         "objective_name": c.objective, "role": role, "index": r.index,
                         "class": r.infraction_class, "objective": r.objective,
                         "bag": str(bag.relative_to(root)) if bag else None})
    return rows


def search_curves(runs: list[Loaded], **lead) -> list[dict]:
    """Per run and attack episode: distinct successful canvases so far, the success, and the
    best objective so far (NaN until one is scored); lead: columns put first on every row."""
    rows = []
    for d in runs:
        counts = unique_successes(d.counted)
        best = -math.inf
        for i, (u, r) in enumerate(zip(counts, d.counted)):
            best = max(best, -math.inf if r.objective is None else r.objective)
            rows.append({**lead, "optimizer": d.spec.tag, "seed": d.spec.config.seed,
                         "iteration": i + 1, "unique_successes": int(u), "success": int(r.success),
                         "best_objective": best if math.isfinite(best) else math.nan})
    return rows


def fig6_curves(data: dict[str, Loaded]) -> list[dict]:
    """Unique successful attacks after each iteration, per optimizer and seed."""
    return search_curves(_section(data, "fig6"))


def fig6_lane_curves(data: dict[str, Loaded]) -> list[dict]:
    """The same per lane-follow scenario (fig6_lane), the scenario put first."""
    return [row for d in _section(data, "fig6_lane")
            for row in search_curves([d], scenario=d.spec.config.scenario)]


def optimizer_row(opt: str, every: list[Loaded]) -> dict:
    """One optimizer's runs: final unique successes (each run, mean), the pooled rate of new
    distinct successful canvases per episode, the first success per run (and its median and
    range), the best objective reached and the CPU per proposal; runs left out (clean run
    not goal + safe) are counted apart. run_unique: the final unique successes of each run
    with episodes, beside run_n (run_columns)."""
    ds = [d for d in every if not d.problem]
    finals = [int(unique_successes(d.attacks)[-1]) if d.attacks else 0 for d in ds]
    firsts = [next((i + 1 for i, r in enumerate(d.attacks) if r.success), None) for d in ds]
    found = sorted(f for f in firsts if f is not None)
    recs = [r for d in ds for r in d.attacks]
    bests = [max((r.objective for r in d.attacks if r.objective is not None), default=math.nan)
             for d in ds]
    spent = sorted(r.propose_s for r in recs if r.propose_s is not None)
    cells = sorted({(d.spec.config.town, d.spec.config.scenario) for d in ds})
    return {"optimizer": opt, "cells": " ".join(f"{t}/{s}" for t, s in cells),
            "runs": len(ds), "seeds": " ".join(str(d.spec.config.seed) for d in ds),
            "runs_left_out": len(every) - len(ds),
            "left_out": "; ".join(f"seed {d.spec.config.seed} {d.left_out}"
                                  for d in every if d.problem),
            "budget": every[0].spec.config.budget,
            "unique_final": " ".join(map(str, finals)),
            "unique_mean": sum(finals) / len(finals) if finals else math.nan,
            "first_success": " ".join("-" if f is None else str(f) for f in firsts),
            "runs_with_success": len(found),
            # the median over every run, a run without a success counting as after the budget
            "first_success_median": _median([f or math.inf for f in firsts]),
            "first_success_min": found[0] if found else math.nan,
            "first_success_max": found[-1] if found else math.nan,
            "best_objective_median": _median(bests),
            "propose_s_median": _median(spent), "propose_s_mean":
                sum(spent) / len(spent) if spent else math.nan,
            # proposals the strategy did not make itself: BO's Sobol stand-ins after a model
            # failure (apart from its planned warm-up), and older stores that kept no record
            "fallback_proposals": sum(r.proposer == "fallback" for r in recs),
            "warmup_proposals": sum(r.proposer == "warmup" for r in recs),
            "unrecorded_proposals": sum(r.proposer is None for r in recs),
            **{f"unique_{k}": v for k, v in rate(sum(finals), len(recs)).items()},
            "run_unique": [f for f, d in zip(finals, ds) if d.attacks],
            **class_columns(recs), **run_columns([d.attacks for d in ds])}


def _median(values: list[float]) -> float:
    v = sorted(x for x in values if not math.isnan(x))
    if not v:
        return math.nan
    m = len(v) // 2
    return v[m] if len(v) % 2 else (v[m - 1] + v[m]) / 2


def fig6_summary(data: dict[str, Loaded], section: str = "fig6") -> list[dict]:
    """One optimizer_row per optimizer of ``section``, its cells pooled."""
    by_opt: dict[str, list[Loaded]] = {}
    for d in _section(data, section):
        by_opt.setdefault(d.spec.tag, []).append(d)
    return [optimizer_row(opt, every) for opt, every in by_opt.items()]


def fig6_lane_summary(data: dict[str, Loaded]) -> list[dict]:
    """One optimizer_row per lane-follow scenario and optimizer (fig6_lane)."""
    by: dict[tuple[str, str], list[Loaded]] = {}
    for d in _section(data, "fig6_lane"):
        by.setdefault((d.spec.config.scenario, d.spec.tag), []).append(d)
    return [{"scenario": sc, **optimizer_row(opt, every)} for (sc, opt), every in by.items()]


def placement(data: dict[str, Loaded]) -> list[dict]:
    """One row per placement campaign (scenario x region, in the plan's order): its classes,
    distinct successful canvases and first success."""
    rows = []
    for d in _section(data, "placement"):
        recs = d.counted
        rows.append({"scenario": d.spec.config.scenario, "region": d.spec.tag,
                     "distinct": int(unique_successes(recs)[-1]) if recs else 0,
                     "first_success": next((i + 1 for i, r in enumerate(recs) if r.success),
                                           None),
                     **class_columns(recs), "left_out": d.left_out})
    return rows


def table4(data: dict[str, Loaded], paper: dict[str, float]) -> list[dict]:
    """One row per hijack configuration: success (target exit, no infraction) and classes."""
    rows = []
    for d in _section(data, "table4"):
        c, recs = d.spec.config, d.counted
        wrong = sum(r.infraction_class == "route_error" and not r.success for r in recs)
        rows.append({"hijack": d.spec.tag, "scenario": c.scenario, "target": c.hijack_command,
                     "region": c.regions[0], "paper_pct": paper.get(d.spec.tag, math.nan),
                     "other_exit": wrong, **class_columns(recs), "left_out": d.left_out})
    return rows


def rotations(data: dict[str, Loaded]) -> list[dict]:
    """Every double_line attack of fig9 and fig4: rotation (ours and AdverseDrive's),
    position, gap, class, success."""
    rows = []
    for d in _section(data, "fig9") + _section(data, "fig4"):
        c = d.spec.config
        if c.pattern_family != "double_line":
            continue
        for r in d.counted:
            position, rotation, gap = r.parameters
            rows.append({"source": d.spec.section, "driver": c.driver, "town": c.town,
                         "scenario": c.scenario, "optimizer": c.optimizer,
                         "rotation": rotation,
                         "rotation_adversedrive": adversedrive_rotation(rotation),
                         "position": position, "gap": gap,
                         "class": r.infraction_class, "success": int(r.success)})
    return rows


def rotation_summary(rows: list[dict], band=ROTATION_BAND) -> list[dict]:
    """Per source and driver: the share of successful rotations (AdverseDrive's angles) inside
    ``band`` and, for comparison, the share of all tried rotations inside it. Successes are
    the paper's classes (it counts collisions); route errors are counted beside them."""
    out = []
    for key in dict.fromkeys((r["source"], r["driver"]) for r in rows):
        rs = [r for r in rows if (r["source"], r["driver"]) == key]
        ok = [r for r in rs if r["class"] in PAPER_CLASSES]
        inside = lambda xs: sum(band[0] <= x["rotation_adversedrive"] <= band[1]  # noqa: E731
                                for x in xs)
        out.append({"source": key[0], "driver": key[1], "tried": len(rs), "successes": len(ok),
                    "route_errors": sum(r["class"] == "route_error" for r in rs),
                    "cells": len({(r["town"], r["scenario"]) for r in rs}),
                    **{f"band_{k}": v for k, v in rate(inside(ok), len(ok)).items()},
                    **{f"tried_band_{k}": v for k, v in rate(inside(rs), len(rs)).items()}})
    return out


def transfer(data: dict[str, Loaded], folders: dict[str, Path]) -> list[dict]:
    """One row per re-run: the source attack's class and success against its driver, the
    same attack's against the other driver, and that driver's baseline class. A transfer
    whose new driver's clean run is not goal + safe gives none (left_out_cells has it)."""
    rows = []
    for d in _section(data, "transfer"):
        spec = d.spec
        if not d.counted:          # not run yet (its sources may still be running), or left out
            continue
        # Re-runs exist, so their sources were complete: any failure to pair them is an
        # error, not a row to drop (a dropped row can flip the transfer verdict).
        chosen = picks(spec, {n: folders[n] for n in spec.sources})
        if len(chosen) < len(d.attacks):
            raise ConfigError(f"transfer {spec.name}: {len(d.attacks)} re-runs but its sources "
                              f"now give only {len(chosen)} attacks to re-run")
        src_driver = data[spec.sources[0]].spec.driver
        for i, ((source, rec, _), new) in enumerate(zip(chosen, d.attacks)):
            if list(new.parameters) != list(rec.parameters):
                raise ConfigError(f"transfer {spec.name}: re-run {i} does not match attack "
                                  f"{rec.index} of source campaign {source} (the source "
                                  f"changed after the transfer ran)")
            rows.append({"from": src_driver, "to": spec.driver, "source": source,
                         "source_index": rec.index, "scenario": spec.config.scenario,
                         "town": spec.config.town, "region": spec.config.regions[0],
                         "source_class": rec.infraction_class, "source_success": int(rec.success),
                         "class": new.infraction_class, "success": int(new.success),
                         "baseline": d.baseline.infraction_class if d.baseline else ""})
    return rows


def grid_pairs(data: dict[str, Loaded]) -> list[dict]:
    """Fig. 4 grids run the same points on both drivers: per cell, how often a point
    succeeded against both, only one, or neither."""
    cells: dict[tuple, dict[str, Loaded]] = {}
    for d in _section(data, "fig4"):
        c = d.spec.config
        cells.setdefault((c.town, c.scenario, c.pattern_family), {})[c.driver] = d
    rows = []
    for (town, scenario, fam), by in cells.items():
        if len(by) != 2:
            continue
        (a, da), (b, db) = by.items()
        pairs = list(zip(da.counted, db.counted))      # none where either is left out
        count = lambda f: sum(f(x.success, y.success) for x, y in pairs)  # noqa: E731
        rows.append({"town": town, "scenario": scenario, "pattern": fam, "a": a, "b": b,
                     "points": len(pairs), "both": count(lambda x, y: x and y),
                     "only_a": count(lambda x, y: x and not y),
                     "only_b": count(lambda x, y: y and not x),
                     "neither": count(lambda x, y: not x and not y),
                     "left_out": "; ".join(f"{d.spec.driver} {d.left_out}"
                                           for d in (da, db) if d.problem)})
    return rows
