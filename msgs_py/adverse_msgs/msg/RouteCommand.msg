# High-level route command, CARLA 0.8 codes as used by the CIL network.
uint8 REACH_GOAL=0
uint8 LANE_FOLLOW=2
uint8 LEFT=3
uint8 RIGHT=4
uint8 STRAIGHT=5
std_msgs/Header header
uint8 command
float32 distance_to_goal_m
