# A learned Dynamic Movement Primitive per dimension (Pastor et al. 2009 form, docs/method.md step 8):
#   tau v' = K (g - x) - D v - K (g - x0) s + K f(s),   tau x' = v,   tau s' = -alpha s
#   f(s) = sum_i w_i psi_i(s) s / sum_i psi_i(s),      psi_i(s) = exp(-h_i (s - c_i)^2)
# Everything needed to plan again without the take: gains, phase constant, basis, weights,
# tau, start, goal, the dimension names and the plans' sample time.
std_msgs/Header header   # stamp: the demonstration's first sample (the take's time base); frame_id: base
string label             # the take's demonstration label (which selects the thesis's experiments)
string[] names           # J dimensions: Baxter joint names (joint space, rad), or x y z rx ry rz (the
                         # endpoint in base, m, and its rotation vector from the first pose, hand frame, rad)
float64 tau              # seconds: the demonstration's length
float64 dt               # seconds: the plans' sample time (tau is a whole number of them)
float64 k_gain           # K
float64 d_gain           # D
float64 alpha            # phase constant: s(tau) = exp(-alpha)
string basis_reason      # how the basis count B was chosen (the config's, or by cross-validation)
float64[] centres        # B basis centres c_i, in the phase
float64[] widths         # B basis widths h_i
float64[] weights        # J x B weights, row-major: dimension j's are [j*B, (j+1)*B)
float64[] start          # J: the demonstration's first sample
float64[] goal           # J: its last
