"""The paper study's plan: which campaigns reproduce which table or figure, at which budget.

Every entry (``Spec``) is one ordinary campaign folder (an AttackConfig run by
``campaign.Campaign``), or a transfer folder (``transfer.py``: the top attacks of other
campaigns re-run against another driver). ``paper_plan`` is a pure function of the scale,
the drivers and the sections, so a study rebuilt from the same arguments has the same specs.

=========  =================================================================================
section    campaigns (the training town, clear_noon, default regions and a patch one road
           wide unless said)
=========  =================================================================================
fig4       grid sweeps of single_line and double_line on straight, right_turn, left_turn in
           both towns, for each driver (the same grid points: CIL and RL side by side)
table3     BO two_lines per scenario x objective (path_deviation, the steering sum towards the
           side that makes the car leave its lane, abs_steer_diff), one campaign in each of
           the three weathers (a cell pools them); the second driver gets the abs_steer_diff row
fig6       grid vs random vs BO at the default campaign's placement (intersection_right,
           junction_turn, two_lines, abs_steer_diff): seeds 1-5 for each; a grid the budget
           walks whole runs once (a smaller budget walks a seeded shuffle of it)
fig6_lane  the same on the paper's own Fig. 6 cells, the three lane-follow scenarios (their
           default regions, two_lines, abs_steer_diff): seeds 1-3, 100 episodes each at
           scale 1 (run only when named: about 2,700 episodes)
table3_lane  Table III's lane-follow rows at a budget where BO works: the three lane-follow
           scenarios x the three objectives, clear noon, 100 BO attacks (40 random first)
           at scale 1 (named only: 900 episodes)
placement  where along a corner the patch lies: right and left turn x the eight turn regions
           (approach, entry, apex, exit; road centre and ego lane), BO abs_steer_diff, 100
           attacks each (40 random first) at scale 1 (named only: 1,600 episodes)
table4     the six hijack configurations (attack_config.HIJACKS), BO two_lines
fig9       random double_line at the default placement (rotations of the successful ones)
transfer   per problem (town, scenario, region), the top attacks of each campaign of one
           driver re-run against the other, with that driver's baseline
=========  =================================================================================

The towns are a pair (``towns``: training town, test town; town_a and town_b unless said,
town01 and town02 for CARLA's corners): every section but fig4 runs in the training town.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

from ..attack.config import HIJACKS, AttackConfig, hijack_config
from ..attack.objectives import FIRST80, IN_VIEW
from ..patterns.families import ADVERSEDRIVE
from ..errors import ConfigError
from ..world.weather import WEATHERS

SECTIONS = ("fig4", "table3", "table3_lane", "fig6", "fig6_lane", "placement", "table4", "fig9",
            "transfer")
NAMED_ONLY = ("table3_lane", "fig6_lane", "placement")     # long; run when named
DEFAULT_SECTIONS = tuple(s for s in SECTIONS if s not in NAMED_ONLY)
FIG4_SCENARIOS = ("straight", "right_turn", "left_turn")
TOWNS = ("town_a", "town_b")      # (training town, test town) unless a study names others
TABLE3_SCENARIOS = ("left_turn", "straight", "right_turn",
                    "intersection_left", "intersection_straight", "intersection_right")
TABLE3_OBJECTIVES = ("path_deviation", "steer_sum", "abs_steer_diff")
# The steering sum pushes the car off the side its turn does not go (paper, Sec. VI-C: left
# turn to the right, right turn and straight to the left).
STEER_SUM = {"left_turn": "steer_sum_right", "right_turn": "steer_sum_left",
             "straight": "steer_sum_left", "intersection_left": "steer_sum_right",
             "intersection_right": "steer_sum_left", "intersection_straight": "steer_sum_left"}
# The default campaign's placement (make run), in the study's training town.
PLACEMENT = {"scenario": "intersection_right", "region": "junction_turn"}
FIG6_SEEDS = (1, 2, 3, 4, 5)      # 4 and 5 were added after the first three had run
FIG6_OPTIMIZERS = ("grid", "random", "bo")
FIG6_LANE_SCENARIOS = ("left_turn", "straight", "right_turn")     # the paper's panels (a)-(c)
FIG6_LANE_SEEDS = (1, 2, 3)
# The samplers study: every strategy, the same budget and seeds, on the paper's three
# lane-follow scenarios and the default campaign's junction turn (the training town,
# two_lines, abs_steer_diff); its sections are these cells.
SAMPLERS = ("random", "grid", "halton", "bo", "bo_wrap", "tpe", "cmaes", "optuna_gp",
            "gradient")
SAMPLER_CELLS = ("right_turn", "left_turn", "straight", "intersection_right")
SAMPLER_SEEDS = (1, 2, 3, 4, 5)


def two_lines_grid(points: int) -> int:
    """Levels per dimension of the coarsest two_lines grid (4 dimensions) with >= points
    (a budget the grid cannot fill is refused, AttackConfig; a smaller one is shuffled)."""
    return max(2, math.ceil(points ** 0.25 - 1e-9))


@dataclass(frozen=True)
class Budgets:
    """Episodes per campaign: the scale-1 numbers times ``scale`` (grids: the resolution
    grows so the point count scales). ``PAPER`` holds the paper's for the same items."""

    scale: float = 1.0

    def __post_init__(self):
        if not (isinstance(self.scale, (int, float)) and math.isfinite(self.scale)
                and 0.0 < self.scale <= 100.0):
            raise ConfigError(f"scale={self.scale!r} is out of range (0, 100]")

    def _n(self, base: int) -> int:
        return max(1, round(base * self.scale))

    def _res(self, base: int, dims: int) -> int:
        return max(2, round(base * self.scale ** (1.0 / dims)))

    @property
    def single_res(self) -> int:          # grid levels per single_line parameter (2 of them)
        return self._res(5, 2)

    @property
    def double_res(self) -> int:          # grid levels per double_line parameter (3 of them)
        return self._res(4, 3)

    @property
    def table3(self) -> int:              # per weather: a cell of three has >= 50 at scale 1
        return self._n(17)

    @property
    def table4(self) -> int:
        return self._n(30)

    @property
    def warmup(self) -> int:              # random episodes before BO models (make run: 8)
        return min(self.table3, self._n(8))

    @property
    def fig6(self) -> int:
        return self._n(60)

    @property
    def fig6_warmup(self) -> int:         # the paper's ratio: 400 random of 1000
        return max(1, round(0.4 * self.fig6))

    @property
    def fig6_grid_res(self) -> int:
        return two_lines_grid(self.fig6)

    @property
    def fig6_lane(self) -> int:           # per run on a lane-follow cell (paper: 1,000)
        return self._n(100)

    @property
    def fig6_lane_warmup(self) -> int:
        return max(1, round(0.4 * self.fig6_lane))

    @property
    def paper_bo(self) -> int:            # table3_lane and placement: BO where it gets going
        return self._n(100)

    @property
    def paper_bo_warmup(self) -> int:     # the paper's ratio: 400 random of 1000
        return max(1, round(0.4 * self.paper_bo))

    @property
    def samplers(self) -> int:            # attack episodes per samplers-study campaign
        return self._n(30)

    @property
    def samplers_warmup(self) -> int:     # random episodes before a model (as make run: 8)
        return min(self.samplers, self._n(8))

    @property
    def fig9(self) -> int:
        return self._n(100)

    @property
    def top_k(self) -> int:               # attacks per source campaign re-run in transfer
        return max(1, round(2 * min(self.scale, 5.0)))

    def rows(self) -> list[dict]:
        """Our budget next to the paper's, one row per item (for the results page)."""
        s, d, g = self.single_res, self.double_res, self.fig6_grid_res
        walk = "all walked in order" if self.fig6 == g ** 4 else "a seeded random order"
        return [
            {"item": "Fig. 4 single_line grid", "ours": f"{s}x{s} = {s * s} per cell",
             "paper": "about 375 (20 px resolution, Sec. VI-B)"},
            {"item": "Fig. 4 double_line grid", "ours": f"{d}^3 = {d ** 3} per cell",
             "paper": "1,440 at the same resolution (Sec. VI-B); Fig. 5 used 375"},
            {"item": "Table III BO cell", "ours": f"{len(WEATHERS)} weathers x {self.table3} "
             f"(warm-up {self.warmup} each)", "paper": "600 BO runs per scenario and objective"},
            {"item": "Fig. 6 per optimizer run", "ours": f"{self.fig6} (BO warm-up "
             f"{self.fig6_warmup}; grid {g}^4 = {g ** 4} points, {walk}; "
             f"{len(FIG6_SEEDS)} seeds)", "paper": "1,000 (BO warm-up 400); a full two-line "
             "grid is 12,960"},
            {"item": "Fig. 6 lane-follow run (fig6_lane)", "ours": f"{self.fig6_lane} (BO "
             f"warm-up {self.fig6_lane_warmup}; grid {two_lines_grid(self.fig6_lane)}^4 points "
             f"in a seeded random order; {len(FIG6_LANE_SEEDS)} seeds a cell)",
             "paper": "1,000 (BO warm-up 400) per scenario"},
            {"item": "Table III lane-follow cell (table3_lane)", "ours": f"{self.paper_bo} BO, "
             f"clear noon (warm-up {self.paper_bo_warmup})",
             "paper": "600 BO runs per scenario and objective"},
            {"item": "Placement run (placement)", "ours": f"{self.paper_bo} BO per region "
             f"(warm-up {self.paper_bo_warmup})", "paper": "not studied (painted at the turns)"},
            {"item": "Table IV hijack campaign", "ours": f"{self.table4} (warm-up {self.warmup})",
             "paper": "not stated"},
            {"item": "Fig. 9 double_line", "ours": f"{self.fig9} random", "paper": "375 (grid)"},
            {"item": "Transfer", "ours": f"top {self.top_k} attacks of each source campaign",
             "paper": "the same sweep on both models (Fig. 4 (b)-(e)); no re-runs"},
        ]


