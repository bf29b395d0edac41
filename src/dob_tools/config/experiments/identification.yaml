# Identification runs of the data-driven design on the paper arm, as data: per
# condition (q2 in {0, pi/2, pi} with q1 = 0; payload 0 / 10 / 20 kg) one run per joint, the
# joint excited by an odd-harmonic Schroeder multisine added to its motor torque while PD + DOB
# (the paper's binomial profile: its optimal filters let the 20 kg, q2 = 0 arm oscillate) hold
# the arm; realistic sensing in the simulator (19-bit link, 14-bit x 100 motor encoders,
# 2e-3 rad/s rate noise, one-sample delay). Run by scripts/run_data_driven_design.sh, read by
# identify_joints (the bags in this order: consecutive runs exciting each joint once form one
# condition). Four periods of 12.566 s (lines at 0.5, 1.5, ... rad/s): the first is cut as the
# transient, three are averaged. Format: dob_tools/experiments/schema.py (dob_experiments/1).
format: dob_experiments/1
description: identification runs - 9 conditions x 2 excited joints, realistic sensing
parameter_files:
  base: package://dob_controller/config/paper_dob.yaml
defaults:
  rate_hz: 1000.0
  timing: lockstep
  profile: binomial
  controller_params: [base]
  duration: 50.3
