# A threshold (or forced MAP) decision of an edge-following run (the `decisions` of run.json).
std_msgs/Header header
uint32 tap                          # the deciding tap
geometry_msgs/Point sensor          # robot-reported sensor position at that tap, m
float64 angle                       # decided edge angle, rad
float64 probability                 # its marginal probability
float64 radial_estimate             # r_est, m
uint32 taps                         # taps this decision took
bool forced                         # decided by MAP after the tap limit, not by the threshold
bool has_truth
activetouch_msgs/TrueEdge truth
float64 angle_error                 # |angle - true tangent|, rad; NaN without truth
float64 radial_error                # |r_est - true signed distance|, m; NaN without truth
