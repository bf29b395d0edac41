# Figs. 10/11 of Yun & Su (2014) with the data-driven Q-filters beside the paper's.
# The data-driven parameter file is what the certified search wrote for the identified nominal
# model (${dd_dir}/dob_params.yaml: gains, nominal model and the profile certified); the paper's
# filters are the profiles of dob_controller's paper_dob.yaml ((25)/(26)
# and the binomial with wc = a_2/3). Run by scripts/run_data_driven_design.sh
# (--set dd_dir=DIR). Format: dob_tools/experiments/schema.py (dob_experiments/1).
format: dob_experiments/1
description: Figs. 10/11 with the certified data-driven filter beside the paper's
variables:
  dd_dir: data_driven_design
parameter_files:
  base: package://dob_controller/config/paper_dob.yaml
  data: ${dd_dir}/dob_params.yaml
defaults:
  rate_hz: 1000.0
  timing: lockstep
  controller_params: [base]
  simulator: {lockstep_timeout: 5.0}
  reference: {'*': {type: hold, offset: 0.0}}
runs:
  - name: fig10_motor_paper_binomial
    figure: fig10
    profile: binomial
    description: Fig. 10 sinusoidal disturbance (1 N m, 0.5 rad/s) at the motor side, the paper's binomial filter
    duration: 30.0
    disturbance: {side: motor, terms: [{joint: '*', type: sinusoid, amplitude: 1.0, frequency: 0.5, t0: 0.0, phase: 0.0}]}
    metrics: [{type: amplitude, frequency: 0.5}]
    compare: {group: fig10_motor_paper, filter: binomial}
  - name: fig11_motor_paper_binomial
    figure: fig11
    profile: binomial
    description: Fig. 11 1 N m step disturbance at t = 3 s at the motor side, the paper's binomial filter
    duration: 8.0
    disturbance: {side: motor, terms: [{joint: '*', type: step, amplitude: 1.0, t0: 3.0}]}
    metrics: [{type: max_deviation}]
    compare: {group: fig11_motor_paper, filter: binomial}
  - name: fig10_motor_paper_optimal
    figure: fig10
    profile: optimal
    description: Fig. 10 sinusoidal disturbance (1 N m, 0.5 rad/s) at the motor side, the paper's optimal filter
    duration: 30.0
    disturbance: {side: motor, terms: [{joint: '*', type: sinusoid, amplitude: 1.0, frequency: 0.5, t0: 0.0, phase: 0.0}]}
    metrics: [{type: amplitude, frequency: 0.5}]
    compare: {group: fig10_motor_paper, filter: optimal}
  - name: fig11_motor_paper_optimal
    figure: fig11
    profile: optimal
    description: Fig. 11 1 N m step disturbance at t = 3 s at the motor side, the paper's optimal filter
    duration: 8.0
    disturbance: {side: motor, terms: [{joint: '*', type: step, amplitude: 1.0, t0: 3.0}]}
    metrics: [{type: max_deviation}]
    compare: {group: fig11_motor_paper, filter: optimal}
  - name: fig10_motor_data_certified
    figure: fig10
    profile: certified
    controller_params: [base, data]
    description: Fig. 10 sinusoidal disturbance (1 N m, 0.5 rad/s) at the motor side, the certified data-driven filter
    duration: 30.0
    disturbance: {side: motor, terms: [{joint: '*', type: sinusoid, amplitude: 1.0, frequency: 0.5, t0: 0.0, phase: 0.0}]}
    metrics: [{type: amplitude, frequency: 0.5}]
  - name: fig11_motor_data_certified
    figure: fig11
    profile: certified
    controller_params: [base, data]
    description: Fig. 11 1 N m step disturbance at t = 3 s at the motor side, the certified data-driven filter
    duration: 8.0
    disturbance: {side: motor, terms: [{joint: '*', type: step, amplitude: 1.0, t0: 3.0}]}
    metrics: [{type: max_deviation}]
  - name: fig10_link_paper_binomial
    figure: fig10
    profile: binomial
    description: Fig. 10 sinusoidal disturbance (1 N m, 0.5 rad/s) at the link side, the paper's binomial filter
    duration: 30.0
    disturbance: {side: link, terms: [{joint: '*', type: sinusoid, amplitude: 1.0, frequency: 0.5, t0: 0.0, phase: 0.0}]}
    metrics: [{type: amplitude, frequency: 0.5}]
    compare: {group: fig10_link_paper, filter: binomial}
  - name: fig11_link_paper_binomial
    figure: fig11
    profile: binomial
    description: Fig. 11 1 N m step disturbance at t = 3 s at the link side, the paper's binomial filter
    duration: 8.0
    disturbance: {side: link, terms: [{joint: '*', type: step, amplitude: 1.0, t0: 3.0}]}
    metrics: [{type: max_deviation}]
    compare: {group: fig11_link_paper, filter: binomial}
  - name: fig10_link_paper_optimal
    figure: fig10
    profile: optimal
    description: Fig. 10 sinusoidal disturbance (1 N m, 0.5 rad/s) at the link side, the paper's optimal filter
    duration: 30.0
    disturbance: {side: link, terms: [{joint: '*', type: sinusoid, amplitude: 1.0, frequency: 0.5, t0: 0.0, phase: 0.0}]}
    metrics: [{type: amplitude, frequency: 0.5}]
    compare: {group: fig10_link_paper, filter: optimal}
  - name: fig11_link_paper_optimal
    figure: fig11
    profile: optimal
    description: Fig. 11 1 N m step disturbance at t = 3 s at the link side, the paper's optimal filter
    duration: 8.0
    disturbance: {side: link, terms: [{joint: '*', type: step, amplitude: 1.0, t0: 3.0}]}
    metrics: [{type: max_deviation}]
    compare: {group: fig11_link_paper, filter: optimal}
  - name: fig10_link_data_certified
    figure: fig10
    profile: certified
    controller_params: [base, data]
    description: Fig. 10 sinusoidal disturbance (1 N m, 0.5 rad/s) at the link side, the certified data-driven filter
    duration: 30.0
    disturbance: {side: link, terms: [{joint: '*', type: sinusoid, amplitude: 1.0, frequency: 0.5, t0: 0.0, phase: 0.0}]}
    metrics: [{type: amplitude, frequency: 0.5}]
  - name: fig11_link_data_certified
    figure: fig11
    profile: certified
    controller_params: [base, data]
    description: Fig. 11 1 N m step disturbance at t = 3 s at the link side, the certified data-driven filter
    duration: 8.0
    disturbance: {side: link, terms: [{joint: '*', type: step, amplitude: 1.0, t0: 3.0}]}
    metrics: [{type: max_deviation}]
