# Short runs for the tests (500 Hz, a few simulated seconds): format dob_experiments/1.
format: dob_experiments/1
description: test runs
parameter_files:
  paper: package://dob_controller/config/paper_dob.yaml
defaults:
  rate_hz: 500.0
  timing: lockstep
  controller_params: [paper]
  reference: {'*': {type: hold, offset: 0.0}}
  simulator: {lockstep_timeout: 5.0}
runs:
  - name: step_motor_binomial
    figure: fig11
    profile: binomial
    duration: 2.0
    disturbance: {side: motor, terms: [{joint: '*', type: step, amplitude: 1.0, t0: 0.5}]}
    metrics: [{type: max_deviation}]
    compare: {group: step_motor, filter: binomial}
  - name: step_motor_optimal
    figure: fig11
    profile: optimal
    duration: 2.0
    disturbance: {side: motor, terms: [{joint: joint1, type: step, amplitude: 1.0, t0: 0.5},
                                       {joint: 1, type: step, amplitude: 1.0, t0: 0.5}]}
    metrics: [{type: max_deviation}]
    compare: {group: step_motor, filter: optimal}
  - name: swap_binomial_to_optimal
    profile: binomial
    duration: 1.0
    swap: {at: 0.5, to: optimal}
    disturbance: {side: motor, terms: [{joint: '*', type: step, amplitude: 1.0, t0: 0.2}]}
    metrics: [{type: max_deviation}]
  - name: refused_swap
    profile: binomial
    duration: 10.0
    swap: {at: 5.0, to: no_such_profile}
  - name: refused_start
    profile: binomial
    duration: 2.0
    controller: {joint1.kp: -1.0}
