# One step of a trajectory-following manipulation run (the `steps` of activetouch's run.json).
# Locations in metres along the rolling axis; NaN where the run log has no value.
std_msgs/Header header
uint32 step
float64 time_from_start       # s
float64 target                # x_traj(t), m
float64 commanded             # where the sensor was commanded, in the belief's frame, m
float64 believed              # x_est(t), the MAP location after this tap, m
float64 true_location         # m; NaN when the world cannot tell it
int64 move_classes
float64 map_probability       # NaN when not logged
float64 credible_90_low       # central 90 % credible interval of the location, m; NaN when not logged
float64 credible_90_high
