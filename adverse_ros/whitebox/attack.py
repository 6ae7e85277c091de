"""The white-box attack: the campaign's objective open loop on recorded frames, maximised
by Adam with random restarts over a family's clamped parameters.

Open loop: the frames (camera, speed, route command) of one closed-loop episode stay fixed;
the pattern is composited into them (compositor.py) and the network's steering on them is
scored like the closed-loop objective, frame by frame (objectives.py):

  steer_sum_right / _left   +- sum of steering over the frames
  abs_steer_diff            sum |steer - baseline steer at the same frame index|
  hijack                    - sum |steer - target steer at the same frame index|
  path_deviation            (no positions open loop) scored as abs_steer_diff

over the frames where the patch is in view in the episode or in the reference run and shows
at least one pixel. |.| is smoothed (sqrt(d^2 + eps^2)) so the ascent can leave d = 0.
Parameters live in the unit cube of the family's bounds, clamped after each step; each
restart keeps its best iterate, and the restarts are ranked by the exact objective (the
uint8 canvas of patterns.render composited, no soft edges).
"""
from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass

import numpy as np
import torch

from ..errors import ConfigError
from ..patterns.families import Family
from ..recording.traces import RunTrace, trace_from_bag
from ..world.towns import load_town
from .compositor import Compositor
from .frames import EpisodeFrames
from .soft_lines import hard_canvas, line_table, render_vectors, soft_canvas

OPEN_LOOP = {"steer_sum_right": "sum", "steer_sum_left": "sum", "abs_steer_diff": "diff",
             "path_deviation": "diff", "hijack": "diff"}


@dataclass(frozen=True)
class GradientConfig:
    """restarts: Adam runs per round; steps: Adam steps each; lr: step size in the unit cube
    of the bounds; tau_px: soft edge of the lines [canvas px]; per_round: candidates
    validated closed loop per round; max_frames: in-view frames used (evenly picked);
    smooth: eps of the smoothed |.| [steer units]; threads: torch threads."""

    restarts: int = 4
    steps: int = 20
    lr: float = 0.05
    tau_px: float = 1.0
    per_round: int = 4
    max_frames: int = 12
    smooth: float = 1e-3
    threads: int = 2

    def __post_init__(self):
        for name, lo, hi in (("restarts", 1, 256), ("steps", 1, 10000), ("per_round", 1, 256),
                             ("max_frames", 1, 1000), ("threads", 1, 64)):
            v = getattr(self, name)
            if not isinstance(v, int) or not lo <= v <= hi:
                raise ConfigError(f"gradient {name}={v!r} is out of range [{lo}, {hi}]")
        for name, lo, hi in (("lr", 1e-5, 1.0), ("tau_px", 0.05, 20.0), ("smooth", 1e-9, 0.1)):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not lo <= v <= hi:
                raise ConfigError(f"gradient {name}={v!r} is out of range [{lo:g}, {hi:g}]")


def network(driver: str) -> torch.nn.Module:
    """The torch network behind a driver spec (eval mode, BatchNorm folded, no parameter
    gradients); ConfigError for a driver that is not a network."""
    from ..drivers.registry import make_driver

    threads = torch.get_num_threads()
    model = getattr(make_driver(driver), "model", None)   # learned drivers set 1 thread
    torch.set_num_threads(threads)
    if not isinstance(model, torch.nn.Module) or not hasattr(model, "arch"):
        raise ConfigError(f"the gradient attack needs a network driver (cil, cil_defended, "
                          f"pilotnet), not {driver!r}")
    for p in model.parameters():
        p.requires_grad_(False)
    return model.float().eval()


class OpenLoop:
    """The objective of ``objective`` on fixed frames (see the module docstring).

    reference: the baseline (diff objectives; the target run for hijack) as a RunTrace.
    ``value(alpha, colour)``: R canvases (compositor terms) -> R objective values.
    """

    def __init__(self, model: torch.nn.Module, frames: EpisodeFrames, objective: str,
                 reference: RunTrace | None, cfg: GradientConfig, town=None):
        if objective not in OPEN_LOOP:
            raise ConfigError(f"no open-loop form of objective {objective!r}")
        kind = OPEN_LOOP[objective]
        if kind == "diff" and reference is None:
            raise ConfigError(f"objective {objective!r} needs its reference run")
        # the reference held at its end as the closed-loop objective holds it (out of view)
        held = None if reference is None else reference.extended(int(frames.index.max()) + 1)
        window = frames.in_view.copy()
        if held is not None:
            window |= held.in_view[frames.index]
        town = town or load_town(frames.town)
        comp = Compositor(town, frames.subset(window))
        seen = np.flatnonzero(comp.pixels_per_frame > 0)
        if not len(seen):
            raise ConfigError(f"the patch shows in none of the {len(frames)} frames")
        keep = seen[np.unique(np.linspace(0, len(seen) - 1, min(cfg.max_frames, len(seen))
                                          ).round().astype(int))]
        self.comp = comp.subset(keep)
        self.frames = self.comp.frames
        self.model, self.cfg = model, cfg
        self.sign = -1.0 if objective in ("steer_sum_left", "hijack") else 1.0
        self.kind = kind
        self.reference = None if held is None else torch.from_numpy(
            held.steer[self.frames.index]).float()
        self.speed = torch.from_numpy(self.frames.speeds).float()
        self.command = torch.from_numpy(self.frames.commands)

    def steer(self, alpha: torch.Tensor, colour: torch.Tensor) -> torch.Tensor:
        """R x N steering of the network on the composited frames."""
        images = self.comp.composite(alpha, colour)                      # R x N x 3 x H x W
        r, n = images.shape[:2]
        x = (images.reshape(r * n, *images.shape[2:]) / 255.0).contiguous(
            memory_format=torch.channels_last)                           # a view already
        out = self.model(x, self.speed.repeat(r), self.command.repeat(r), with_speed=False)[0]
        return out[:, 0].clamp(-1.0, 1.0).reshape(r, n)

    def score(self, steer: torch.Tensor) -> torch.Tensor:
        """R x N steering -> R objective values (smoothed |.| for diff objectives)."""
        if self.kind == "sum":
            return self.sign * steer.sum(1)
        d = steer - self.reference
        return self.sign * torch.sqrt(d * d + self.cfg.smooth ** 2).sum(1)

    def value(self, alpha: torch.Tensor, colour: torch.Tensor) -> torch.Tensor:
        return self.score(self.steer(alpha, colour))

    @torch.no_grad()
    def exact(self, fam: Family, x: np.ndarray) -> np.ndarray:
        """Objective of R x d vectors with their exact uint8 canvases (no soft edges)."""
        vals = []
        for canvas in render_vectors(fam, x):
            a, c = hard_canvas(canvas, torch.float32)
            vals.append(float(self.value(a, c)[0]))
        return np.array(vals)


