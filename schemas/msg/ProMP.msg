# A task learned from many takes of one label (demoreel learn, /task/model): a Probabilistic
# Movement Primitive over joint trajectories (Paraschos et al. 2013) on the phase z in [0, 1]:
#   q_j(z) = phi(z) . w_j,  phi_b(z) = g_b(z) / sum_c g_c(z),  g_b(z) = exp(-(z - c_b)^2 / (2 h)),
#   c_b = b / (B - 1),  h = -1 / (8 B^2 ln(basis_overlap)),  w ~ N(weight_mean, weight_cov)
# Everything needed to condition and plan again without the takes.
std_msgs/Header header        # stamp: 0 (a task has no time base of its own); frame_id: base
string label                  # the takes' demonstration label
string tip                    # the IK tip link the joints are for
string[] names                # J joints (Baxter's right arm, rad)
uint32 basis_functions        # B per joint
float64 basis_overlap
float64 duration_s            # a plan's length: the takes' mean duration, seconds
float64[] weight_mean         # J*B, joint after joint: joint j's are [j*B, (j+1)*B)
float64[] weight_cov          # (J*B) x (J*B), row-major: the full covariance (joints co-vary)
float64[] noise_var           # J: the observation noise of each joint, rad^2
geometry_msgs/Pose start      # the takes' mean first /clean/pose (hand frame R = [n o a], base)
geometry_msgs/Pose goal       # their mean last one: a query's offsets move these
string alignment              # time (normalised) or dtw (warped onto the takes' mean after it)
string basis_reason           # how B was chosen
float64 outlier_z             # a take scoring below -outlier_z is an outlier
