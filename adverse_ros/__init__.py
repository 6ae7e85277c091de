"""adverse_ros: physical black-line attacks on end-to-end driving networks, closed loop.

The core package is ROS-free: world, scenarios, drivers, patterns, objectives and search can
run in a notebook. The ROS 2 nodes in ``nodes/`` only translate messages to these objects.
"""
