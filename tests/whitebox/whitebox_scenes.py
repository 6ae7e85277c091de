"""In-process episodes the white-box tests composite into and compare with: the expert
drives on ground truth and ignores paint, so a run with a pattern has the same poses as the
clean run, and its frames are what pybullet draws for that pattern at those poses."""
import functools

import numpy as np

from adverse_ros.drivers.expert import ExpertDriver
from adverse_ros.closed_loop import run_episode
from adverse_ros.patterns.families import family
from adverse_ros.patterns.canvas import render
from adverse_ros.whitebox.frames import EpisodeFrames
from adverse_ros.world.simulator import World

SCENE = dict(town="town_a", scenario="intersection_right", seed=3)


@functools.lru_cache(maxsize=1)
def world() -> World:
    return World()


@functools.lru_cache(maxsize=8)
def expert_frames(weather: str = "clear_noon", region: str = "junction_turn",
                  canvas_key: tuple | None = None) -> EpisodeFrames:
    """The expert's episode with the canvas of canvas_key (see canvas()) painted."""
    w = world()
    painted = None if canvas_key is None else canvas(*canvas_key)
    w.set_decal(painted)
    try:
        r = run_episode(w, ExpertDriver(), weather=weather, region=region, **SCENE)
    finally:
        w.set_decal(None)
    return EpisodeFrames.from_episode(r, w, painted)


def canvas(name: str, vector: tuple | None = None, markers: int = 0) -> np.ndarray:
    """A family's canvas, or (markers > 0) black squares of that many px in the 4 corners."""
    if markers:
        c = np.zeros((200, 200, 4), np.uint8)
        c[..., 3] = 0
        for r0 in (0, 200 - markers):
            for c0 in (0, 200 - markers):
                c[r0:r0 + markers, c0:c0 + markers] = (0, 0, 0, 255)
        return c
    return render(family(name).to_pattern(list(vector)))
