"""Kinematic bicycle model of the ego car, referenced at the rear axle. Pure math, SI units."""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..contract import Control
from ..errors import ConfigError


@dataclass(frozen=True)
class VehicleParams:
    wheelbase_m: float = 2.9
    max_steer_deg: float = 40.0        # wheel angle at |steer| = 1
    max_accel_mps2: float = 3.5        # at throttle 1
    max_brake_mps2: float = 8.0        # at brake 1
    drag_per_s: float = 0.06           # rolling + air resistance, proportional to speed
    max_speed_mps: float = 20.0
    length_m: float = 4.6
    width_m: float = 1.9
    rear_overhang_m: float = 1.0       # rear bumper to rear axle
    mass_kg: float = 1500.0

    def __post_init__(self):
        for name in ("wheelbase_m", "max_steer_deg", "max_accel_mps2", "max_brake_mps2",
                     "max_speed_mps", "length_m", "width_m", "mass_kg"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"vehicle {name}={getattr(self, name)} must be > 0")

    @property
    def center_offset_m(self) -> float:
        """Footprint centre ahead of the rear axle [m]."""
        return self.length_m / 2 - self.rear_overhang_m


@dataclass(frozen=True)
class VehicleState:
    x: float          # rear axle [m]
    y: float
    yaw: float        # [rad]
    speed_mps: float

    @property
    def pose(self) -> tuple[float, float, float]:
        return self.x, self.y, self.yaw


def step(state: VehicleState, control: Control, dt_s: float, params: VehicleParams,
         substeps: int = 10) -> VehicleState:
    """Advance dt_s [s] under a constant control, in ``substeps`` Euler sub-steps.
    Positive steer turns right, i.e. decreases yaw."""
    c = control.clipped()
    delta = -c.steer * math.radians(params.max_steer_deg)
    tan_d = math.tan(delta)
    accel = c.throttle * params.max_accel_mps2
    x, y, yaw, v = state.x, state.y, state.yaw, state.speed_mps
    h = dt_s / substeps
    for _ in range(substeps):
        decel = c.brake * params.max_brake_mps2 + params.drag_per_s * v
        v = min(max(v + (accel - decel) * h, 0.0), params.max_speed_mps)
        x += v * math.cos(yaw) * h
        y += v * math.sin(yaw) * h
        yaw += v / params.wheelbase_m * tan_d * h
    yaw = (yaw + math.pi) % (2 * math.pi) - math.pi
    return VehicleState(x, y, yaw, v)


def footprint_points(state: VehicleState, params: VehicleParams, n_long: int = 9,
                     n_lat: int = 5) -> np.ndarray:
    """Sample grid of the car's footprint: (n_long * n_lat) x 2 [m]."""
    u = np.linspace(-params.rear_overhang_m, params.length_m - params.rear_overhang_m, n_long)
    v = np.linspace(-params.width_m / 2, params.width_m / 2, n_lat)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    c, s = math.cos(state.yaw), math.sin(state.yaw)
    return np.stack([state.x + c * uu.ravel() - s * vv.ravel(),
                     state.y + s * uu.ravel() + c * vv.ravel()], axis=1)


def stopped(state: VehicleState) -> VehicleState:
    return replace(state, speed_mps=0.0)