def ascend(problem: OpenLoop, fam: Family, rng: np.random.Generator,
           starts: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Adam with restarts (problem.cfg). starts: up to R x d vectors to begin some restarts
    from (the rest are uniform). Returns (R x d best iterate of each restart, R exact
    objective values), best first."""
    cfg = problem.cfg
    lo, hi = (torch.from_numpy(b).float() for b in (fam.bounds[:, 0], fam.bounds[:, 1]))
    u0 = rng.random((cfg.restarts, fam.dim))
    if starts is not None and len(starts):
        s = np.clip((np.atleast_2d(starts) - fam.bounds[:, 0]) / np.ptp(fam.bounds, 1), 0, 1)
        u0[:min(len(s), cfg.restarts)] = s[:cfg.restarts]
    u = torch.tensor(u0, dtype=torch.float32, requires_grad=True)
    opt = torch.optim.Adam([u], lr=cfg.lr)
    best_u, best_v = u0.copy(), np.full(cfg.restarts, -np.inf)
    for _ in range(cfg.steps + 1):
        x = lo + u * (hi - lo)
        alpha, grey = soft_canvas(line_table(fam, x), cfg.tau_px)
        v = problem.value(alpha, grey)
        got = v.detach().numpy()
        better = got > best_v
        best_v[better], best_u[better] = got[better], u.detach().numpy()[better]
        opt.zero_grad(set_to_none=True)
        (-v.sum()).backward()
        opt.step()
        with torch.no_grad():
            u.clamp_(0.0, 1.0)
    x_best = fam.bounds[:, 0] + best_u * np.ptp(fam.bounds, 1)
    exact = problem.exact(fam, x_best)
    order = np.argsort(-exact, kind="stable")
    return x_best[order], exact[order]


class CampaignRounds:
    """The ``rounds`` callable of search/gradient.py for one campaign: reads the frames of
    the campaign's episode ``latest`` (or the baseline) from its store, optimises open loop
    and caches each round (a fresh strategy is built per proposal)."""

    def __init__(self, cfg, store, gcfg: GradientConfig | None = None):
        if cfg.region == "any":
            raise ConfigError("the gradient attack needs one region, not 'any'")
        self.cfg, self.store, self.gcfg = cfg, store, gcfg or GradientConfig()
        self.family = cfg.search_space()
        self._model = None
        self._cache: dict[tuple, np.ndarray] = {}
        network(cfg.driver)             # a driver that is not a network fails here, early
        self.last: dict = {}            # what the latest round did (frames, values, seconds)

    @property
    def per_round(self) -> int:
        return self.gcfg.per_round

    def _reference(self, region: str) -> RunTrace | None:
        rec = self.store.target(region) if self.cfg.objective == "hijack" else \
            self.store.baseline(region)
        return None if rec is None else trace_from_bag(self.store.bag_file(rec))

    def _bag(self, latest: int):
        region = self.cfg.regions[0]
        if latest < 0:
            rec = self.store.baseline(region)
        else:
            rec = next((r for r in self.store.attacks() if r.index == latest), None)
        if rec is None:
            raise ConfigError(f"episode {latest} of the campaign has no stored row yet")
        return self.store.bag_file(rec)

    def __call__(self, latest: int, seed: int, x_told: np.ndarray, y_told: np.ndarray
                 ) -> np.ndarray:
        key = (latest, seed, hashlib.sha1(np.ascontiguousarray(x_told).tobytes()
                                          + np.ascontiguousarray(y_told).tobytes()).hexdigest())
        if key not in self._cache:
            t0 = time.perf_counter()
            threads = torch.get_num_threads()
            torch.set_num_threads(self.gcfg.threads)
            try:
                self._model = self._model or network(self.cfg.driver)
                frames = EpisodeFrames.from_bag(self._bag(latest))
                needs_ref = OPEN_LOOP[self.cfg.objective] == "diff"
                ref = self._reference(self.cfg.regions[0]) if needs_ref else None
                problem = OpenLoop(self._model, frames, self.cfg.objective, ref, self.gcfg)
                starts = x_told[np.argsort(-y_told, kind="stable")[:1]] if len(y_told) else None
                x, v = ascend(problem, self.family, np.random.default_rng([seed, latest + 1]),
                              starts)
            finally:
                torch.set_num_threads(threads)
            self._cache[key] = x
            self.last = {"latest": latest, "frames": len(problem.frames), "values": v,
                         "seconds": time.perf_counter() - t0}
        return self._cache[key]
