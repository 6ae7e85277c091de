"""Planar path geometry: polylines built from straights and arcs, and nearest-point queries.

Map frame as in REP-103: x east, y north [m], yaw counter-clockwise from +x [rad].
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

STEP_M = 0.1  # [m] sample spacing of every polyline


def wrap_angle(a):
    """Wrap angles to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


@dataclass(frozen=True)
class Polyline:
    """A densely sampled planar curve. xy: N x 2 [m], yaw: N [rad], s: N arc length [m]."""

    xy: np.ndarray
    yaw: np.ndarray
    s: np.ndarray

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def curvature(self) -> np.ndarray:
        """Signed curvature per sample [1/m], positive = turning left."""
        dyaw = wrap_angle(np.diff(self.yaw))
        k = np.zeros(len(self.yaw))
        k[1:] = dyaw / np.maximum(np.diff(self.s), 1e-9)
        return k

    def transformed(self, yaw_rad: float, offset_xy: tuple[float, float]) -> "Polyline":
        """Rotate by yaw_rad about the origin, then translate by offset_xy."""
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        rot = np.array([[c, -s], [s, c]])
        return Polyline(self.xy @ rot.T + np.asarray(offset_xy), wrap_angle(self.yaw + yaw_rad),
                        self.s)

    def offset(self, lateral_m: float) -> "Polyline":
        """The parallel curve lateral_m to the left (negative = right)."""
        normal = np.stack([-np.sin(self.yaw), np.cos(self.yaw)], axis=1)
        xy = self.xy + lateral_m * normal
        seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
        return Polyline(xy, self.yaw.copy(), np.concatenate([[0.0], np.cumsum(seg)]))


class PathBuilder:
    """Builds a polyline from a start pose by chaining straights and arcs."""

    def __init__(self, x: float, y: float, yaw_deg: float):
        self._xy = [(float(x), float(y))]
        self._yaw = [math.radians(yaw_deg)]

    def straight(self, length_m: float) -> "PathBuilder":
        n = max(1, int(round(length_m / STEP_M)))
        x0, y0 = self._xy[-1]
        yaw = self._yaw[-1]
        for i in range(1, n + 1):
            d = length_m * i / n
            self._xy.append((x0 + d * math.cos(yaw), y0 + d * math.sin(yaw)))
            self._yaw.append(yaw)
        return self

    def arc(self, radius_m: float, angle_deg: float) -> "PathBuilder":
        """Circular arc; positive angle turns left (counter-clockwise)."""
        turn = math.radians(angle_deg)
        n = max(1, int(round(abs(turn) * radius_m / STEP_M)))
        x0, y0 = self._xy[-1]
        yaw0 = self._yaw[-1]
        side = 1.0 if turn > 0 else -1.0
        cx, cy = x0 - side * radius_m * math.sin(yaw0), y0 + side * radius_m * math.cos(yaw0)
        for i in range(1, n + 1):
            yaw = yaw0 + turn * i / n
            self._xy.append((cx + side * radius_m * math.sin(yaw), cy - side * radius_m * math.cos(yaw)))
            self._yaw.append(yaw)
        return self

    def build(self) -> Polyline:
        xy = np.asarray(self._xy, dtype=np.float64)
        seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
        return Polyline(xy, wrap_angle(np.asarray(self._yaw)), np.concatenate([[0.0], np.cumsum(seg)]))


def project(poly: Polyline, x: float, y: float, hint: int = 0, window: int = 400) -> tuple[int, float]:
    """Nearest sample index near ``hint`` and its distance [m]: a windowed search keeps the
    projection from jumping to a far part of a route that comes back near itself."""
    lo, hi = max(0, hint - 40), min(len(poly.s), hint + window)
    d2 = (poly.xy[lo:hi, 0] - x) ** 2 + (poly.xy[lo:hi, 1] - y) ** 2
    i = int(np.argmin(d2))
    return lo + i, float(math.sqrt(d2[i]))