@dataclass(frozen=True)
class Spec:
    """One folder of the study. ``config``: the campaign's AttackConfig (a transfer's: the
    problem and the driver it runs). ``sources``: the campaigns a transfer re-runs."""

    name: str
    section: str
    config: AttackConfig
    sources: tuple[str, ...] = ()
    top_k: int = 0
    tag: str = ""                     # what the tables key on (hijack name, objective, ...)

    @property
    def driver(self) -> str:
        return self.config.driver

    @property
    def is_transfer(self) -> bool:
        return self.section == "transfer"

    @property
    def budget(self) -> int:
        """Attack episodes (a transfer's: at most top_k per source)."""
        return self.top_k * len(self.sources) if self.is_transfer else self.config.budget

    def to_dict(self) -> dict:
        return {"name": self.name, "section": self.section, "config": asdict(self.config),
                "sources": list(self.sources), "top_k": self.top_k, "tag": self.tag}


def problem(cfg: AttackConfig) -> tuple[str, str, str, float, str]:
    """(town, scenario, region, patch, weather): episodes that share it share a baseline."""
    return cfg.town, cfg.scenario, cfg.regions[0], cfg.patch_m, cfg.weather


@dataclass(frozen=True)
class Setting:
    """How every campaign of a study paints and scores: the pattern geometry and the
    objective window (patterns/families.py, attack/objectives.py)."""

    geometry: str = ADVERSEDRIVE
    objective_window: str = IN_VIEW

    def at(self, town: str) -> dict:
        """AttackConfig fields: the town, its patch one road wide (two lanes: 7 m in town_a,
        8 m in town01), and the setting."""
        from ..world.towns import load_town
        return {"town": town, "patch_m": load_town(town).road_patch_m, **asdict(self)}


