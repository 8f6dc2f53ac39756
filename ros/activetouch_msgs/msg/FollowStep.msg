# One tap of an edge-following run, as the loop logged it (the `steps` of activetouch's run.json).
# Positions in metres, angles in radians (REP-103); the run log holds millimetres and degrees.
std_msgs/Header header
uint32 tap
geometry_msgs/Point commanded       # where the loop commanded the tap (z = 0)
geometry_msgs/Point sensor          # where the robot reported the sensor (z = 0)
float64 radial_estimate             # r_est, m
float64 map_angle                   # MAP angle of the belief, rad
float64 confidence                  # probability of the MAP angle
geometry_msgs/Point believed_edge   # sensor minus r_est along the outward normal, m
bool decided
geometry_msgs/Vector3 move          # the move after this tap, m
bool has_truth                      # false: `truth` holds no information
activetouch_msgs/TrueEdge truth
