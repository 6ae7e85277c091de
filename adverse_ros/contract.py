"""The driver contract, in one place: what a driver sees and what it answers.

Everything else imports these names; this module imports nothing of the project but its
errors. It holds the control and observation types, the route-command codes, the topic
names of the graph, the lockstep rates, the episode-boundary rule, image decoding and the
size of the attack canvas.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import ConfigError

# -- route commands: the CARLA 0.8 codes the CIL network uses ---------------------------------
REACH_GOAL, LANE_FOLLOW, LEFT, RIGHT, STRAIGHT = 0, 2, 3, 4, 5
COMMAND_NAMES = {REACH_GOAL: "reach_goal", LANE_FOLLOW: "follow", LEFT: "left",
                 RIGHT: "right", STRAIGHT: "straight"}

# -- episode classes (paper, Table III, in its order, plus route_error last) ------------------
# safe; the paper's three infractions; route_error (ours): the car left its route with no
# infraction. world/metrics.py assigns them (worst first: collision > offroad >
# opposite_lane > route_error > safe); an attack succeeds when the class is not safe.
EPISODE_CLASSES = ("safe", "collision", "offroad", "opposite_lane", "route_error")
PAPER_CLASSES = ("collision", "offroad", "opposite_lane")   # what the paper's rates count

# -- rates and sizes ---------------------------------------------------------------------------
CONTROL_HZ = 10.0          # [Hz] lockstep frame rate: one image, one control
CANVAS_PX = 200            # the attack canvas is CANVAS_PX x CANVAS_PX RGBA
# Episodes start more than 1 s of sim time apart, so a larger stamp jump than this between
# two frames tells a stateful driver that a new episode began.
NEW_EPISODE_GAP_S = 0.5

# -- topics ------------------------------------------------------------------------------------
CLOCK = "/clock"
IMAGE = "/ego/camera/image_raw"          # sensor_msgs/Image rgb8, stamped t_k
CAMERA_INFO = "/ego/camera/camera_info"  # sensor_msgs/CameraInfo with every image, its header
ODOM = "/ego/odom"                       # nav_msgs/Odometry, map frame
ROUTE_COMMAND = "/ego/route_command"     # adverse_msgs/RouteCommand
ROUTE = "/ego/route"                     # nav_msgs/Path, latched, stamped with frame 0's stamp
INFRACTIONS = "/ego/infractions"         # adverse_msgs/Infractions
CONTROL = "/ego/control"                 # adverse_msgs/VehicleControl, stamped with the image's stamp
# The world's record of what it did: for each frame it stepped, the control it applied (the
# driver's first answer stamped t_k, sanitized), stamped t_k. Scoring reads this, never CONTROL:
# a driver may answer twice, late, or with NaN.
APPLIED_CONTROL = "/ego/applied_control"  # adverse_msgs/VehicleControl
SUMMARY = "/ego/episode_summary"         # adverse_msgs/EpisodeSummary, once per episode
PATTERN = "/attack/pattern"              # adverse_msgs/AttackPattern, latched
CANVAS = "/attack/decal_canvas"          # sensor_msgs/Image rgba8, latched
PATCH_MARKER = "/attack/patch_marker"    # visualization_msgs/Marker in the map frame, latched
# The tf tree (REP-105): map -> base_link every frame (tf2_msgs/TFMessage, its first transform
# stamped t_k); base_link -> camera_link -> the camera's optical frame, latched.
TF = "/tf"
TF_STATIC = "/tf_static"
# One message per frame, from the world; APPLIED_CONTROL has one per frame but the last (the
# terminal frame is never stepped). The driver's CONTROL is recorded but not counted.
PER_FRAME_TOPICS = (CLOCK, IMAGE, CAMERA_INFO, ODOM, ROUTE_COMMAND, INFRACTIONS, TF)
WORLD_SERVICE_SET_DECAL = "/world/set_decal"
INJECTOR_SERVICE_APPLY = "/pattern_injector/apply_pattern"
RUN_EPISODE_ACTION = "run_episode"


@dataclass(frozen=True)
class Control:
    """Vehicle command. steer [-1, 1] (positive = right), throttle [0, 1], brake [0, 1]."""

    steer: float = 0.0
    throttle: float = 0.0
    brake: float = 0.0

    def clipped(self) -> "Control":
        return Control(float(np.clip(self.steer, -1.0, 1.0)),
                       float(np.clip(self.throttle, 0.0, 1.0)),
                       float(np.clip(self.brake, 0.0, 1.0)))

    def sanitized(self) -> "Control":
        """What the world applies: a non-finite value means a full brake; the rest clipped."""
        if not all(math.isfinite(v) for v in (self.steer, self.throttle, self.brake)):
            return Control(0.0, 0.0, 1.0)
        return self.clipped()


@dataclass(frozen=True)
class Observation:
    """What a driver sees at one frame.

    image: H x W x 3 uint8 RGB camera frame. speed_mps: forward speed [m/s].
    command: route command code. pose: ground-truth (x [m], y [m], yaw [rad]) in the map
    frame, and route: N x 2 [m] lane-centre polyline; only the expert may use those two.
    """

    image: np.ndarray
    speed_mps: float
    command: int
    stamp_s: float = 0.0
    pose: tuple[float, float, float] | None = None
    route: np.ndarray | None = field(default=None, repr=False)


def is_new_episode(last_stamp_ns: int | None, stamp_ns: int) -> bool:
    """Whether a frame stamped stamp_ns starts a new episode after one stamped last_stamp_ns."""
    return last_stamp_ns is None or not 0 < stamp_ns - last_stamp_ns <= NEW_EPISODE_GAP_S * 1e9


IMAGE_CHANNELS = {"rgb8": 3, "rgba8": 4}


def decode_image(encoding: str, height: int, width: int, data) -> np.ndarray:
    """An rgb8 / rgba8 image buffer as an H x W x C uint8 array (a read-only view if the
    buffer allows it, no copy)."""
    channels = IMAGE_CHANNELS.get(encoding)
    if channels is None:
        raise ConfigError(f"image encoding {encoding!r} is not supported "
                          f"({', '.join(IMAGE_CHANNELS)})")
    flat = np.frombuffer(data, np.uint8)
    if flat.size != height * width * channels:
        raise ConfigError(f"{encoding} image of {width}x{height} needs "
                          f"{height * width * channels} bytes, got {flat.size}")
    return flat.reshape(height, width, channels)


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Heading [rad] of a quaternion (rotation about z)."""
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