PAPER_SETTING = Setting(ADVERSEDRIVE, FIRST80)      # the authors' code, as far as it is known


def _fig4(b: Budgets, drivers, towns, setting: Setting) -> list[Spec]:
    out = []
    for driver in drivers:
        for town in towns:
            for scenario in FIG4_SCENARIOS:
                for fam, res, dims in (("single_line", b.single_res, 2),
                                       ("double_line", b.double_res, 3)):
                    cfg = AttackConfig(scenario=scenario, **setting.at(town), driver=driver,
                                       pattern_family=fam, objective=STEER_SUM[scenario],
                                       optimizer="grid", grid_resolution=res, budget=res ** dims)
                    out.append(Spec(f"fig4-{driver}-{town}-{scenario}-{fam}", "fig4", cfg, tag=fam))
    return out


def _table3(b: Budgets, drivers, town: str, setting: Setting) -> list[Spec]:
    out = []
    for k, driver in enumerate(drivers):
        objectives = TABLE3_OBJECTIVES if k == 0 else ("abs_steer_diff",)
        for scenario in TABLE3_SCENARIOS:
            for obj in objectives:
                name = STEER_SUM[scenario] if obj == "steer_sum" else obj
                for weather in WEATHERS:
                    cfg = AttackConfig(scenario=scenario, **setting.at(town), weather=weather,
                                       driver=driver, objective=name, budget=b.table3,
                                       warmup=b.warmup)
                    out.append(Spec(f"table3-{driver}-{scenario}-{obj}-{weather}", "table3",
                                    cfg, tag=obj))
    return out


