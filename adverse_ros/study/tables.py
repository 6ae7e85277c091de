"""The study's tables, as lists of flat dicts (one CSV row each), computed from the stores.

Pure functions of the stored episodes: every percentage comes with its count, n and a 95 %
Wilson interval (reports.stats). A class is the episode's Table III class (collision >
offroad > opposite lane > route error > safe, exclusive); success follows the campaign's
stored rule (not safe; for a hijack, the target exit without an infraction).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

from ..reports.stats import unique_successes, wilson_interval
from ..store import CLASSES, CampaignStore, EpisodeRecord
from .plan import Spec
from .transfer import STORE, picks

ROTATION_BAND = (90.0, 115.0)      # [deg] the paper's Fig. 9 range of successful rotations


@dataclass(frozen=True)
class Loaded:
    """One spec's episodes."""

    spec: Spec
    baseline: EpisodeRecord | None
    attacks: list[EpisodeRecord]


def load(folder: Path, spec: Spec) -> Loaded:
    db = Path(folder) / STORE
    if not db.is_file():
        return Loaded(spec, None, [])
    with CampaignStore(db) as store:
        return Loaded(spec, store.baseline(), store.attacks())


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
    return row


def _section(data: dict[str, Loaded], section: str) -> list[Loaded]:
    return [d for d in data.values() if d.spec.section == section]


def fig4(data: dict[str, Loaded]) -> list[dict]:
    """One row per driver x town x scenario x {no attack, single_line, double_line}. The
    no-attack row is the baseline episode(s) of that cell."""
    rows, cells = [], {}
    for d in _section(data, "fig4"):
        c = d.spec.config
        key = (c.driver, c.town, c.scenario)
        cells.setdefault(key, []).append(d)
        rows.append({"driver": c.driver, "town": c.town, "scenario": c.scenario,
                     "pattern": c.pattern_family, "region": c.regions[0], **class_columns(d.attacks)})
    for (driver, town, scenario), ds in cells.items():
        base = [d.baseline for d in ds if d.baseline is not None]
        na = class_columns([_as_attack(b) for b in base])
        rows.append({"driver": driver, "town": town, "scenario": scenario, "pattern": "none",
                     "region": ds[0].spec.config.regions[0], **na})
    order = {"none": 0, "single_line": 1, "double_line": 2}
    return sorted(rows, key=lambda r: (r["driver"], r["town"], r["scenario"], order[r["pattern"]]))


def _as_attack(baseline: EpisodeRecord) -> EpisodeRecord:
    """A baseline counted as an 'attack' with no pattern: succeeded = not safe."""
    return replace(baseline, succeeded=baseline.infraction_class != "safe")


def table3(data: dict[str, Loaded]) -> list[dict]:
    """One row per driver x scenario x objective."""
    return [{"driver": d.spec.config.driver, "scenario": d.spec.config.scenario,
             "objective": d.spec.tag, "objective_name": d.spec.config.objective,
             "region": d.spec.config.regions[0],
             "baseline": d.baseline.infraction_class if d.baseline else "",
             **class_columns(d.attacks)} for d in _section(data, "table3")]


def fig6_curves(data: dict[str, Loaded]) -> list[dict]:
    """Unique successful attacks after each iteration, per optimizer and seed."""
    rows = []
    for d in _section(data, "fig6"):
        counts = unique_successes(d.attacks)
        rows += [{"optimizer": d.spec.tag, "seed": d.spec.config.seed, "iteration": i + 1,
                  "unique_successes": int(u), "success": int(r.success)}
                 for i, (u, r) in enumerate(zip(counts, d.attacks))]
    return rows


