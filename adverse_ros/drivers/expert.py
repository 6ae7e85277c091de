"""The expert: pure pursuit on the route plus a curvature-aware speed controller.

It drives from ground truth (pose and route) and never looks at the camera. It records the
training demonstrations of the networks.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..contract import Control, Observation
from .base import Driver


@dataclass(frozen=True)
class ExpertParams:
    wheelbase_m: float = 2.9
    max_steer_deg: float = 40.0
    cruise_mps: float = 7.0
    lateral_accel_mps2: float = 2.5     # sets the cornering speed sqrt(a * R)
    comfort_decel_mps2: float = 2.5
    lookahead_min_m: float = 2.5
    lookahead_gain_s: float = 0.35      # lookahead grows with speed
    speed_gain: float = 0.6             # throttle per m/s of speed error
    brake_gain: float = 0.4


class ExpertDriver(Driver):
    name = "expert"
    uses_ground_truth = True

    def __init__(self, params: ExpertParams | None = None):
        self.p = params or ExpertParams()
        self._route_key = None
        self._hint = 0

    def reset(self) -> None:
        self._route_key, self._hint = None, 0

    def _prepare(self, route: np.ndarray):
        key = (route.shape, route[0].tobytes(), route[-1].tobytes())
        if key == self._route_key:
            return
        self._route_key, self._hint = key, 0
        seg = np.linalg.norm(np.diff(route, axis=0), axis=1)
        self._s = np.concatenate([[0.0], np.cumsum(seg)])
        yaw = np.unwrap(np.arctan2(np.diff(route[:, 1]), np.diff(route[:, 0])))
        k = np.abs(np.gradient(yaw, self._s[1:])) if len(yaw) > 2 else np.zeros(len(yaw))
        self._kappa = np.concatenate([k, k[-1:]])
        self._route = route

    def target_speed(self, i: int, speed: float) -> float:
        """The lowest cornering speed over the distance needed to brake for it."""
        p = self.p
        preview = speed ** 2 / (2 * p.comfort_decel_mps2) + 6.0
        j = int(np.searchsorted(self._s, self._s[i] + preview))
        window = self._kappa[i:max(j, i + 1)]
        dist = self._s[i:max(j, i + 1)] - self._s[i]
        v_corner = np.sqrt(p.lateral_accel_mps2 / np.maximum(window, 1e-4))
        v_allowed = np.sqrt(v_corner ** 2 + 2 * p.comfort_decel_mps2 * np.maximum(dist - 3.0, 0.0))
        return float(min(p.cruise_mps, v_allowed.min()))

    def act(self, obs: Observation) -> Control:
        if obs.pose is None or obs.route is None:
            raise ValueError("the expert needs ground-truth pose and route")
        self._prepare(np.asarray(obs.route, dtype=np.float64))
        p, (x, y, yaw), v = self.p, obs.pose, obs.speed_mps
        lo, hi = max(0, self._hint - 20), min(len(self._s), self._hint + 400)
        d2 = np.sum((self._route[lo:hi] - (x, y)) ** 2, axis=1)
        i = lo + int(np.argmin(d2))
        if d2[i - lo] > 25.0:                   # lost the thread (new episode): search all
            i = int(np.argmin(np.sum((self._route - (x, y)) ** 2, axis=1)))
        self._hint = i
        ld = p.lookahead_min_m + p.lookahead_gain_s * v
        j = min(int(np.searchsorted(self._s, self._s[i] + ld)), len(self._s) - 1)
        tx, ty = self._route[j] if j > i else self._route[-1] + (self._route[-1] - self._route[-2]) * ld
        alpha = math.atan2(ty - y, tx - x) - yaw
        dist = max(math.hypot(tx - x, ty - y), 1e-3)
        delta = math.atan2(2 * p.wheelbase_m * math.sin(alpha), dist)
        steer = -delta / math.radians(p.max_steer_deg)       # positive steer = right
        err = self.target_speed(i, v) - v
        throttle = float(np.clip(p.speed_gain * err, 0.0, 1.0))
        brake = float(np.clip(-p.brake_gain * err, 0.0, 1.0)) if err < -0.3 else 0.0
        return Control(steer, throttle, brake).clipped()
