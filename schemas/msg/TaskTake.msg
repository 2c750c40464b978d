# One take of a task (/task/takes, one message per take): its samples as the task learned from
# them and its leave-one-out verdict.
std_msgs/Header header        # stamp: the take's first sample (the take's time base); frame_id: base
string name                   # the take's file name
string take_sha256            # the sha256 of its bytes
float64[] time_s              # N samples: seconds since the first (its joint demonstration's)
float64[] phase               # N: where they lie on the task's phase, after alignment
bool[] measured               # N: false where a sample was filled in (no pose, or its IK failed)
float64[] positions           # N x J joints, row-major, rad
geometry_msgs/Pose start      # its first /clean/pose
geometry_msgs/Pose goal       # its last
bool used                     # the model was learned from it
float64 log_likelihood        # per value, under the model learned without it, given its own start and goal
float64 score                 # that in robust standard deviations from the takes' median
bool outlier                  # score < -outlier_z
string reason                 # why, in words (empty when not an outlier)
string[] worst_joints         # the joints furthest from the model, worst first
float64 worst_from            # the part of the movement where they are (phase; NaN when not an outlier)
float64 worst_to
