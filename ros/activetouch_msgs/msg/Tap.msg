# One tap as the tactile sensor recorded it, with the robot-reported pose at the bottom of the press.
std_msgs/Header header    # frame_id: the work object the pose is in
uint32 index              # tap number in the run, from 0
string sensor             # the sensor's name
geometry_msgs/Pose pose   # m and a unit quaternion (REP-103); the project's poses are in mm
uint32 n_samples
uint32 n_dims
float32[] values          # n_samples x n_dims, sample-major, in the sensor's own units
