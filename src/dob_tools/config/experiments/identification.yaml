# Identification runs of the data-driven design on the paper arm, as data: per
# condition (q2 in {0, pi/2, pi} with q1 = 0; payload 0 / 10 / 20 kg) one run per joint, the
# joint excited by an odd-harmonic Schroeder multisine added to its motor torque while PD + DOB
# (the paper's binomial profile: its optimal filters let the 20 kg, q2 = 0 arm oscillate) hold
# the arm; realistic sensing in the simulator (19-bit link, 14-bit x 100 motor encoders,
# 2e-3 rad/s rate noise, one-sample delay; the noise seed 100 c + j + 1 of condition c and
# joint j, as in dob_tools.identify.accuracy). Run by scripts/run_data_driven_design.sh, read
# by identify_joints (each run's sidecar says its payload, posture and excited joint). Four
# periods of 12.566 s (lines at 0.5, 1.5, ... rad/s): the first is cut as the transient, three
# are averaged.
# The runs id_fine_*: where the margin of the deployed loop is worst (q2 = pi/6, at every
# payload), with lines 0.25 rad/s apart (the odd harmonics of 2 pi/50.266 s) that resolve the
# 2-8 rad/s band the margin is decided in; four periods of 50.266 s. Their line grid differs
# from that of the id_c* runs: identify_joints takes them in a call of their own.
# Format: dob_tools/experiments/schema.py (dob_experiments/1; the sweep form:
# dob_tools/experiments/sweep.py).
format: dob_experiments/1
description: identification runs - 9 conditions x 2 excited joints, and 3 conditions at
  q2 = pi/6 with 0.25 rad/s lines, realistic sensing
parameter_files:
  base: package://dob_controller/config/paper_dob.yaml
defaults:
  rate_hz: 1000.0
  timing: lockstep
  profile: binomial
  controller_params: [base]
  duration: 50.3
runs:
  - sweep:
      payload: [0.0, 10.0, 20.0]
      q2: [0.0, 1.5707963267948966, 3.141592653589793]
      excite: [joint1, joint2]
    name: id_c${3 * payload_index + q2_index}_${excite}
    figure: null
    description: identification, payload ${payload:g} kg, q2 = ${q2:.6f} rad, ${excite} excited
    reference: {joint1: {type: hold, offset: 0.0}, joint2: {type: hold, offset: '${q2}'}}
    excitation: &multisine
      ${excite}.excitation.type: multisine
      ${excite}.excitation.amplitude: 100.0
      ${excite}.excitation.band_lo: 0.5
      ${excite}.excitation.band_hi: 150.0
      ${excite}.excitation.period: 12.566
      ${excite}.excitation.phases: schroeder
      ${excite}.excitation.seed: 0.0
      ${excite}.excitation.harmonics: odd
      ${excite}.excitation.start_time: 0.0
      ${excite}.excitation.duration: 100000.0
    simulator: &simulator
      payload: ${payload}
      initial_positions: [0.0, '${q2}']
      sensing.link_resolution: 1.1984224905356572e-05
      sensing.motor_resolution: 3.8349519697141037e-06
      sensing.velocity_noise_std: 0.002
      sensing.delay_samples: 1
      sensing.seed: ${100 * (3 * payload_index + q2_index) + excite_index + 1}
  - sweep:
      payload: [0.0, 10.0, 20.0]
      q2: [0.5235987755982988]
      excite: [joint1, joint2]
    name: id_fine_m${payload_index}_q${q2_index}_${excite}
    figure: null
    description: identification, 0.25 rad/s lines, payload ${payload:g} kg, q2 = ${q2:.6f} rad,
      ${excite} excited
    duration: 201.1
    reference: {joint1: {type: hold, offset: 0.0}, joint2: {type: hold, offset: '${q2}'}}
    excitation:
      <<: *multisine
      ${excite}.excitation.period: 50.266
    simulator:
      <<: *simulator
      sensing.seed: ${1000 + 100 * (10 * payload_index + q2_index) + excite_index + 1}
