"""Weather presets: light of the renderer, sky colours, and image effects (rain)."""
from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import ConfigError


@dataclass(frozen=True)
class Weather:
    name: str
    light_direction: tuple[float, float, float]   # towards the sun, map frame
    light_color: tuple[float, float, float]
    ambient: float
    diffuse: float
    specular: float
    sky_top: tuple[int, int, int]
    sky_horizon: tuple[int, int, int]
    tint: tuple[float, float, float] = (1.0, 1.0, 1.0)   # per-channel gain after rendering
    saturation: float = 1.0
    rain: bool = False


WEATHERS = {
    "clear_noon": Weather("clear_noon", (0.3, 0.2, 1.0), (1.0, 1.0, 1.0), 0.6, 0.45, 0.05,
                          (90, 140, 210), (180, 205, 235)),
    "sunset": Weather("sunset", (-1.0, 0.35, 0.25), (1.0, 0.7, 0.45), 0.45, 0.55, 0.1,
                      (70, 80, 140), (240, 150, 90), tint=(1.05, 0.9, 0.78)),
    "overcast_rain": Weather("overcast_rain", (0.0, 0.0, 1.0), (0.85, 0.87, 0.92), 0.8, 0.2, 0.0,
                             (110, 115, 125), (150, 155, 160), tint=(0.82, 0.84, 0.9),
                             saturation=0.6, rain=True),
}


def get_weather(name: str) -> Weather:
    if name not in WEATHERS:
        raise ConfigError(f"unknown weather {name!r}; valid weathers: {', '.join(WEATHERS)}")
    return WEATHERS[name]


@functools.lru_cache(maxsize=16)
def sky(w: Weather, height: int, width: int) -> np.ndarray:
    """H x W x 3 uint8 vertical gradient from the zenith colour to the horizon colour.
    Made once per weather and size (every frame needs it): read-only."""
    t = np.linspace(0.0, 1.0, height)[:, None]
    col = (1 - t) * np.asarray(w.sky_top) + t * np.asarray(w.sky_horizon)
    img = np.repeat(col[:, None, :], width, axis=1).astype(np.uint8)
    img.flags.writeable = False
    return img


def apply_effects(img: np.ndarray, w: Weather, rng: np.random.Generator) -> np.ndarray:
    """Colour grading and, for rain, streaks and a wet blur. img: H x W x 3 uint8."""
    if w.saturation == 1.0 and w.tint == (1.0, 1.0, 1.0) and not w.rain:
        return img                     # clear weather: nothing to grade (and bit-identical)
    out = img.astype(np.float32)
    if w.saturation != 1.0:
        grey = out.mean(axis=2, keepdims=True)
        out = grey + w.saturation * (out - grey)
    out *= np.asarray(w.tint, dtype=np.float32)
    if w.rain:
        h, wd = img.shape[:2]
        streaks = np.zeros((h, wd), np.float32)
        for _ in range(max(1, wd * h // 400)):
            x, y = int(rng.integers(0, wd)), int(rng.integers(0, h))
            ln = int(rng.integers(4, 10))
            cv2.line(streaks, (x, y), (x - ln // 3, y + ln), 1.0, 1)
        out = cv2.GaussianBlur(out, (3, 3), 0.6)
        out = out * (1 - 0.3 * streaks[..., None]) + 200.0 * 0.3 * streaks[..., None]
    return np.clip(out, 0, 255).astype(np.uint8)
