# Health counters of the flexible-arm simulator (published on ~/status, about 10 Hz, and at
# once when the simulator enters or leaves its safe state).

std_msgs/Header header          # simulated time of this report
uint64 steps                    # control periods simulated so far
uint64 commands_accepted        # effort commands applied to the plant
uint64 commands_rejected        # commands refused, all reasons (sum of the rejected_* below)
uint64 rejected_size            # wrong number of joints / names and efforts of unequal length
uint64 rejected_names           # unknown or duplicate joint names
uint64 rejected_non_finite      # NaN or Inf effort
uint64 rejected_range           # |effort| above torque_limit
uint64 rejected_stamp           # stamp does not answer the current state (future, earlier, stale)
uint64 commands_duplicate       # lockstep: a second answer to an already answered state (ignored)
uint64 disturbances_accepted    # disturbance_torque messages applied
uint64 disturbances_rejected    # disturbance_torque messages refused (size, names, NaN, range)
uint64 lockstep_timeouts        # lockstep periods advanced without an answering command
uint64 non_finite_steps         # steps whose result was non-finite or beyond the state bound
bool command_timeout_active     # true while the motors get zero torque for lack of commands
bool safe_state                 # true after a refused (non-finite) step until a valid command
bool lockstep                   # true in lockstep timing mode
float64 real_time_factor        # simulated seconds per wall second over the last report period
string last_rejection           # reason of the latest refused command or disturbance ("" if none)
string fault                    # reason of the latest refused step ("" if none so far)