runs:
  - name: id_c0_joint1
    figure: null
    description: identification, payload 0 kg, q2 = 0.000000 rad, joint1 excited
    reference: {joint1: {type: hold, offset: 0.0}, joint2: {type: hold, offset: 0.0}}
    excitation: {joint1.excitation.type: multisine, joint1.excitation.amplitude: 100.0, joint1.excitation.band_lo: 0.5, joint1.excitation.band_hi: 150.0, joint1.excitation.period: 12.566, joint1.excitation.phases: schroeder, joint1.excitation.seed: 0.0, joint1.excitation.harmonics: odd, joint1.excitation.start_time: 0.0, joint1.excitation.duration: 100000.0}
    simulator: {payload: 0.0, initial_positions: [0.0, 0.0], sensing.link_resolution: 1.1984224905356572e-05, sensing.motor_resolution: 3.8349519697141037e-06, sensing.velocity_noise_std: 0.002, sensing.delay_samples: 1, sensing.seed: 1}
  - name: id_c0_joint2
    figure: null
    description: identification, payload 0 kg, q2 = 0.000000 rad, joint2 excited
    reference: {joint1: {type: hold, offset: 0.0}, joint2: {type: hold, offset: 0.0}}
    excitation: {joint2.excitation.type: multisine, joint2.excitation.amplitude: 100.0, joint2.excitation.band_lo: 0.5, joint2.excitation.band_hi: 150.0, joint2.excitation.period: 12.566, joint2.excitation.phases: schroeder, joint2.excitation.seed: 0.0, joint2.excitation.harmonics: odd, joint2.excitation.start_time: 0.0, joint2.excitation.duration: 100000.0}
    simulator: {payload: 0.0, initial_positions: [0.0, 0.0], sensing.link_resolution: 1.1984224905356572e-05, sensing.motor_resolution: 3.8349519697141037e-06, sensing.velocity_noise_std: 0.002, sensing.delay_samples: 1, sensing.seed: 2}
  - name: id_c1_joint1
    figure: null
    description: identification, payload 0 kg, q2 = 1.570796 rad, joint1 excited
    reference: {joint1: {type: hold, offset: 0.0}, joint2: {type: hold, offset: 1.5707963267948966}}
    excitation: {joint1.excitation.type: multisine, joint1.excitation.amplitude: 100.0, joint1.excitation.band_lo: 0.5, joint1.excitation.band_hi: 150.0, joint1.excitation.period: 12.566, joint1.excitation.phases: schroeder, joint1.excitation.seed: 0.0, joint1.excitation.harmonics: odd, joint1.excitation.start_time: 0.0, joint1.excitation.duration: 100000.0}
    simulator: {payload: 0.0, initial_positions: [0.0, 1.5707963267948966], sensing.link_resolution: 1.1984224905356572e-05, sensing.motor_resolution: 3.8349519697141037e-06, sensing.velocity_noise_std: 0.002, sensing.delay_samples: 1, sensing.seed: 101}
  - name: id_c1_joint2
    figure: null
    description: identification, payload 0 kg, q2 = 1.570796 rad, joint2 excited
    reference: {joint1: {type: hold, offset: 0.0}, joint2: {type: hold, offset: 1.5707963267948966}}
    excitation: {joint2.excitation.type: multisine, joint2.excitation.amplitude: 100.0, joint2.excitation.band_lo: 0.5, joint2.excitation.band_hi: 150.0, joint2.excitation.period: 12.566, joint2.excitation.phases: schroeder, joint2.excitation.seed: 0.0, joint2.excitation.harmonics: odd, joint2.excitation.start_time: 0.0, joint2.excitation.duration: 100000.0}
    simulator: {payload: 0.0, initial_positions: [0.0, 1.5707963267948966], sensing.link_resolution: 1.1984224905356572e-05, sensing.motor_resolution: 3.8349519697141037e-06, sensing.velocity_noise_std: 0.002, sensing.delay_samples: 1, sensing.seed: 102}
  - name: id_c2_joint1
    figure: null
    description: identification, payload 0 kg, q2 = 3.141593 rad, joint1 excited
    reference: {joint1: {type: hold, offset: 0.0}, joint2: {type: hold, offset: 3.141592653589793}}
    excitation: {joint1.excitation.type: multisine, joint1.excitation.amplitude: 100.0, joint1.excitation.band_lo: 0.5, joint1.excitation.band_hi: 150.0, joint1.excitation.period: 12.566, joint1.excitation.phases: schroeder, joint1.excitation.seed: 0.0, joint1.excitation.harmonics: odd, joint1.excitation.start_time: 0.0, joint1.excitation.duration: 100000.0}
    simulator: {payload: 0.0, initial_positions: [0.0, 3.141592653589793], sensing.link_resolution: 1.1984224905356572e-05, sensing.motor_resolution: 3.8349519697141037e-06, sensing.velocity_noise_std: 0.002, sensing.delay_samples: 1, sensing.seed: 201}
  - name: id_c2_joint2
    figure: null
    description: identification, payload 0 kg, q2 = 3.141593 rad, joint2 excited
    reference: {joint1: {type: hold, offset: 0.0}, joint2: {type: hold, offset: 3.141592653589793}}
    excitation: {joint2.excitation.type: multisine, joint2.excitation.amplitude: 100.0, joint2.excitation.band_lo: 0.5, joint2.excitation.band_hi: 150.0, joint2.excitation.period: 12.566, joint2.excitation.phases: schroeder, joint2.excitation.seed: 0.0, joint2.excitation.harmonics: odd, joint2.excitation.start_time: 0.0, joint2.excitation.duration: 100000.0}
    simulator: {payload: 0.0, initial_positions: [0.0, 3.141592653589793], sensing.link_resolution: 1.1984224905356572e-05, sensing.motor_resolution: 3.8349519697141037e-06, sensing.velocity_noise_std: 0.002, sensing.delay_samples: 1, sensing.seed: 202}
  - name: id_c3_joint1
    figure: null
    description: identification, payload 10 kg, q2 = 0.000000 rad, joint1 excited
    reference: {joint1: {type: hold, offset: 0.0}, joint2: {type: hold, offset: 0.0}}
    excitation: {joint1.excitation.type: multisine, joint1.excitation.amplitude: 100.0, joint1.excitation.band_lo: 0.5, joint1.excitation.band_hi: 150.0, joint1.excitation.period: 12.566, joint1.excitation.phases: schroeder, joint1.excitation.seed: 0.0, joint1.excitation.harmonics: odd, joint1.excitation.start_time: 0.0, joint1.excitation.duration: 100000.0}
    simulator: {payload: 10.0, initial_positions: [0.0, 0.0], sensing.link_resolution: 1.1984224905356572e-05, sensing.motor_resolution: 3.8349519697141037e-06, sensing.velocity_noise_std: 0.002, sensing.delay_samples: 1, sensing.seed: 301}
  - name: id_c3_joint2
    figure: null
    description: identification, payload 10 kg, q2 = 0.000000 rad, joint2 excited
    reference: {joint1: {type: hold, offset: 0.0}, joint2: {type: hold, offset: 0.0}}
    excitation: {joint2.excitation.type: multisine, joint2.excitation.amplitude: 100.0, joint2.excitation.band_lo: 0.5, joint2.excitation.band_hi: 150.0, joint2.excitation.period: 12.566, joint2.excitation.phases: schroeder, joint2.excitation.seed: 0.0, joint2.excitation.harmonics: odd, joint2.excitation.start_time: 0.0, joint2.excitation.duration: 100000.0}
    simulator: {payload: 10.0, initial_positions: [0.0, 0.0], sensing.link_resolution: 1.1984224905356572e-05, sensing.motor_resolution: 3.8349519697141037e-06, sensing.velocity_noise_std: 0.002, sensing.delay_samples: 1, sensing.seed: 302}
  - name: id_c4_joint1
    figure: null
    description: identification, payload 10 kg, q2 = 1.570796 rad, joint1 excited
    reference: {joint1: {type: hold, offset: 0.0}, joint2: {type: hold, offset: 1.5707963267948966}}
    excitation: {joint1.excitation.type: multisine, joint1.excitation.amplitude: 100.0, joint1.excitation.band_lo: 0.5, joint1.excitation.band_hi: 150.0, joint1.excitation.period: 12.566, joint1.excitation.phases: schroeder, joint1.excitation.seed: 0.0, joint1.excitation.harmonics: odd, joint1.excitation.start_time: 0.0, joint1.excitation.duration: 100000.0}
    simulator: {payload: 10.0, initial_positions: [0.0, 1.5707963267948966], sensing.link_resolution: 1.1984224905356572e-05, sensing.motor_resolution: 3.8349519697141037e-06, sensing.velocity_noise_std: 0.002, sensing.delay_samples: 1, sensing.seed: 401}
  - name: id_c4_joint2
    figure: null
    description: identification, payload 10 kg, q2 = 1.570796 rad, joint2 excited
    reference: {joint1: {type: hold, offset: 0.0}, joint2: {type: hold, offset: 1.5707963267948966}}
    excitation: {joint2.excitation.type: multisine, joint2.excitation.amplitude: 100.0, joint2.excitation.band_lo: 0.5, joint2.excitation.band_hi: 150.0, joint2.excitation.period: 12.566, joint2.excitation.phases: schroeder, joint2.excitation.seed: 0.0, joint2.excitation.harmonics: odd, joint2.excitation.start_time: 0.0, joint2.excitation.duration: 100000.0}
    simulator: {payload: 10.0, initial_positions: [0.0, 1.5707963267948966], sensing.link_resolution: 1.1984224905356572e-05, sensing.motor_resolution: 3.8349519697141037e-06, sensing.velocity_noise_std: 0.002, sensing.delay_samples: 1, sensing.seed: 402}
  - name: id_c5_joint1
    figure: null
    description: identification, payload 10 kg, q2 = 3.141593 rad, joint1 excited
    reference: {joint1: {type: hold, offset: 0.0}, joint2: {type: hold, offset: 3.141592653589793}}
    excitation: {joint1.excitation.type: multisine, joint1.excitation.amplitude: 100.0, joint1.excitation.band_lo: 0.5, joint1.excitation.band_hi: 150.0, joint1.excitation.period: 12.566, joint1.excitation.phases: schroeder, joint1.excitation.seed: 0.0, joint1.excitation.harmonics: odd, joint1.excitation.start_time: 0.0, joint1.excitation.duration: 100000.0}
    simulator: {payload: 10.0, initial_positions: [0.0, 3.141592653589793], sensing.link_resolution: 1.1984224905356572e-05, sensing.motor_resolution: 3.8349519697141037e-06, sensing.velocity_noise_std: 0.002, sensing.delay_samples: 1, sensing.seed: 501}
  - name: id_c5_joint2
    figure: null
    description: identification, payload 10 kg, q2 = 3.141593 rad, joint2 excited
    reference: {joint1: {type: hold, offset: 0.0}, joint2: {type: hold, offset: 3.141592653589793}}
    excitation: {joint2.excitation.type: multisine, joint2.excitation.amplitude: 100.0, joint2.excitation.band_lo: 0.5, joint2.excitation.band_hi: 150.0, joint2.excitation.period: 12.566, joint2.excitation.phases: schroeder, joint2.excitation.seed: 0.0, joint2.excitation.harmonics: odd, joint2.excitation.start_time: 0.0, joint2.excitation.duration: 100000.0}
    simulator: {payload: 10.0, initial_positions: [0.0, 3.141592653589793], sensing.link_resolution: 1.1984224905356572e-05, sensing.motor_resolution: 3.8349519697141037e-06, sensing.velocity_noise_std: 0.002, sensing.delay_samples: 1, sensing.seed: 502}
  - name: id_c6_joint1
    figure: null
    description: identification, payload 20 kg, q2 = 0.000000 rad, joint1 excited
    reference: {joint1: {type: hold, offset: 0.0}, joint2: {type: hold, offset: 0.0}}
    excitation: {joint1.excitation.type: multisine, joint1.excitation.amplitude: 100.0, joint1.excitation.band_lo: 0.5, joint1.excitation.band_hi: 150.0, joint1.excitation.period: 12.566, joint1.excitation.phases: schroeder, joint1.excitation.seed: 0.0, joint1.excitation.harmonics: odd, joint1.excitation.start_time: 0.0, joint1.excitation.duration: 100000.0}
    simulator: {payload: 20.0, initial_positions: [0.0, 0.0], sensing.link_resolution: 1.1984224905356572e-05, sensing.motor_resolution: 3.8349519697141037e-06, sensing.velocity_noise_std: 0.002, sensing.delay_samples: 1, sensing.seed: 601}
  - name: id_c6_joint2
    figure: null
    description: identification, payload 20 kg, q2 = 0.000000 rad, joint2 excited
    reference: {joint1: {type: hold, offset: 0.0}, joint2: {type: hold, offset: 0.0}}
    excitation: {joint2.excitation.type: multisine, joint2.excitation.amplitude: 100.0, joint2.excitation.band_lo: 0.5, joint2.excitation.band_hi: 150.0, joint2.excitation.period: 12.566, joint2.excitation.phases: schroeder, joint2.excitation.seed: 0.0, joint2.excitation.harmonics: odd, joint2.excitation.start_time: 0.0, joint2.excitation.duration: 100000.0}
    simulator: {payload: 20.0, initial_positions: [0.0, 0.0], sensing.link_resolution: 1.1984224905356572e-05, sensing.motor_resolution: 3.8349519697141037e-06, sensing.velocity_noise_std: 0.002, sensing.delay_samples: 1, sensing.seed: 602}
  - name: id_c7_joint1
    figure: null
    description: identification, payload 20 kg, q2 = 1.570796 rad, joint1 excited
    reference: {joint1: {type: hold, offset: 0.0}, joint2: {type: hold, offset: 1.5707963267948966}}
    excitation: {joint1.excitation.type: multisine, joint1.excitation.amplitude: 100.0, joint1.excitation.band_lo: 0.5, joint1.excitation.band_hi: 150.0, joint1.excitation.period: 12.566, joint1.excitation.phases: schroeder, joint1.excitation.seed: 0.0, joint1.excitation.harmonics: odd, joint1.excitation.start_time: 0.0, joint1.excitation.duration: 100000.0}
    simulator: {payload: 20.0, initial_positions: [0.0, 1.5707963267948966], sensing.link_resolution: 1.1984224905356572e-05, sensing.motor_resolution: 3.8349519697141037e-06, sensing.velocity_noise_std: 0.002, sensing.delay_samples: 1, sensing.seed: 701}
  - name: id_c7_joint2
    figure: null
    description: identification, payload 20 kg, q2 = 1.570796 rad, joint2 excited
    reference: {joint1: {type: hold, offset: 0.0}, joint2: {type: hold, offset: 1.5707963267948966}}
    excitation: {joint2.excitation.type: multisine, joint2.excitation.amplitude: 100.0, joint2.excitation.band_lo: 0.5, joint2.excitation.band_hi: 150.0, joint2.excitation.period: 12.566, joint2.excitation.phases: schroeder, joint2.excitation.seed: 0.0, joint2.excitation.harmonics: odd, joint2.excitation.start_time: 0.0, joint2.excitation.duration: 100000.0}
    simulator: {payload: 20.0, initial_positions: [0.0, 1.5707963267948966], sensing.link_resolution: 1.1984224905356572e-05, sensing.motor_resolution: 3.8349519697141037e-06, sensing.velocity_noise_std: 0.002, sensing.delay_samples: 1, sensing.seed: 702}
  - name: id_c8_joint1
    figure: null
    description: identification, payload 20 kg, q2 = 3.141593 rad, joint1 excited
    reference: {joint1: {type: hold, offset: 0.0}, joint2: {type: hold, offset: 3.141592653589793}}
    excitation: {joint1.excitation.type: multisine, joint1.excitation.amplitude: 100.0, joint1.excitation.band_lo: 0.5, joint1.excitation.band_hi: 150.0, joint1.excitation.period: 12.566, joint1.excitation.phases: schroeder, joint1.excitation.seed: 0.0, joint1.excitation.harmonics: odd, joint1.excitation.start_time: 0.0, joint1.excitation.duration: 100000.0}
    simulator: {payload: 20.0, initial_positions: [0.0, 3.141592653589793], sensing.link_resolution: 1.1984224905356572e-05, sensing.motor_resolution: 3.8349519697141037e-06, sensing.velocity_noise_std: 0.002, sensing.delay_samples: 1, sensing.seed: 801}
  - name: id_c8_joint2
    figure: null
    description: identification, payload 20 kg, q2 = 3.141593 rad, joint2 excited
    reference: {joint1: {type: hold, offset: 0.0}, joint2: {type: hold, offset: 3.141592653589793}}
    excitation: {joint2.excitation.type: multisine, joint2.excitation.amplitude: 100.0, joint2.excitation.band_lo: 0.5, joint2.excitation.band_hi: 150.0, joint2.excitation.period: 12.566, joint2.excitation.phases: schroeder, joint2.excitation.seed: 0.0, joint2.excitation.harmonics: odd, joint2.excitation.start_time: 0.0, joint2.excitation.duration: 100000.0}
    simulator: {payload: 20.0, initial_positions: [0.0, 3.141592653589793], sensing.link_resolution: 1.1984224905356572e-05, sensing.motor_resolution: 3.8349519697141037e-06, sensing.velocity_noise_std: 0.002, sensing.delay_samples: 1, sensing.seed: 802}
