# One joint's control quantities in one controller cycle (part of ControllerState).
# Angles in rad, rates in rad/s, torques in N m (joint side, after the gear).

string name                     # joint name, as in the controller's `joints` parameter
float64 reference               # link angle reference r [rad]
float64 reference_velocity      # dr/dt [rad/s]
float64 position                # measured link angle q [rad]
float64 velocity                # measured link velocity dq/dt [rad/s]
float64 motor_position          # measured motor angle q_M [rad] (NaN when not available)
float64 motor_velocity          # measured motor velocity dq_M/dt [rad/s] (NaN when not available)
float64 error                   # tracking error r - q [rad]
float64 pd_torque               # PD output tau_cmd [N m]
float64 disturbance_estimate    # DOB estimate d_hat, after its saturation [N m]
float64 total_torque            # commanded torque tau = tau_cmd + d_hat after saturation [N m]
bool saturated                  # true when the torque limit or the estimate limit was active
float64 excitation              # identification excitation contained in total_torque [N m] (0 when off)
