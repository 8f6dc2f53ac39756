# Ground truth about the edge near a sensor position, known only in simulation.
# Metres and radians (REP-103); activetouch's run logs hold millimetres and degrees.
float64 signed_distance   # to the outline, m; positive outside the object
float64 tangent           # tangent angle at the nearest outline point, rad, object on the left
geometry_msgs/Point nearest   # nearest outline point, m (z = 0, the table top)
