# Health counters of the flexible-arm simulator (published on ~/status, about 10 Hz).

std_msgs/Header header          # simulated time of this report
uint64 steps                    # control periods simulated so far
uint64 commands_accepted        # effort commands applied to the plant
uint64 commands_rejected        # malformed commands refused (NaN/Inf, wrong size, unknown names)
uint64 lockstep_timeouts        # lockstep periods advanced without an answering command
bool command_timeout_active     # true while the motors get zero torque for lack of commands
bool lockstep                   # true in lockstep timing mode
float64 real_time_factor        # simulated seconds per wall second over the last report period
string last_rejection           # reason of the latest refused command ("" if none)
