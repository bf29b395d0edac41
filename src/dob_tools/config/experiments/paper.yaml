# The experiments of Yun & Su, IEEE TCST 2014, Sec. IV.C (Figs. 9-11), plus a profile swap on
# the running controller - as data. Format: dob_tools/experiments/schema.py (dob_experiments/1).
# Run: run_experiments paper.yaml --out DIR --set design_dir=DESIGN_DIR [--jobs N]
# (scripts/run_paper_experiments.sh designs the filters into DESIGN_DIR first).
#
# Adding an experiment is one entry under runs: (or a second file given to run_experiments).
format: dob_experiments/1
description: Yun & Su (2014) Figs. 9-11 with the designed Q-filters, and a bumpless swap
variables:
  design_dir: design          # where design_qfilter wrote dob_params.yaml and design_record.json
parameter_files:
  # limits, references, rate: the paper's controller config (its filters are replaced below)
  base: package://dob_controller/config/paper_dob.yaml
  # the designer's filters for the paper's weights (supremum of (15) and wc = a_2/3), taken from
  # design_record.json by dob_tools.experiments.deploy (profiles binomial, optimal)
  paper_pair: ${design_dir}/deployed_paper_pair.yaml
  # the designer's params file as written: the nearest certified pair (profiles binomial, optimal)
  certified: ${design_dir}/dob_params.yaml
defaults:
  rate_hz: 1000.0
  timing: lockstep
  controller_params: [base, paper_pair]
  simulator: {lockstep_timeout: 5.0}
