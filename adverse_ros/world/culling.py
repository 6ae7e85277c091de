"""Frustum culling for pybullet's TinyRenderer.

TinyRenderer pays for every body in the client on every frame, in view or not, and skips a
body whose colour has alpha 0 (measured here, bench/culling.py: the same pixels, and a
CARLA Town01 frame at 84 x 84, 602 bodies, in 4.0 ms instead of 7.1). So before each render
the bodies whose bounding sphere lies wholly outside the camera's frustum get alpha 0, and
their own colour back when they come into view. A sphere outside the frustum holds no
geometry that could reach a pixel, so the frames are the ones an unculled render gives
(tests/world/test_scene.py). Only bodies whose visibility changes are touched; the test
itself is one matrix product.
"""
from __future__ import annotations

import numpy as np
from pybullet_utils.bullet_client import BulletClient

MARGIN_M = 0.5          # added to every radius: rounding never hides a body at the border
HIDDEN_ALPHA = 0.0


class FrustumCuller:
    """The cullable bodies of one client: their bounding spheres, colours and whether they
    may be shown at all (a big town's tiles away from the route may not)."""

    def __init__(self, client: BulletClient, enabled: bool = True):
        self.client = client
        self.enabled = enabled          # False: every allowed body is drawn (a reference)
        self._body: list[int] = []
        self._centre: list[tuple[float, float, float]] = []
        self._radius: list[float] = []
        self._rgba: list[list[float]] = []
        self._allowed: list[bool] = []
        self._drawn: list[bool] = []    # what the client has now: alpha 1 or 0
        self._index: dict[int, int] = {}
        self._arrays: tuple[np.ndarray, np.ndarray] | None = None

    def add(self, body: int, centre, radius_m: float, rgba) -> None:
        self._index[body] = len(self._body)
        self._body.append(body)
        self._centre.append(tuple(float(v) for v in centre))
        self._radius.append(float(radius_m) + MARGIN_M)
        self._rgba.append([float(v) for v in rgba])
        self._allowed.append(True)
        self._drawn.append(True)        # a new body is drawn until the next cull
        self._arrays = None

    def allow(self, body: int, allowed: bool) -> None:
        """Whether the body may be drawn at all; a disallowed one is hidden at the next cull."""
        self._allowed[self._index[body]] = allowed

    def colour(self, body: int) -> list[float]:
        """The colour the body has in the client now (its own, or hidden): what a caller that
        retextures it must pass along so it stays as culled."""
        k = self._index[body]
        return self._rgba[k] if self._drawn[k] else [*self._rgba[k][:3], HIDDEN_ALPHA]

    def cull(self, planes: np.ndarray | None) -> int:
        """Show the allowed bodies that touch the frustum (planes: 6 x 4, inward unit
        normals and offsets; None or not enabled: every allowed body), hide the rest.
        Returns how many bodies are drawn."""
        if self._arrays is None:
            self._arrays = np.asarray(self._centre).reshape(-1, 3), np.asarray(self._radius)
        centre, radius = self._arrays
        want = np.asarray(self._allowed, bool)
        if self.enabled and planes is not None and len(centre):
            dist = centre @ planes[:, :3].T + planes[:, 3]
            want &= np.all(dist >= -radius[:, None], axis=1)
        for k in np.flatnonzero(want != np.asarray(self._drawn, bool)):
            self._drawn[k] = bool(want[k])
            self.client.changeVisualShape(self._body[k], -1, rgbaColor=self.colour(self._body[k]))
        return int(want.sum())
