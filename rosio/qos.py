"""QoS profiles of the graph, in one place (topic names are in adverse_ros.contract).

Lockstep needs reliable delivery: a lost camera frame or control is a stalled episode.
Latched things (camera info, the route, the current decal canvas) are transient local on
both sides, so late joiners (viewers, recorders) still get them.
"""
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy, qos_profile_sensor_data)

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
# Latched and sent with every frame (camera info): a late joiner still gets the latest, and
# STATE's depth keeps a lagging recorder from losing frames as depth 1 would.
LATCHED_FRAMES = QoSProfile(depth=STATE.depth, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL,
                            history=HistoryPolicy.KEEP_LAST)
VIEWER = qos_profile_sensor_data

# No QoS-event handlers on the graph's own per-frame entities: rclpy rebuilds its wait set
# from every handler on each message (measured: the recorder's mission CPU 9.3 -> 7.5 ms a
# frame with these and the injector's fix). Where a node of a user meets ours (the world's
# control subscription), the default handlers stay, so a mismatched QoS is still logged --
# and a user's own entities log it on their side too.
QUIET_PUB = PublisherEventCallbacks(use_default_callbacks=False)
QUIET_SUB = SubscriptionEventCallbacks(use_default_callbacks=False)

# RMW_DURATION_INFINITE, as rosbag2 stores it.
_INFINITE = {"sec": 9223372036, "nsec": 854775807}


def rosbag2_profile(profile: QoSProfile) -> dict:
    """``profile`` as rosbag2 stores an offered QoS in ``offered_qos_profiles`` (rosbag2_storage
    qos.cpp, metadata version 9: policies by lower-case name, durations as sec/nsec). Defaults
    are written as discovery reports them for our publishers (rclpy's
    get_publishers_info_by_topic, seen here): infinite durations, automatic liveliness."""
    def duration(d) -> dict:
        ns = d.nanoseconds
        return _INFINITE if ns == 0 or ns >= 2**63 - 1 else {"sec": ns // 10**9,
                                                             "nsec": ns % 10**9}
    liveliness = profile.liveliness
    if liveliness == LivelinessPolicy.SYSTEM_DEFAULT:
        liveliness = LivelinessPolicy.AUTOMATIC
    return {"history": profile.history.name.lower(), "depth": profile.depth,
            "reliability": profile.reliability.name.lower(),
            "durability": profile.durability.name.lower(),
            "deadline": duration(profile.deadline), "lifespan": duration(profile.lifespan),
            "liveliness": liveliness.name.lower(),
            "liveliness_lease_duration": duration(profile.liveliness_lease_duration),
            "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions)}
