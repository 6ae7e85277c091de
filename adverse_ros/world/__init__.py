"""The ROS-free world: towns, roads, scenarios, the ego vehicle, camera, weather, the
pybullet scene and the lockstep simulator (``simulator.World``)."""
