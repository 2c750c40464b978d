# Cleaning statistics of one window of records (docs/method.md, steps 2-4).
# Positions are in the robot frame (metres) after the camera-to-robot change of frame.
std_msgs/Header header                # stamp: the window's centre, in the take's time base
uint32 index                          # window k covers [t0 + k*window_s, t0 + (k+1)*window_s)
builtin_interfaces/Time start
builtin_interfaces/Time end
uint32 records_in
uint32 records_discarded              # by the cosine (or tracking-state) filter
float32 discarded_fraction            # records_discarded / records_in
bool has_pose                         # false: no record kept, the window yields no pose
geometry_msgs/Vector3 wrist_range     # max - min per axis over kept records, metres
geometry_msgs/Vector3 hand_range
geometry_msgs/Vector3 thumb_range
geometry_msgs/Vector3 wrist_std       # population std (ddof = 0) per axis, metres
geometry_msgs/Vector3 hand_std
geometry_msgs/Vector3 thumb_std
bool orientation_outlier              # its orientation was far from its neighbours' and comes from them
float64 orientation_spread_deg        # RMS angle of the kept records' own R = [n o a] around the window's, degrees
