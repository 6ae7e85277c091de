"""ROS glue shared by the nodes and the launcher: message <-> core conversions, QoS profiles,
the topic table, the node life cycle, typed parameters, the episode recorder, and the
client and runner a mission uses to drive episodes through the graph."""
