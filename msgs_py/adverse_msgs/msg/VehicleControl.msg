# Driver output for one lockstep frame. Field names follow carla_msgs/CarlaEgoVehicleControl.
# header.stamp must equal the stamp of the camera image it answers.
std_msgs/Header header
float32 throttle    # [0, 1]
float32 steer       # [-1, 1], positive = right
float32 brake       # [0, 1]
bool hand_brake
bool reverse