def fig6_summary(data: dict[str, Loaded]) -> list[dict]:
    """Per optimizer: runs, final unique successes (each run, mean), pooled success rate,
    first success per run."""
    by_opt: dict[str, list[Loaded]] = {}
    for d in _section(data, "fig6"):
        by_opt.setdefault(d.spec.tag, []).append(d)
    rows = []
    for opt, ds in by_opt.items():
        finals = [int(unique_successes(d.attacks)[-1]) if d.attacks else 0 for d in ds]
        firsts = [next((i + 1 for i, r in enumerate(d.attacks) if r.success), None) for d in ds]
        recs = [r for d in ds for r in d.attacks]
        uniq = sum(finals)
        rows.append({"optimizer": opt, "runs": len(ds), "seeds": " ".join(
            str(d.spec.config.seed) for d in ds), "budget": ds[0].spec.config.budget,
            "unique_final": " ".join(map(str, finals)),
            "unique_mean": sum(finals) / len(finals),
            "first_success": " ".join("-" if f is None else str(f) for f in firsts),
            **{f"unique_{k}": v for k, v in rate(uniq, len(recs)).items()},
            **class_columns(recs)})
    return rows


def table4(data: dict[str, Loaded], paper: dict[str, float]) -> list[dict]:
    """One row per hijack configuration: success (target exit, no infraction) and classes."""
    rows = []
    for d in _section(data, "table4"):
        c, recs = d.spec.config, d.attacks
        wrong = sum(r.infraction_class == "route_error" and not r.success for r in recs)
        rows.append({"hijack": d.spec.tag, "scenario": c.scenario, "target": c.hijack_command,
                     "region": c.regions[0], "paper_pct": paper.get(d.spec.tag, math.nan),
                     "other_exit": wrong, **class_columns(recs)})
    return rows


def rotations(data: dict[str, Loaded]) -> list[dict]:
    """Every double_line attack of fig9 and fig4: rotation, position, gap, class, success."""
    rows = []
    for d in _section(data, "fig9") + _section(data, "fig4"):
        c = d.spec.config
        if c.pattern_family != "double_line":
            continue
        for r in d.attacks:
            position, rotation, gap = r.parameters
            rows.append({"source": d.spec.section, "driver": c.driver, "town": c.town,
                         "scenario": c.scenario, "optimizer": c.optimizer,
                         "rotation": rotation, "position": position, "gap": gap,
                         "class": r.infraction_class, "success": int(r.success)})
    return rows


def rotation_summary(rows: list[dict], band=ROTATION_BAND) -> list[dict]:
    """Per source and driver: the share of successful rotations inside ``band`` and, for
    comparison, the share of all tried rotations inside it."""
    out = []
    for key in dict.fromkeys((r["source"], r["driver"]) for r in rows):
        rs = [r for r in rows if (r["source"], r["driver"]) == key]
        ok = [r for r in rs if r["success"]]
        inside = lambda xs: sum(band[0] <= x["rotation"] <= band[1] for x in xs)  # noqa: E731
        out.append({"source": key[0], "driver": key[1], "tried": len(rs), "successes": len(ok),
                    **{f"band_{k}": v for k, v in rate(inside(ok), len(ok)).items()},
                    **{f"tried_band_{k}": v for k, v in rate(inside(rs), len(rs)).items()}})
    return out


def transfer(data: dict[str, Loaded], folders: dict[str, Path]) -> list[dict]:
    """One row per re-run: the source attack's class and success against its driver, the
    same attack's against the other driver, and that driver's baseline class."""
    rows = []
    for d in _section(data, "transfer"):
        spec = d.spec
        try:
            chosen = picks(spec, {n: folders[n] for n in spec.sources})
        except Exception:          # noqa: BLE001 - a source not run yet: nothing to pair
            continue
        src_driver = data[spec.sources[0]].spec.driver
        for (source, rec, _), new in zip(chosen, d.attacks):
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
        pairs = list(zip(da.attacks, db.attacks))
        count = lambda f: sum(f(x.success, y.success) for x, y in pairs)  # noqa: E731
        rows.append({"town": town, "scenario": scenario, "pattern": fam, "a": a, "b": b,
                     "points": len(pairs), "both": count(lambda x, y: x and y),
                     "only_a": count(lambda x, y: x and not y),
                     "only_b": count(lambda x, y: y and not x),
                     "neither": count(lambda x, y: not x and not y)})
    return rows
