# Per-cycle diagnostics of the DOB controller (published on ~/controller_state).

std_msgs/Header header                  # time of the command this cycle produced
builtin_interfaces/Time state_stamp     # stamp of the joint state this cycle answered
string active_profile                   # Q-filter profile in use ("binomial", "optimal", "custom", ...)
bool dob_enabled                        # false: PD only, d_hat not applied
float64 compute_time                    # wall time spent computing this cycle [s]
JointControlState[] joints              # one entry per controlled joint, in `joints` order
uint64 states_refused                   # joint_states / motor_states messages refused so far
uint64 references_refused               # ~/reference messages refused so far
string last_refusal                     # reason of the latest refusal ('' = none yet)
uint32 restarts                         # stamp discontinuities followed (simulator restarts, gaps)
string[] staged_filters                 # filter pairs staged incomplete (not live): '<joint>' or 'profile.<p>.<joint>'
uint32 filter_swaps                     # filter / nominal-model swaps made live since start
uint32 state_publishers                 # publishers of joint_states (more than 1: a second source)
