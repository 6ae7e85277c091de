"""Every topic of the graph with its message type and the QoS its readers use."""
from __future__ import annotations

from nav_msgs.msg import Odometry, Path
from rclpy.qos import DurabilityPolicy, QoSProfile
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker

from adverse_msgs.msg import (AttackPattern, EpisodeSummary, Infractions, RouteCommand,
                              VehicleControl)
from adverse_ros import contract as ct
from rosio import qos

TF, TF_STATIC = ct.TF, ct.TF_STATIC      # latched /tf_static, as tf2's static broadcasters

# topic -> (type, QoS of a recorder). Latched topics are read transient local, like their
# publishers; the rest with a history deep enough for a whole episode.
RECORDED = {
    ct.CLOCK: (Clock, qos.RECORD),
    ct.IMAGE: (Image, qos.RECORD),
    ct.CAMERA_INFO: (CameraInfo, qos.LATCHED_FRAMES),
    ct.ODOM: (Odometry, qos.RECORD),
    ct.ROUTE_COMMAND: (RouteCommand, qos.RECORD),
    ct.ROUTE: (Path, qos.LATCHED),
    ct.INFRACTIONS: (Infractions, qos.RECORD),
    ct.CONTROL: (VehicleControl, qos.RECORD),
    ct.APPLIED_CONTROL: (VehicleControl, qos.RECORD),
    ct.SUMMARY: (EpisodeSummary, qos.RECORD),
    ct.PATTERN: (AttackPattern, qos.LATCHED),
    ct.CANVAS: (Image, qos.LATCHED),
    ct.PATCH_MARKER: (Marker, qos.LATCHED),
    TF: (TFMessage, qos.RECORD),
    TF_STATIC: (TFMessage, qos.LATCHED),
}


def offered(topic: str) -> QoSProfile:
    """The QoS the graph's writers offer on a recorded topic, for the bags' metadata: latched
    topics are written as they are read; every other topic's writers use STATE."""
    profile = RECORDED[topic][1]
    return profile if profile.durability == DurabilityPolicy.TRANSIENT_LOCAL else qos.STATE


def msgtype(cls) -> str:
    """'pkg/msg/Name' of a generated message class."""
    return f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"
