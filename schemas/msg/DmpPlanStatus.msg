# The query a DMP plan answers and how it went (/dmp/plan/NAME/status, one message per plan).
# The trajectory is /dmp/plan/NAME (trajectory_msgs/JointTrajectory) and its endpoint path
# /dmp/plan/NAME/path (nav_msgs/Path); neither is written when the IK failed.
string STATUS_OK=ok
string STATUS_IK_FAILED=ik-failed
string STATUS_LIMITS_VIOLATED=limits-violated
string SOURCE_BUILTIN=builtin         # reproduce: always planned
string SOURCE_CONFIG=config           # a [[dmp.plan]] table of the config
string SOURCE_COMMAND=command         # demoreel plan: planned again by a later process of the take

std_msgs/Header header                # stamp: where the plan starts (the take's time base); frame_id: base
string name
string source
string mode                           # joint (the thesis's) or cartesian (the endpoint on the demonstration's schedule)
geometry_msgs/Vector3 start_offset_m  # the query: offsets of the first and last /clean/pose, m, base
geometry_msgs/Vector3 goal_offset_m
string goal_rotate_axis               # n, o or a: the hand-frame axis the goal is turned about
float64 goal_rotate_deg
string status
string detail                         # why not ok, in words
string ik_failed_end                  # start, goal or path (empty when the IK succeeded)
string ik_reason                      # unreachable, joint_limits or not_converged
string violated_joint                 # the first limit violation (empty when none)
float64 violated_time_s               # seconds from the plan's start
string violated_kind                  # position or velocity
float64 violated_value                # rad or rad/s
float64 violated_limit                # the URDF's limit it crossed
# Measures (NaN where they do not apply):
float64 joint_mse_rad2                # against the demonstration's IK joints at its measured samples
float64 final_position_error_m        # the last endpoint against the query's goal pose
float64 final_orientation_error_deg
float64 max_joint_speed_rad_s
float64 translation_done_s            # t_T: the endpoint stays within 5% of the start-goal distance of its end after it
float64 rho                           # early turn: angle(R(0), R(t_T)) / angle(R(0), R(tau))
float64 rho_relative                  # the same with angles from the planner's own reproduction
float64 max_velocity_jump_fraction    # largest jump of a joint velocity between samples / the plan's peak speed
