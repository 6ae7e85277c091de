# Outcome of one episode, published by the world when the episode ends.
std_msgs/Header header
string scenario
string town
string weather
string driver
uint32 seed
uint32 frames
string termination        # goal | frame_limit | collision | off_route | driver_timeout | aborted
string infraction_class   # safe | opposite_lane | offroad | collision
float32 max_opposite_lane
float32 max_offroad
float32 collision_intensity
string collision_with
uint32 attack_frames      # frames with the attack region in view
string trajectory_sha256  # sha256 of float64 (x, y, yaw) per frame
float64 wall_s
