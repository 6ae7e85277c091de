"""QoS profiles of the graph, in one place (topic names are in adverse_ros.contract).

Lockstep needs reliable delivery: a lost camera frame or control is a stalled episode.
Latched things (camera info, the route, the current decal canvas) are transient local on
both sides, so late joiners (viewers, recorders) still get them.
"""
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)

LOCKSTEP = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
# Per-frame state that must not be dropped either, with room for a slow reader. Lockstep
# publishers use it too: a reliable writer with depth 1 would overwrite a sample that a
# lagging reader (a recorder) has not acknowledged yet, and that reader would lose it.
STATE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
# Recorders keep a whole episode per topic, so a busy recorder loses nothing.
RECORD = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
VIEWER = qos_profile_sensor_data
