# Q-filter design spec: the paper case of Yun & Su, IEEE TCST 2014, Sec. IV.
# Plant: eq. (20) with Table C-I; PD: Table B-I; weights: eqs. (21)-(24).
# Used by: ros2 run dob_tools design_qfilter <this file> --out-dir <dir>
# Every paper number here is the one of dob_common/paper.py (test/test_paper_constants.py).
source: 'Yun & Su, IEEE TCST 22(2) 2014, Sec. IV, Tables B-I and C-I, eqs. (20)-(26)'
design:
  grid: {lo: 1.0e-2, hi: 1000.0, points: 3000}   # [rad/s], log-spaced (+ family resonances)
  margin: 0.02                                  # margin of the nearest passing designs
joints:
  joint1:
    nominal: {J_n: 200.0, B_n: 80.0}            # B_n = B + B_M: low-frequency limit of (20)
    plant:
      J: [50.0, 150.0]    # 100.02 + 50 cos(q2) [kg m^2], rounded (test/test_paper_constants.py)
      K_f: 12000.0
      B: 40.0
      B_M: 40.0
      J_M: 100.0
      payload: {mass: [0.0, 20.0], arm_sq: [0.0, 4.0]}   # m_p (l1^2 + l2^2 + 2 l1 l2 cos q2)
    # PD of Table B-I; D and observer on the motor velocity as dob_controller deploys them
    # (dob_common.dob.CHOSEN_*; 'link' gives the paper's non-collocated loop, unstable here)
    controller: {kp: 1200.0, kd: 1000.0, pd_velocity: motor, dob_velocity: motor}
    structure: {n: 3, k: 1, q: 2}
    weights:
      W_U: {num: [3.5, 175.0, 2100.0, 0.0], den: [1.0, 50.4, 6020.0, 2400.0]}   # (21)
      W_Q: {num: [1.0, 3.0], den: [8.2]}                                      # (23)
      W_C: {lambda: 1.0e-3}                                                   # (24)
    binomial_cutoff: max
    reference_filters:
      paper_eq25: {num: [8.2, 28.8476, 48.2734], den: [1.0, 8.2, 28.8476, 48.2734]}
  joint2:
    nominal: {J_n: 130.0, B_n: 80.0}
    plant:
      J: 22.5
      K_f: 12000.0
      B: 40.0
      B_M: 40.0
      J_M: 100.0
      payload: {mass: [0.0, 20.0], arm_sq: 1.0}          # m_p l2^2
    controller: {kp: 1800.0, kd: 900.0, pd_velocity: motor, dob_velocity: motor}
    structure: {n: 3, k: 1, q: 2}
    weights:
      W_U: {num: [2.0, 120.0, 1200.0, 0.0], den: [1.0, 30.4, 6012.0, 2400.0]}   # (22)
      W_Q: {num: [1.0, 2.2], den: [6.2]}                                      # (23)
      W_C: {lambda: 1.0e-3}
    binomial_cutoff: max
    reference_filters:
      paper_eq26: {num: [6.2, 16.6408, 21.2412], den: [1.0, 6.2, 16.6408, 21.2412]}
