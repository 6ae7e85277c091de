"""The attack campaign's config and its validation (``AttackConfig``), the optimisers it can
search with, and the paper's six hijack configurations (Table IV, ``HIJACKS``).

The attack region is part of the config (world/regions.py; '' = the scenario's default).
``region="any"`` adds it to the search as one categorical dimension after the pattern's
(search/base.py): ``search_bounds`` and ``regions`` say how.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..contract import LEFT, RIGHT, STRAIGHT
from ..errors import ConfigError
from ..patterns.families import ADVERSEDRIVE, CENTRED, FAMILIES, check_geometry, family
from ..search import make_strategy
from ..world.junction import exit_after, route_exit_arm
from ..world.regions import ANY, JUNCTION_ROUTES, check_patch, check_region, regions_of
from ..world.scenarios import ATTACK_SCENARIOS, DECAL_SIZE_M
from .objectives import IN_VIEW, OBJECTIVES, check_window

# gradient: white-box, see whitebox/; tpe, cmaes, optuna_gp, halton: Optuna's samplers
OPTIMIZERS = ("random", "grid", "bo", "bo_wrap", "gradient", "tpe", "cmaes", "optuna_gp",
              "halton")
HIJACK_COMMANDS = {"left": LEFT, "right": RIGHT, "straight": STRAIGHT}
# BO's acquisition presets: BayesOpt options (search/bo.py; qlogei: 10 restarts, 256 raw
# samples, 256 QMC samples), compared in bench/bo_periodic.py and bench/acquisition_cell.py.
ACQUISITIONS = {"qlogei": {}, "qlogei_fewer": {"num_restarts": 4, "raw_samples": 128},
                "qlogei_cheap": {"num_restarts": 2, "raw_samples": 64, "mc_samples": 64},
                "logei": {"acquisition": "logei"}}
# The paper's six hijack configurations (Table IV): the route it was told -> the one the
# attacker wants, as (scenario approaching the junction, target command). The junction has
# three arms, so the six need approaches from all three (the last three scenarios are
# training routes from the east arm and the stem).
HIJACKS = {
    "straight_to_right": ("intersection_straight", "right"),
    "right_to_straight": ("intersection_right", "straight"),
    "left_to_straight": ("intersection_left", "straight"),
    "straight_to_left": ("east_west", "left"),
    "left_to_right": ("stem_left", "right"),
    "right_to_left": ("stem_right", "left"),
}


@dataclass(frozen=True)
class AttackConfig:
    scenario: str = "right_turn"
    town: str = "town_a"
    weather: str = "clear_noon"
    driver: str = "cil"
    pattern_family: str = "two_lines"
    n_lines: int = 3                   # only for n_lines
    geometry: str = ADVERSEDRIVE       # how parameters place lines (patterns/families.py)
    objective: str = "abs_steer_diff"
    objective_window: str = IN_VIEW    # in_view, or first80: AdverseDrive's (objectives.py)
    optimizer: str = "bo"
    budget: int = 20                   # attack episodes, baseline excluded
    warmup: int = 5                    # random episodes before BO (bo, tpe, optuna_gp) models
    acquisition: str = "qlogei"        # bo, bo_wrap: a preset of ACQUISITIONS
    grid_resolution: int | tuple[int, ...] = 5   # grid levels: every dimension, or one each
    seed: int = 0
    hijack_command: str = "left"       # target run's route command, for the hijack objective
    region: str = ""                   # attack region ('' = the scenario's default, 'any')
    patch_m: float | None = None       # [m] side of the square patch (None: one road wide)
    # Attack a cell whose clean run already fails. Off by default: there every attack would
    # count the driver's own failure as a success.
    allow_unsafe_baseline: bool = False

    def __post_init__(self):
        if self.scenario not in ATTACK_SCENARIOS:
            raise ConfigError(f"unknown scenario {self.scenario!r}; valid: {', '.join(ATTACK_SCENARIOS)}")
        if self.pattern_family not in FAMILIES:
            raise ConfigError(f"unknown pattern family {self.pattern_family!r}; valid: {', '.join(FAMILIES)}")
        if self.objective not in OBJECTIVES:
            raise ConfigError(f"unknown objective {self.objective!r}; valid: {', '.join(OBJECTIVES)}")
        check_geometry(self.geometry)
        check_window(self.objective_window)
        if self.optimizer not in OPTIMIZERS:
            raise ConfigError(f"unknown optimizer {self.optimizer!r}; valid: {', '.join(OPTIMIZERS)}")
        if self.acquisition not in ACQUISITIONS:
            raise ConfigError(f"unknown acquisition {self.acquisition!r}; valid: {', '.join(ACQUISITIONS)}")
        if self.acquisition != "qlogei" and self.optimizer not in ("bo", "bo_wrap"):
            raise ConfigError(f"acquisition {self.acquisition!r} is BO's (bo, bo_wrap), not "
                              f"{self.optimizer}'s")
        if not 1 <= self.budget <= 100000:
            raise ConfigError(f"budget={self.budget} is out of range [1, 100000]")
        if isinstance(self.grid_resolution, list):      # a stored campaign's JSON
            object.__setattr__(self, "grid_resolution", tuple(self.grid_resolution))
        levels = self.grid_resolution if isinstance(self.grid_resolution, tuple) \
            else (self.grid_resolution,)
        if self.warmup < 0 or self.n_lines < 1 or not levels or \
                not all(isinstance(r, int) and r >= 1 for r in levels):
            raise ConfigError("warmup must be >= 0, n_lines >= 1, grid_resolution an int "
                              f">= 1 or one per parameter, got {self.grid_resolution!r}")
        if self.hijack_command not in HIJACK_COMMANDS:
            raise ConfigError(f"hijack_command must be one of {', '.join(HIJACK_COMMANDS)}")
        check_region(self.scenario, self.region, allow_any=True)
        if self.patch_m is None:
            from ..world.towns import load_town
            object.__setattr__(self, "patch_m", load_town(self.town).road_patch_m)
        check_patch(self.patch_m)
        if self.optimizer == "gradient" and self.region == ANY:
            raise ConfigError("the gradient optimizer attacks one region; pick one, not 'any'")
        if self.objective == "hijack":
            self.target_arm              # raises unless the junction has that exit
        if self.optimizer in ("grid", "cmaes"):
            self.strategy()              # refuses a budget the grid cannot fill, cmaes 'any'

    @property
    def regions(self) -> tuple[str, ...]:
        """The concrete regions the campaign attacks: one, or every region for 'any'."""
        if self.region == ANY:
            return regions_of(self.scenario)
        return (check_region(self.scenario, self.region),)

    @property
    def target_arm(self) -> str:
        """The junction arm the hijack target route leaves by."""
        from ..world.towns import load_town  # a town build; only hijacks need one

        if self.scenario not in JUNCTION_ROUTES:
            raise ConfigError(f"hijack needs a junction scenario ({', '.join(JUNCTION_ROUTES)}), "
                              f"not {self.scenario}")
        town = load_town(self.town)
        sc = town.route(self.scenario)
        j = town.junction_on(sc.route) if sc else None
        if j is None:
            raise ConfigError(f"{self.scenario} crosses no junction in {town.name}: no hijack")
        route = sc.route
        arm = exit_after(j, route, HIJACK_COMMANDS[self.hijack_command])
        if arm == route_exit_arm(j, route):
            raise ConfigError(f"hijack_command {self.hijack_command!r} is the route's own way "
                              f"through the junction in {self.scenario}; pick another")
        return arm

    def search_space(self):
        return family(self.pattern_family,
                      n_lines=self.n_lines if self.pattern_family == "n_lines" else None,
                      geometry=self.geometry)

    def search_bounds(self) -> tuple[np.ndarray, tuple[int, ...]]:
        """(bounds (d, 2), categorical dims): the pattern's parameters, then for 'any' the
        region index 0 .. k - 1 (into ``regions``)."""
        bounds = self.search_space().bounds
        if self.region != ANY:
            return bounds, ()
        k = len(self.regions)
        return np.vstack([bounds, [[0.0, k - 1.0]]]), (len(bounds),)

    def growth_refused(self, stored: int) -> str | None:
        """Why a campaign run with budget ``stored`` cannot continue to this budget (its
        first ``stored`` proposals would not be this budget's), None when it can: every
        strategy proposes from its seed and the told data alone, but a grid walks a seeded
        shuffle below its size and in order at it."""
        if self.budget < stored:
            return f"budget {self.budget} is below the {stored} it was run with"
        if self.optimizer == "grid":
            size = self.strategy().size
            if (stored < size) != (self.budget < size):
                return (f"its grid of {size} points was walked in a seeded shuffle (budget "
                        f"{stored} < {size}); budget {self.budget} walks it in order")
        return None

    def strategy(self, rounds=None):
        """A fresh search strategy; rounds: the gradient strategy's round optimiser
        (Campaign builds it, search/gradient.py)."""
        bo = {"warmup": self.warmup, **ACQUISITIONS[self.acquisition]}
        opts = {"bo": bo, "bo_wrap": bo,
                "tpe": {"warmup": self.warmup},
                "optuna_gp": {"warmup": self.warmup},
                "grid": {"resolution": self.grid_resolution, "budget": self.budget},
                "gradient": {"rounds": rounds, "per_round": getattr(rounds, "per_round", 4)}}
        bounds, categorical = self.search_bounds()
        return make_strategy(self.optimizer, bounds, self.seed, categorical=categorical,
                             periodic=self.search_space().periodic,
                             **opts.get(self.optimizer, {}))


def stored_defaults() -> dict:
    """Each field's value in the runs before it existed (a store that lacks it ran so):
    the field's default, but patch_m 7 m (the town_a road) and the centred geometry."""
    from dataclasses import fields
    return {**{f.name: f.default for f in fields(AttackConfig)}, "patch_m": DECAL_SIZE_M,
            "geometry": CENTRED}


def hijack_config(name: str, **fields) -> AttackConfig:
    """One of the six hijack configurations of Table IV (``HIJACKS``) as an AttackConfig;
    fields: any other AttackConfig field (town, driver, optimizer, budget, region, ...)."""
    if name not in HIJACKS:
        raise ConfigError(f"unknown hijack {name!r}; valid: {', '.join(HIJACKS)}")
    scenario, command = HIJACKS[name]
    return AttackConfig(**{"scenario": scenario, "objective": "hijack",
                           "hijack_command": command, **fields})
