# The slow mode at 20 kg, q2 = 0: the deployed data-driven filter beside the paper's optimal
# pair (eqs. (25)/(26) on both joints), whose linearised closed loop of eq. (19) has a pair of
# right-half-plane eigenvalues there (0.68 Hz, time constant about 50 s). Both runs hold
# q1 = q2 = 0 with 20 kg, get the same short kick (a 1 N m, 0.2 s torque pulse on both joints
# at the motor side at t = 1 s: two step terms) and run 120 s, lockstep; the growth metric
# (dob_tools.analysis.metrics.envelope_growth) compares the error envelope of the first and
# the last 20 s and fits its growth rate. Run by scripts/run_data_driven_design.sh beside
# data_driven.yaml (--set dd_dir=DIR: the deployed dob_params.yaml; the script names the
# slow_mode_data_certified run). Format: dob_tools/experiments/
# schema.py (dob_experiments/1).
format: dob_experiments/1
description: the slow mode at 20 kg, q2 = 0 - the certified filter beside the paper's optimal pair
variables:
  dd_dir: data_driven_design
parameter_files:
  base: package://dob_controller/config/paper_dob.yaml
  data: ${dd_dir}/dob_params.yaml
defaults:
  figure: slow_mode
  rate_hz: 1000.0
  timing: lockstep
  duration: 120.0
  controller_params: [base]
  simulator: {lockstep_timeout: 5.0, payload: 20.0, initial_positions: [0.0, 0.0]}
  reference: {'*': {type: hold, offset: 0.0}}
  disturbance:
    side: motor
    terms: [{joint: '*', type: step, amplitude: 1.0, t0: 1.0},
            {joint: '*', type: step, amplitude: -1.0, t0: 1.2}]
  metrics: [{type: growth, t_start: 1.2, window: 20.0, segment: 2.0}]
runs:
  - name: slow_mode_paper_optimal
    profile: optimal
    description: 20 kg, q2 = 0, kick at 1 s, the paper's optimal pair (eqs. (25)/(26))
  - name: slow_mode_data_certified
    profile: certified
    controller_params: [base, data]
    description: 20 kg, q2 = 0, kick at 1 s, the deployed certified data-driven filter