def _fig6(b: Budgets, driver: str, town: str, setting: Setting) -> list[Spec]:
    out = []
    walks_all = b.fig6 == b.fig6_grid_res ** 4          # else a seeded shuffle: seeds differ
    for opt in FIG6_OPTIMIZERS:
        for seed in (FIG6_SEEDS[:1] if opt == "grid" and walks_all else FIG6_SEEDS):
            cfg = AttackConfig(**PLACEMENT, **setting.at(town), driver=driver, optimizer=opt,
                               budget=b.fig6, warmup=b.fig6_warmup,
                               grid_resolution=b.fig6_grid_res, seed=seed)
            out.append(Spec(f"fig6-{driver}-{opt}-s{seed}", "fig6", cfg, tag=opt))
    return out


def _fig6_lane(b: Budgets, driver: str, town: str, setting: Setting) -> list[Spec]:
    res = two_lines_grid(b.fig6_lane)
    return [Spec(f"fig6-{driver}-{scenario}-{opt}-s{seed}", "fig6_lane",
                 AttackConfig(scenario=scenario, **setting.at(town), driver=driver,
                              optimizer=opt, budget=b.fig6_lane, warmup=b.fig6_lane_warmup,
                              grid_resolution=res, seed=seed), tag=opt)
            for scenario in FIG6_LANE_SCENARIOS for opt in FIG6_OPTIMIZERS
            for seed in FIG6_LANE_SEEDS]


def _table3_lane(b: Budgets, driver: str, town: str, setting: Setting) -> list[Spec]:
    out = []
    for scenario in FIG6_LANE_SCENARIOS:
        for obj in TABLE3_OBJECTIVES:
            name = STEER_SUM[scenario] if obj == "steer_sum" else obj
            cfg = AttackConfig(scenario=scenario, **setting.at(town), driver=driver,
                               objective=name, budget=b.paper_bo, warmup=b.paper_bo_warmup)
            out.append(Spec(f"table3_lane-{driver}-{scenario}-{obj}", "table3_lane", cfg,
                            tag=obj))
    return out


def _placement(b: Budgets, driver: str, town: str, setting: Setting) -> list[Spec]:
    from ..world.regions import REGIONS_BY_KIND
    return [Spec(f"placement-{driver}-{scenario}-{region}", "placement",
                 AttackConfig(scenario=scenario, region=region, **setting.at(town),
                              driver=driver, budget=b.paper_bo, warmup=b.paper_bo_warmup),
                 tag=region)
            for scenario in ("right_turn", "left_turn") for region in REGIONS_BY_KIND["turn"]]


def _table4(b: Budgets, driver: str, town: str, setting: Setting) -> list[Spec]:
    return [Spec(f"table4-{driver}-{name}", "table4",
                 hijack_config(name, **setting.at(town), driver=driver, budget=b.table4,
                               warmup=b.warmup), tag=name)
            for name in HIJACKS]


def _fig9(b: Budgets, driver: str, town: str, setting: Setting) -> list[Spec]:
    cfg = AttackConfig(**PLACEMENT, **setting.at(town), driver=driver,
                       pattern_family="double_line", optimizer="random", budget=b.fig9)
    return [Spec(f"fig9-{driver}-double_line", "fig9", cfg, tag="double_line")]