runs:
  - name: fig9_binomial
    figure: fig9
    profile: binomial
    description: Fig. 9 sinusoidal reference (1 rad, 0.4 rad/s), binomial
    duration: 20.0
    reference: {'*': {type: sine, amplitude: 1.0, frequency: 0.4, offset: 0.0, phase: 0.0}}
    metrics: [{type: amplitude, frequency: 0.4}]
    compare: {group: fig9, filter: binomial}
  - name: fig9_optimal
    figure: fig9
    profile: optimal
    description: Fig. 9 sinusoidal reference (1 rad, 0.4 rad/s), optimal
    duration: 20.0
    reference: {'*': {type: sine, amplitude: 1.0, frequency: 0.4, offset: 0.0, phase: 0.0}}
    metrics: [{type: amplitude, frequency: 0.4}]
    compare: {group: fig9, filter: optimal}
  - name: fig10_link_binomial
    figure: fig10
    profile: binomial
    description: Fig. 10 sinusoidal disturbance (1 N m, 0.5 rad/s) at the link side, binomial
    duration: 30.0
    reference: {'*': {type: hold, offset: 0.0}}
    disturbance: {side: link, terms: [{joint: '*', type: sinusoid, amplitude: 1.0, frequency: 0.5, t0: 0.0, phase: 0.0}]}
    metrics: [{type: amplitude, frequency: 0.5}]
    compare: {group: fig10_link, filter: binomial}
  - name: fig11_link_binomial
    figure: fig11
    profile: binomial
    description: Fig. 11 1 N m step disturbance at t = 3 s at the link side, binomial
    duration: 8.0
    reference: {'*': {type: hold, offset: 0.0}}
    disturbance: {side: link, terms: [{joint: '*', type: step, amplitude: 1.0, t0: 3.0}]}
    metrics: [{type: max_deviation}]
    compare: {group: fig11_link, filter: binomial}
  - name: fig10_link_optimal
    figure: fig10
    profile: optimal
    description: Fig. 10 sinusoidal disturbance (1 N m, 0.5 rad/s) at the link side, optimal
    duration: 30.0
    reference: {'*': {type: hold, offset: 0.0}}
    disturbance: {side: link, terms: [{joint: '*', type: sinusoid, amplitude: 1.0, frequency: 0.5, t0: 0.0, phase: 0.0}]}
    metrics: [{type: amplitude, frequency: 0.5}]
    compare: {group: fig10_link, filter: optimal}
  - name: fig11_link_optimal
    figure: fig11
    profile: optimal
    description: Fig. 11 1 N m step disturbance at t = 3 s at the link side, optimal
    duration: 8.0
    reference: {'*': {type: hold, offset: 0.0}}
    disturbance: {side: link, terms: [{joint: '*', type: step, amplitude: 1.0, t0: 3.0}]}
    metrics: [{type: max_deviation}]
    compare: {group: fig11_link, filter: optimal}
  - name: fig10_motor_binomial
    figure: fig10
    profile: binomial
    description: Fig. 10 sinusoidal disturbance (1 N m, 0.5 rad/s) at the motor side, binomial
    duration: 30.0
    reference: {'*': {type: hold, offset: 0.0}}
    disturbance: {side: motor, terms: [{joint: '*', type: sinusoid, amplitude: 1.0, frequency: 0.5, t0: 0.0, phase: 0.0}]}
    metrics: [{type: amplitude, frequency: 0.5}]
    compare: {group: fig10_motor, filter: binomial}
  - name: fig11_motor_binomial
    figure: fig11
    profile: binomial
    description: Fig. 11 1 N m step disturbance at t = 3 s at the motor side, binomial
    duration: 8.0
    reference: {'*': {type: hold, offset: 0.0}}
    disturbance: {side: motor, terms: [{joint: '*', type: step, amplitude: 1.0, t0: 3.0}]}
    metrics: [{type: max_deviation}]
    compare: {group: fig11_motor, filter: binomial}
  - name: fig10_motor_optimal
    figure: fig10
    profile: optimal
    description: Fig. 10 sinusoidal disturbance (1 N m, 0.5 rad/s) at the motor side, optimal
    duration: 30.0
    reference: {'*': {type: hold, offset: 0.0}}
    disturbance: {side: motor, terms: [{joint: '*', type: sinusoid, amplitude: 1.0, frequency: 0.5, t0: 0.0, phase: 0.0}]}
    metrics: [{type: amplitude, frequency: 0.5}]
    compare: {group: fig10_motor, filter: optimal}
  - name: fig11_motor_optimal
    figure: fig11
    profile: optimal
    description: Fig. 11 1 N m step disturbance at t = 3 s at the motor side, optimal
    duration: 8.0
    reference: {'*': {type: hold, offset: 0.0}}
    disturbance: {side: motor, terms: [{joint: '*', type: step, amplitude: 1.0, t0: 3.0}]}
    metrics: [{type: max_deviation}]
    compare: {group: fig11_motor, filter: optimal}
  - name: swap_binomial_to_optimal
    figure: swap
    profile: binomial
    description: Fig. 10 (motor side) with a swap binomial -> optimal at t = 20 s on the running controller
    duration: 40.0
    reference: {'*': {type: hold, offset: 0.0}}
    disturbance: {side: motor, terms: [{joint: '*', type: sinusoid, amplitude: 1.0, frequency: 0.5, t0: 0.0, phase: 0.0}]}
    swap: {at: 20.0, to: optimal}
    metrics: [{type: swap, frequency: 0.5}]
  # The certified pair the designer writes into dob_params.yaml, beside the paper's pair, at the
  # motor side (at the link side the filter shape hardly matters: ratio ~0.95 in both pairs).
  - name: fig10_motor_binomial_certified
    figure: fig10
    profile: binomial
    description: Fig. 10 at the motor side with the certified binomial filter of dob_params.yaml
    controller_params: [base, certified]
    duration: 30.0
    reference: {'*': {type: hold, offset: 0.0}}
    disturbance: {side: motor, terms: [{joint: '*', type: sinusoid, amplitude: 1.0, frequency: 0.5, t0: 0.0, phase: 0.0}]}
    metrics: [{type: amplitude, frequency: 0.5}]
    compare: {group: fig10_motor_certified, filter: binomial}
  - name: fig11_motor_binomial_certified
    figure: fig11
    profile: binomial
    description: Fig. 11 at the motor side with the certified binomial filter of dob_params.yaml
    controller_params: [base, certified]
    duration: 8.0
    reference: {'*': {type: hold, offset: 0.0}}
    disturbance: {side: motor, terms: [{joint: '*', type: step, amplitude: 1.0, t0: 3.0}]}
    metrics: [{type: max_deviation}]
    compare: {group: fig11_motor_certified, filter: binomial}
  - name: fig10_motor_optimal_certified
    figure: fig10
    profile: optimal
    description: Fig. 10 at the motor side with the certified optimal filter of dob_params.yaml
    controller_params: [base, certified]
    duration: 30.0
    reference: {'*': {type: hold, offset: 0.0}}
    disturbance: {side: motor, terms: [{joint: '*', type: sinusoid, amplitude: 1.0, frequency: 0.5, t0: 0.0, phase: 0.0}]}
    metrics: [{type: amplitude, frequency: 0.5}]
    compare: {group: fig10_motor_certified, filter: optimal}
  - name: fig11_motor_optimal_certified
    figure: fig11
    profile: optimal
    description: Fig. 11 at the motor side with the certified optimal filter of dob_params.yaml
    controller_params: [base, certified]
    duration: 8.0
    reference: {'*': {type: hold, offset: 0.0}}
    disturbance: {side: motor, terms: [{joint: '*', type: step, amplitude: 1.0, t0: 3.0}]}
    metrics: [{type: max_deviation}]
    compare: {group: fig11_motor_certified, filter: optimal}
