# Outcome of the inverse kinematics for one pose, verified by float64 forward kinematics.
string REASON_OK=ok
string REASON_UNREACHABLE=unreachable
string REASON_JOINT_LIMITS=joint_limits
string REASON_NOT_CONVERGED=not_converged

std_msgs/Header header              # stamp: the pose's stamp; frame_id: the tip link
uint32 index                        # index of the /clean/pose message (window index)
bool success                        # position <= tolerance, orientation <= tolerance, within limits
float64 position_residual_m
float64 orientation_residual_deg
string reason
bool within_velocity_limits         # the step from the previous pose keeps every joint within its URDF velocity limit (true for the first)
float64 max_speed_ratio             # that step's largest joint speed / velocity limit (0 for the first pose)
string fastest_joint                # the joint with that ratio ("" for the first pose)