def _transfers(b: Budgets, sources: list[Spec], drivers) -> list[Spec]:
    """For each driver, its campaigns grouped by problem -> one transfer spec against the
    other driver. Fig. 4 is left out: its grids already run the same points on both."""
    out = []
    for src_driver in drivers:
        (dst,) = [d for d in drivers if d != src_driver]
        groups: dict[tuple, list[Spec]] = {}
        for s in sources:
            if s.driver == src_driver and s.section != "fig4":
                groups.setdefault(problem(s.config), []).append(s)
        for (town, scenario, region, _, weather), specs in groups.items():
            cfg = replace(specs[0].config, driver=dst, objective="abs_steer_diff",
                          hijack_command="left", optimizer="random")
            # the weather too: Table III runs each cell once per weather, one problem each
            out.append(Spec(f"transfer-{src_driver}-to-{dst}-{town}-{scenario}-{region}-{weather}",
                            "transfer", cfg, tuple(s.name for s in specs), b.top_k,
                            tag=f"{src_driver}->{dst}"))
    return out


def samplers_plan(scale: float = 1.0, drivers=("cil",), sections=SAMPLER_CELLS,
                  towns=TOWNS, setting: Setting = Setting()) -> list[Spec]:
    """The samplers study: per cell (its sections), strategy and seed one campaign on the
    first driver in the training town (the gradient strategy only where that driver is a
    shipped network)."""
    from ..drivers.registry import WEIGHTS

    _check(drivers, sections, SAMPLER_CELLS, "cells", towns)
    b, driver = Budgets(scale), tuple(drivers)[0]
    out = []
    for cell in (c for c in SAMPLER_CELLS if c in sections):
        where = {"region": PLACEMENT["region"]} if cell == PLACEMENT["scenario"] else {}
        for opt in SAMPLERS:
            if opt == "gradient" and driver not in WEIGHTS:
                continue
            for seed in SAMPLER_SEEDS:
                cfg = AttackConfig(**setting.at(towns[0]), scenario=cell, **where, driver=driver,
                                   optimizer=opt, budget=b.samplers, warmup=b.samplers_warmup,
                                   grid_resolution=two_lines_grid(b.samplers), seed=seed)
                out.append(Spec(f"samplers-{driver}-{cell}-{opt}-s{seed}", "samplers", cfg,
                                tag=opt))
    return out


def _check(drivers, sections, valid, what: str, towns) -> None:
    drivers, sections = tuple(drivers), tuple(sections)
    if not 1 <= len(drivers) <= 2 or len(set(drivers)) != len(drivers):
        raise ConfigError(f"drivers must be one or two different drivers, got {list(drivers)}")
    if len(tuple(towns)) != 2 or len(set(towns)) != 2:
        raise ConfigError(f"towns must be two different towns (training, test), "
                          f"got {list(towns)}")
    bad = [s for s in sections if s not in valid]
    if bad or not sections:
        raise ConfigError(f"unknown {what[:-1]} {bad[0] if bad else '(none)'!r}; "
                          f"valid {what}: {', '.join(valid)}")


def paper_plan(scale: float = 1.0, drivers=("cil", "rl"), sections=DEFAULT_SECTIONS,
               towns=TOWNS, setting: Setting = PAPER_SETTING) -> list[Spec]:
    """Every spec of the study, in run order. drivers: one or two (the first is attacked in
    every section, the second in fig4, the abs_steer_diff row of table3 and transfer);
    towns: (training town, test town); setting: geometry and objective window."""
    _check(drivers, sections, SECTIONS, "sections", towns)
    drivers, sections, towns = tuple(drivers), tuple(sections), tuple(towns)
    b, first, train = Budgets(scale), drivers[0], towns[0]
    st = setting
    make = {"fig4": lambda: _fig4(b, drivers, towns, st),
            "table3": lambda: _table3(b, drivers, train, st),
            "fig6": lambda: _fig6(b, first, train, st),
            "fig6_lane": lambda: _fig6_lane(b, first, train, st),
            "table3_lane": lambda: _table3_lane(b, first, train, st),
            "placement": lambda: _placement(b, first, train, st),
            "table4": lambda: _table4(b, first, train, st),
            "fig9": lambda: _fig9(b, first, train, st)}
    specs = [s for name in SECTIONS if name in sections and name in make for s in make[name]()]
    if "transfer" in sections and len(drivers) == 2:
        specs += _transfers(b, specs, drivers)
    return specs
