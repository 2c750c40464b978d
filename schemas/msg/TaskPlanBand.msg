# What a task plan adds to its trajectory (/task/plan/NAME/band): the band of the conditioned
# distribution and what it was conditioned on. The trajectory (the conditioned mean) is
# /task/plan/NAME (trajectory_msgs/JointTrajectory), its status /task/plan/NAME/status.
std_msgs/Header header        # stamp: where the plan starts; frame_id: base
string[] joint_names          # J
float64 sigmas                # the band is the mean -/+ sigmas standard deviations
float64[] time_from_start_s   # M waypoints, seconds
float64[] lower               # M x J, row-major, rad
float64[] upper               # M x J
float64[] via_time_s          # V via-points: seconds from the start
geometry_msgs/Vector3[] via_offset_m  # V: each one's offset from the mean path's endpoint there, m, base
float64[] observed_phase      # O phases conditioned on: 0 the start, 1 the goal, the via-points'
float64[] observed_joints     # O x J: the joints there (the IK of the query's poses), rad
