# Raised link 1 with the full 20 kg payload, for `certify --model` (21 conditions): the domain
# the paper workspace (q1 = 0) leaves out. Raising link 1 adds negative gravity stiffness at
# joint 1: at the paper's gains the paper's binomial pair keeps alpha >= 0.15 only up to
# q1 = 0.1 rad (q2 = 0 and pi/4) and is unstable from q1 = 0.75 (q2 = 0); the shaped pair of
# `python -m dob_tools.certify.search --levels 1 --scales 3` (J_n x 3) passes all of it.
description: paper arm, 20 kg, link 1 raised q1 in [0, pi/2], q2 in [0, pi/2]
q1: [0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5707963267948966]
q2: [0.0, 0.7853981633974483, 1.5707963267948966]
payload: [20.0]
