"""Driver specs: a built-in name, or ``package.module:Class`` for any class with the driver
interface (``act(obs) -> Control``, optional ``reset()``)."""
from __future__ import annotations

import importlib

from ..errors import ConfigError
from .base import Driver

# Networks of a shipped architecture with other weights: name -> (architecture, weights file).
VARIANTS = {
    "cil_defended": ("cil", "cil_defended.pt"),    # fine-tuned on painted lines (learning/defence.py)
    "cil_corners": ("cil", "cil_corners.pt"),      # trained in town_a and town01 (CARLA's corners)
    "pilotnet_corners": ("pilotnet", "pilotnet_corners.pt"),   # the same data
    "cil_carla": ("cil", "cil_carla.pt"),          # the paper's way: town_a and CARLA's Town01
}
BUILTIN = ("expert", "cil", "pilotnet", "bc_small", "rl", "rl_lanes", *VARIANTS)
# Every built-in driver with weights: name -> (architecture, file in weights/).
# bc_small: the RL pipeline's network, cloned only; rl: a policy trained on reward, CARLA's
# baseline (a2c) or a PPO snapshot of that network (none ships: weights/rl.pt is absent);
# rl_lanes: the same agent from the reward with the lane terms charged per step, an ablation
# that drives clean where CARLA's reward does not (docs/model-card.md).
WEIGHTS = {"cil": ("cil", "cil.pt"), "pilotnet": ("pilotnet", "pilotnet.pt"),
           "bc_small": ("rl", "bc_small.pt"), "rl": ("rl", "rl.pt"),
           "rl_lanes": ("rl", "rl_lanes.pt"), **VARIANTS}
EXTERNAL = "external"       # the graph starts no driver; any contract-honouring node answers


def shipped() -> tuple[str, ...]:
    """The built-in drivers that can drive here: no weights needed, or their file present."""
    from .learned import WEIGHTS_DIR
    return tuple(d for d in BUILTIN if d not in WEIGHTS or (WEIGHTS_DIR / WEIGHTS[d][1]).is_file())


def describe() -> str:
    return f"{', '.join(BUILTIN)}, {EXTERNAL}, or package.module:Class"


def check_spec(spec: str) -> None:
    if spec in BUILTIN or spec == EXTERNAL:
        return
    if ":" not in spec or not all(spec.split(":", 1)):
        raise ConfigError(f"unknown driver {spec!r}; valid drivers: {describe()}")


def make_driver(spec: str) -> Driver:
    """Instantiate a driver. Raises ConfigError / WeightsError with one-line messages."""
    check_spec(spec)
    if spec == "expert":
        from .expert import ExpertDriver
        return ExpertDriver()
    if spec in ("cil", "pilotnet"):
        from .learned import CILDriver, PilotNetDriver
        return (CILDriver if spec == "cil" else PilotNetDriver)(num_threads=1)
    if spec in VARIANTS:
        from .learned import WEIGHTS_DIR, CILDriver, PilotNetDriver
        arch, weights = VARIANTS[spec]
        driver = (CILDriver if arch == "cil" else PilotNetDriver)(WEIGHTS_DIR / weights,
                                                                  num_threads=1)
        driver.name = spec
        return driver
    if spec == "rl":                  # either network, as long as it learned from reward
        from .a2c import A2CDriver, holds_a2c
        from .rl import REWARD_WEIGHTS_FILE, RLDriver
        if holds_a2c(REWARD_WEIGHTS_FILE):
            return A2CDriver(REWARD_WEIGHTS_FILE, num_threads=1)
        return RLDriver(num_threads=1, from_reward=True)
    if spec == "rl_lanes":
        from .a2c import A2CDriver
        from .learned import WEIGHTS_DIR
        driver = A2CDriver(WEIGHTS_DIR / WEIGHTS[spec][1], num_threads=1)
        driver.name = spec
        return driver
    if spec == "bc_small":
        from .rl import RLDriver
        return RLDriver(num_threads=1)
    if spec == EXTERNAL:
        raise ConfigError("the external driver is a separate node, not a class")
    module, _, cls = spec.partition(":")
    try:
        obj = getattr(importlib.import_module(module), cls)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"cannot load driver {spec!r}: {exc}") from None
    if not isinstance(obj, type):
        raise ConfigError(f"driver {spec!r} is not a class (got {type(obj).__name__})")
    try:
        driver = obj()
    except Exception as exc:          # noqa: BLE001 - someone else's class: say what it raised
        raise ConfigError(f"driver {spec!r} could not be created: "
                          f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")
    if not callable(getattr(driver, "act", None)):
        raise ConfigError(f"driver {spec!r} has no act(observation) method")
    if not hasattr(driver, "name") or driver.name == "driver":
        driver.name = spec
    return driver
