# Workspace of the paper's arm (flexible_arm_sim/config/paper_arm.yaml) for `certify --model`:
# the grid is the product of the lists (18 conditions). Link angles [rad] (q1 from the
# horizontal, q2 relative), tip payload [kg]. q1 = 0 and q2 over [0, pi] cover the link
# inertia J11 = 100.02 + 50 cos q2 + m_p (2 + 2 cos q2) from 0 to 20 kg (the range the
# identification runs at: config/experiments/identification.yaml); q2 = pi/6 is where the
# deployed loop's margin is smallest at 20 kg (the id_fine_* runs). q1 is held at 0 (link 1
# horizontal): raising link 1 adds negative gravity stiffness, with 20 kg at q2 = 0 the paper's
# binomial pair keeps alpha = 0.04 at q1 = 0.5 and is unstable from q1 = 0.65 - certify such a
# posture with a workspace of its own.
description: paper arm, q1 = 0, q2 in [0, pi], payload 0-20 kg
q1: [0.0]
q2: [0.0, 0.5235987755982988, 0.7853981633974483, 1.5707963267948966, 2.356194490192345,
     3.141592653589793]
payload: [0.0, 10.0, 20.0]
