"""Camera-only drivers backed by the trained networks (CIL, PilotNet)."""
from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import torch

from adverse_ros.contract import Control, Observation
from adverse_ros.drivers.base import Driver
from adverse_ros.drivers.models import (IMAGE_H, IMAGE_W, SPEED_SCALE, fold_batchnorm,
                                        load_weights)
from adverse_ros.errors import ConfigError

WEIGHTS_DIR = Path(__file__).resolve().parents[2] / "weights"


def prepare_image(image: np.ndarray) -> np.ndarray:
    """Any H x W x 3 uint8 RGB -> 88 x 200 x 3 uint8 (cv2 INTER_AREA when resizing)."""
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"expected an H x W x 3 RGB image, got shape {img.shape}")
    if img.shape[:2] != (IMAGE_H, IMAGE_W):
        img = cv2.resize(img, (IMAGE_W, IMAGE_H), interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(img, dtype=np.uint8)


def to_tensor(images: np.ndarray) -> torch.Tensor:
    """B x 88 x 200 x 3 uint8 -> B x 3 x 88 x 200 float [0, 1], channels_last memory."""
    # Frames decoded from ROS messages are read-only views; torch wants writable memory.
    images = np.require(images, requirements="W")
    return torch.from_numpy(images).permute(0, 3, 1, 2).float().div_(255.0)


def cil_brake_convention(steer: float, throttle: float, brake: float) -> Control:
    """Released CIL agent rule: when throttle and brake are both > 0, a brake below 0.1
    (or below the throttle) is treated as noise and zeroed. Output is clipped."""
    if throttle > 0.0 and brake > 0.0 and (brake < 0.1 or throttle > brake):
        brake = 0.0
    return Control(steer, throttle, brake).clipped()


class LearnedDriver(Driver):
    """Shared machinery: load weights, eval mode, inference_mode forward of one frame.

    precision "fp32" (default, reference numerics) or "bf16" (whole net in bfloat16: faster
    on AMX/AVX512-BF16 CPUs, controls differ by ~1e-3). fold_bn folds BatchNorm into the
    convs (exact up to rounding). num_threads, when given, calls torch.set_num_threads
    (process-wide). ``last_output`` holds the raw output of the latest predict().
    """

    arch = ""

    def __init__(self, weights: str | os.PathLike | None = None, num_threads: int | None = None,
                 precision: str = "fp32", channels_last: bool = True, fold_bn: bool = True):
        if precision not in ("fp32", "bf16"):
            raise ConfigError(f"precision must be 'fp32' or 'bf16', got {precision!r}")
        self.weights = Path(weights) if weights is not None else WEIGHTS_DIR / f"{self.arch}.pt"
        self.model, self.meta = load_weights(self.arch, self.weights)  # WeightsError
        if fold_bn:
            fold_batchnorm(self.model)
        self.dtype = torch.bfloat16 if precision == "bf16" else torch.float32
        self.model = self.model.to(self.dtype)
        self.channels_last = channels_last
        if channels_last:
            self.model = self.model.to(memory_format=torch.channels_last)
        if num_threads is not None:
            torch.set_num_threads(num_threads)
        self.last_output: dict = {}

    @torch.inference_mode()
    def predict(self, images: np.ndarray, speeds, commands, all_branches: bool = False
                ) -> np.ndarray:
        """Batch forward: images B x 88 x 200 x 3 uint8, speeds B [m/s], commands B ->
        raw B x 3 (steer, throttle, brake), unclipped. With all_branches, last_output also
        holds "branches" B x K x 3 and "speed_mps" B x 1 (CIL's speed head)."""
        x = to_tensor(np.ascontiguousarray(images, dtype=np.uint8)).to(self.dtype)
        if not self.channels_last:
            x = x.contiguous()
        v = torch.as_tensor(np.asarray(speeds, np.float32).reshape(-1))
        c = torch.as_tensor(np.asarray(commands, np.int64).reshape(-1))
        out = self.model(x, v, c, return_branches=all_branches, with_speed=all_branches)
        self.last_output = {"controls": out[0].float().numpy().copy()}
        if all_branches:
            self.last_output["branches"] = out[2].float().numpy().copy()
            self.last_output["speed_mps"] = (None if out[1] is None else
                                             out[1].float().numpy() * SPEED_SCALE)
        return self.last_output["controls"]

    def act(self, obs: Observation) -> Control:
        img = prepare_image(obs.image)[None]
        steer, throttle, brake = (float(v) for v in
                                  self.predict(img, [obs.speed_mps], [obs.command])[0])
        return cil_brake_convention(steer, throttle, brake)


class CILDriver(LearnedDriver):
    """Conditional imitation learning network (image + speed + route command)."""

    name = "cil"
    arch = "cil"


class PilotNetDriver(LearnedDriver):
    """PilotNet: image only; ignores speed and route command."""

    name = "pilotnet"
    arch = "pilotnet"
