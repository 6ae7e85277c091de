"""Message <-> core conversions, written once and used by every node."""
from __future__ import annotations

import array
import math
import struct

import numpy as np
from adverse_msgs.msg import (AttackPattern, EpisodeSummary, Infractions, LineSegment, RouteCommand,
                              VehicleControl)
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, TransformStamped
from nav_msgs.msg import Odometry, Path
from rclpy.serialization import serialize_message
from sensor_msgs.msg import CameraInfo, Image
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker

from adverse_ros.contract import Control, decode_image, yaw_from_quaternion
from adverse_ros.patterns.families import CENTRED, Pattern
from adverse_ros.world.camera import BASE_FRAME, CAMERA_FRAME, MAP_FRAME, OPTICAL_FRAME

SUMMARY_FIELDS = ("scenario", "town", "weather", "driver", "seed", "frames", "termination",
                  "infraction_class", "max_opposite_lane", "max_offroad", "collision_intensity",
                  "collision_with", "attack_frames", "region", "patch_m", "exit_arm",
                  "route_exit_arm", "route_completion", "infraction_penalty", "driving_score",
                  "trajectory_sha256", "wall_s")


def stamp(t_s: float) -> Time:
    ns = int(round(t_s * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def stamp_ns(t: Time) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def image_msg(img: np.ndarray, t: Time, frame_id: str = OPTICAL_FRAME, encoding: str = "rgb8") -> Image:
    """H x W x C uint8 -> Image (rgb8 for C=3, rgba8 for C=4)."""
    msg = Image(height=img.shape[0], width=img.shape[1], encoding=encoding, is_bigendian=0,
                step=img.shape[1] * img.shape[2])
    msg.header.stamp, msg.header.frame_id = t, frame_id
    msg.data = array.array("B")
    msg.data.frombytes(np.ascontiguousarray(img))          # one copy, straight from the array
    return msg


def image_array(msg: Image) -> np.ndarray:
    """H x W x C uint8 view of an rgb8 / rgba8 Image (no copy)."""
    return decode_image(msg.encoding, msg.height, msg.width, msg.data)


def camera_info(cfg, t: Time) -> CameraInfo:
    fx = cfg.width_px / 2 / math.tan(math.radians(cfg.fov_h_deg) / 2)
    cx, cy = cfg.width_px / 2, cfg.height_px / 2
    msg = CameraInfo(width=cfg.width_px, height=cfg.height_px, distortion_model="plumb_bob")
    msg.header.stamp, msg.header.frame_id = t, OPTICAL_FRAME
    msg.k = [fx, 0.0, cx, 0.0, fx, cy, 0.0, 0.0, 1.0]
    msg.p = [fx, 0.0, cx, 0.0, 0.0, fx, cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.d = [0.0] * 5
    return msg


def odometry(state, t: Time) -> Odometry:
    msg = Odometry()
    msg.header.stamp, msg.header.frame_id, msg.child_frame_id = t, MAP_FRAME, BASE_FRAME
    msg.pose.pose.position.x, msg.pose.pose.position.y = state.x, state.y
    msg.pose.pose.orientation.z = math.sin(state.yaw / 2)
    msg.pose.pose.orientation.w = math.cos(state.yaw / 2)
    msg.twist.twist.linear.x = state.speed_mps
    return msg


# camera_link -> optical: optical z = link x, optical x = -link y, optical y = -link z
# (REP-103), i.e. roll -90 deg then yaw -90 deg; quaternion (x, y, z, w).
_OPTICAL_Q = (-0.5, 0.5, -0.5, 0.5)


def transform(parent: str, child: str, t: Time, xyz, q) -> TransformStamped:
    """``child`` placed in ``parent`` at ``t``: translation ``xyz`` [m], rotation ``q`` (x, y,
    z, w)."""
    msg = TransformStamped(child_frame_id=child)
    msg.header.stamp, msg.header.frame_id = t, parent
    tr, rot = msg.transform.translation, msg.transform.rotation
    tr.x, tr.y, tr.z = (float(v) for v in xyz)
    rot.x, rot.y, rot.z, rot.w = (float(v) for v in q)
    return msg


def tf_pose(state, t: Time) -> TFMessage:
    """/tf: map -> base_link (the rear axle on the ground, as /ego/odom)."""
    return TFMessage(transforms=[transform(MAP_FRAME, BASE_FRAME, t, (state.x, state.y, 0.0),
                                           (0.0, 0.0, math.sin(state.yaw / 2),
                                            math.cos(state.yaw / 2)))])


PATCH_HEIGHT_M = 0.02          # the marker's thickness: paint on the road, drawn just above it


def patch_marker(region, t: Time) -> Marker:
    """The episode's attack patch (a world.scenarios.AttackRegion, or None: no patch) as a
    flat square in the map frame, for viewers' 3D panels; None gives DELETEALL."""
    m = Marker(ns="attack_patch", id=0)
    m.header.stamp, m.header.frame_id = t, MAP_FRAME
    if region is None:
        m.action = Marker.DELETEALL
        return m
    m.type, m.action = Marker.CUBE, Marker.ADD
    m.pose.position.x, m.pose.position.y = float(region.x), float(region.y)
    m.pose.position.z = PATCH_HEIGHT_M / 2
    m.pose.orientation.z, m.pose.orientation.w = math.sin(region.yaw / 2), math.cos(region.yaw / 2)
    m.scale.x = m.scale.y = float(region.size_m)
    m.scale.z = PATCH_HEIGHT_M
    m.color.r, m.color.g, m.color.b, m.color.a = 1.0, 0.2, 0.2, 0.6
    return m


def tf_static(cfg, t: Time) -> TFMessage:
    """/tf_static: base_link -> camera_link (the CameraConfig mount, pitched down: a positive
    rotation about y turns x towards -z) -> the optical frame the images are in."""
    half = math.radians(cfg.pitch_deg) / 2
    return TFMessage(transforms=[
        transform(BASE_FRAME, CAMERA_FRAME, t, (cfg.x_m, 0.0, cfg.z_m),
                  (0.0, math.sin(half), 0.0, math.cos(half))),
        transform(CAMERA_FRAME, OPTICAL_FRAME, t, (0.0, 0.0, 0.0), _OPTICAL_Q)])


def transform_matrix(msg: TransformStamped) -> np.ndarray:
    """4 x 4 homogeneous matrix taking points in ``child_frame_id`` to ``header.frame_id``."""
    tr, q = msg.transform.translation, msg.transform.rotation
    x, y, z, w = q.x, q.y, q.z, q.w
    m = np.eye(4)
    m[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    m[:3, 3] = tr.x, tr.y, tr.z
    return m


def odom_pose(msg: Odometry) -> tuple[float, float, float, float]:
    """(x, y, yaw, speed) from an Odometry message."""
    q = msg.pose.pose.orientation
    yaw = yaw_from_quaternion(q.x, q.y, q.z, q.w)
    return msg.pose.pose.position.x, msg.pose.pose.position.y, yaw, msg.twist.twist.linear.x


def route_path(xy: np.ndarray, t: Time) -> Path:
    """The full lane-centre route (0.1 m spacing): the expert's curvature needs it dense."""
    msg = Path()
    msg.header.stamp, msg.header.frame_id = t, "map"
    for x, y in xy.tolist():
        p = PoseStamped()
        p.header = msg.header
        p.pose.position.x, p.pose.position.y = x, y
        msg.poses.append(p)
    return msg


class RouteCache:
    """Serialized /ego/route messages, built once per route and restamped per episode by
    writing the stamp words in place: building and converting ~600 poses costs 20-50 ms an
    episode, restamping microseconds. Bytes go straight to ``Publisher.publish``."""

    MARK = Time(sec=0x5EED5EED, nanosec=999_999_999)     # template stamp, found by value

    def __init__(self):
        self._cache: dict = {}

    def serialized(self, key, xy: np.ndarray, t: Time) -> bytes:
        """The route ``xy`` (N x 2 [m], cached under ``key``) as CDR bytes stamped ``t``."""
        if key not in self._cache:
            raw = serialize_message(route_path(xy, self.MARK))
            mark = struct.pack("<iI", self.MARK.sec, self.MARK.nanosec)
            at = [i for i in range(0, len(raw) - 7, 4) if raw[i:i + 8] == mark]
            little = raw[:2] == b"\x00\x01"                  # CDR little-endian encapsulation
            ok = little and len(at) == len(xy) + 1           # the path's stamp and each pose's
            self._cache[key] = (raw, np.array(at) // 4 if ok else None)
        raw, words = self._cache[key]
        if words is None:
            return serialize_message(route_path(xy, t))
        out = bytearray(raw)
        view = np.frombuffer(out, "<u4")
        view[words], view[words + 1] = t.sec & 0xFFFFFFFF, t.nanosec
        return bytes(out)


def path_array(msg: Path) -> np.ndarray:
    """N x 2 [m]."""
    return np.array([[p.pose.position.x, p.pose.position.y] for p in msg.poses]).reshape(-1, 2)


def control_msg(c: Control, t: Time) -> VehicleControl:
    msg = VehicleControl(steer=float(c.steer), throttle=float(c.throttle), brake=float(c.brake))
    msg.header.stamp = t
    return msg


def control_from(msg: VehicleControl) -> Control:
    """The control the world applies (NaN: a full brake; clipped to the ranges)."""
    return Control(msg.steer, msg.throttle, msg.brake).sanitized()


def route_command(command: int, distance_to_goal_m: float, t: Time) -> RouteCommand:
    msg = RouteCommand(command=command, distance_to_goal_m=distance_to_goal_m)
    msg.header.stamp = t
    return msg


def infractions_msg(inf, in_view: bool, t: Time) -> Infractions:
    msg = Infractions(opposite_lane=inf.opposite_lane, offroad=inf.offroad,
                      collision_intensity=inf.collision_intensity,
                      collision_with=inf.collision_with, attack_region_in_view=bool(in_view))
    msg.header.stamp = t
    return msg


def summary_msg(s: dict, t: Time) -> EpisodeSummary:
    msg = EpisodeSummary(**{k: s[k] for k in SUMMARY_FIELDS if k in s})
    msg.header.stamp = t
    return msg


def summary_dict(msg: EpisodeSummary) -> dict:
    return {k: getattr(msg, k) for k in SUMMARY_FIELDS}


def pattern_msg(p: Pattern) -> AttackPattern:
    return AttackPattern(family=p.family, geometry=p.geometry,
                         parameters=[float(v) for v in p.parameters],
                         lines=[LineSegment(center_x_px=l.center_x_px, center_y_px=l.center_y_px,
                                            rotation_deg=l.rotation_deg, length_px=l.length_px,
                                            width_px=l.width_px, color=int(round(l.color)),
                                            opacity=l.opacity) for l in p.lines])


def pattern_from(msg: AttackPattern) -> Pattern:
    """Raises PatternError (one line) when the message holds an invalid pattern."""
    if msg.family in ("", "empty") and not msg.lines:
        return Pattern.empty()
    lines = [{"center_x_px": l.center_x_px, "center_y_px": l.center_y_px,
              "rotation_deg": l.rotation_deg, "length_px": l.length_px, "width_px": l.width_px,
              "color": l.color, "opacity": l.opacity} for l in msg.lines]
    # Family parameters are float64 and define the lines; the float32 line fields are only
    # authoritative for free-form (custom) patterns.
    geometry = msg.geometry or CENTRED
    if len(msg.parameters):
        return Pattern.from_dict({"family": msg.family, "geometry": geometry,
                                  "parameters": list(msg.parameters)})
    return Pattern.from_dict({"family": msg.family, "geometry": geometry, "lines": lines})
