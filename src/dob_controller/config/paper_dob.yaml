# PD + DOB controller of Yun & Su, IEEE TCST 2014, Sec. IV, for the two-link arm of
# flexible_arm_sim/config/paper_arm.yaml. Names: dob_controller.params.SCHEMA.
# Gains: Table B-I. Nominal model: J_n of Table C-I, B_n = B + B_M (low-frequency limit
# of eq. (20)). Filters: eqs. (25)-(26) (profile optimal) and the binomial filters
# 1 - s^3/(s + wc)^3 with wc = a_2/3 (profile binomial). Reference: Fig. 9.
# Every paper number here is the one of dob_common/paper.py (test/test_paper_constants.py).
/**:
  ros__parameters:
    joints: [joint1, joint2]
    rate_hz: 1000.0
    dob_enabled: true
    active_profile: optimal
    profiles: [optimal, binomial]

    joint1.kp: 1200.0                 # K_P1 [N m/rad], on the link angle
    joint1.kd: 1000.0                 # K_D1 [N m s/rad], on the motor velocity
    joint1.nominal_inertia: 200.0     # J_n1 [kg m^2]
    joint1.nominal_damping: 80.0      # B_1 + B_M1 [N m s/rad]
    joint1.q_num: [8.2, 28.8476, 48.2734]            # Q_opt1, eq. (25)
    joint1.q_den: [1.0, 8.2, 28.8476, 48.2734]
    joint1.torque_limit: 3000.0       # [N m]; gravity + 20 kg payload need ~1420 N m
    joint1.disturbance_limit: 2000.0  # [N m]
    joint1.reference.type: sine
    joint1.reference.amplitude: 1.0   # [rad], Fig. 9
    joint1.reference.frequency: 0.4   # [rad/s], Fig. 9
    joint1.reference.offset: 0.0
    joint1.reference.phase: 0.0
    joint1.reference.step_time: 0.0
    joint1.reference.step_value: 0.0

    joint2.kp: 1800.0                 # K_P2
    joint2.kd: 900.0                  # K_D2
    joint2.nominal_inertia: 130.0     # J_n2
    joint2.nominal_damping: 80.0      # B_2 + B_M2
    joint2.q_num: [6.2, 16.6408, 21.2412]            # Q_opt2, eq. (26)
    joint2.q_den: [1.0, 6.2, 16.6408, 21.2412]
    joint2.torque_limit: 1500.0       # [N m]; gravity + 20 kg payload need ~440 N m
    joint2.disturbance_limit: 1000.0  # [N m]
    joint2.reference.type: sine
    joint2.reference.amplitude: 1.0
    joint2.reference.frequency: 0.4
    joint2.reference.offset: 0.0
    joint2.reference.phase: 0.0
    joint2.reference.step_time: 0.0
    joint2.reference.step_value: 0.0

    profile.optimal.description: 'H-infinity optimal Q-filters of eqs. (25)-(26)'
    profile.optimal.joint1.q_num: [8.2, 28.8476, 48.2734]
    profile.optimal.joint1.q_den: [1.0, 8.2, 28.8476, 48.2734]
    profile.optimal.joint2.q_num: [6.2, 16.6408, 21.2412]
    profile.optimal.joint2.q_den: [1.0, 6.2, 16.6408, 21.2412]

    profile.binomial.description: 'binomial 1 - s^3/(s + wc)^3, wc = 8.2/3 and 6.2/3 rad/s'
    profile.binomial.joint1.q_num: [8.2, 22.413333333333334, 20.421037037037038]
    profile.binomial.joint1.q_den: [1.0, 8.2, 22.413333333333334, 20.421037037037038]
    profile.binomial.joint2.q_num: [6.2, 12.813333333333333, 8.826962962962963]
    profile.binomial.joint2.q_den: [1.0, 6.2, 12.813333333333333, 8.826962962962963]

    # identification excitation added to the motor torque (off for the paper runs)
    joint1.excitation.type: 'none'
    joint1.excitation.amplitude: 0.0     # peak [N m]
    joint1.excitation.band_lo: 1.0       # [rad/s]
    joint1.excitation.band_hi: 100.0     # [rad/s]
    joint1.excitation.duration: 10.0     # [s]
    joint1.excitation.start_time: 0.0    # [s] from the controller's first state
    joint1.excitation.period: 10.0       # multisine period [s]
    joint1.excitation.phases: schroeder
    joint1.excitation.seed: 0.0
    joint1.excitation.harmonics: all
    joint2.excitation.type: 'none'
    joint2.excitation.amplitude: 0.0     # peak [N m]
    joint2.excitation.band_lo: 1.0       # [rad/s]
    joint2.excitation.band_hi: 100.0     # [rad/s]
    joint2.excitation.duration: 10.0     # [s]
    joint2.excitation.start_time: 0.0    # [s] from the controller's first state
    joint2.excitation.period: 10.0       # multisine period [s]
    joint2.excitation.phases: schroeder
    joint2.excitation.seed: 0.0
    joint2.excitation.harmonics: all
