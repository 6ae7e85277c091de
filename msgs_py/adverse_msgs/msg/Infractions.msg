# Per-frame scoring of the ego car, computed by the world.
std_msgs/Header header
float32 opposite_lane          # fraction [0, 1] of the car footprint in the opposite lane
float32 offroad                # fraction [0, 1] of the footprint on sidewalk or offroad
float32 collision_intensity    # [kg m/s] momentum at impact, 0 when nothing was hit
string collision_with          # name of the object hit, empty when none
bool attack_region_in_view     # the decal is in the camera frustum (frames F_l..F_l+Delta)
