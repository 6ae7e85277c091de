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
# publishers use it too: a reliable writer overwrites a sample that a lagging reader (a
# recorder) has not acknowledged yet once its history is full, and that reader loses it.
# Depth 10 was measured to lose 4 frames of a recorder on this loaded 2-core machine (about
# 150 ms of frames at the lean lockstep's rate); 200 frames is 2-3 s of slack.
STATE = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
# Recorders keep a whole episode per topic, so a busy recorder loses nothing.
RECORD = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
# The world's control subscription keeps every sample until its callback has seen it: with a
# depth-1 history, a stale or foreign control arriving just after the driver's answer would
# overwrite it unread and stall the episode. History is not part of QoS compatibility, so
# any reliable control publisher still matches.
CONTROL_IN = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                        history=HistoryPolicy.KEEP_ALL)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
VIEWER = qos_profile_sensor_data
