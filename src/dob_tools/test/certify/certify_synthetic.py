"""Synthetic identification folders of the linearised paper arm (shared by the certify tests).

The open-loop matrices are :func:`dob_tools.identify.truth.open_loop_truth` (the
ZOH-discretised Jacobian of eq. (19), one-sample sensing delay) on the given lines, written as
``identify_joints`` writes them; the runs' controller is the paper's binomial pair. The
"fitted" models are the linearisation's parameters read off the Jacobian, off by a stated
error (the misfit a bound between the lines must allow for).
"""

import json

from dob_common import paper
from flexible_arm_sim.params import load_arm_params
import numpy as np

from dob_tools.identify.plants import ArmPlant
from dob_tools.identify.truth import jacobian, open_loop_truth

ARM = load_arm_params()
DT = 1e-3
BIN = [paper.binomial_filter(3, 1, 2, paper.BINOMIAL_CUTOFF[j]) for j in paper.JOINTS]
OPT = [paper.Q_OPT[j] for j in paper.JOINTS]
RUNS = {'kp': [1200.0, 1800.0], 'kd': [1000.0, 900.0], 'j_n': [200.0, 130.0],
        'b_n': [80.0, 80.0], 'filters': [[list(n), list(d)] for n, d in BIN],
        'dob_enabled': True}


#: Lines dense enough to decide the optimal pair's turns on their own at 20 kg.
DENSE = np.unique(np.r_[np.arange(0.001, 1.0, 0.002), np.arange(1.0, 150.0, 0.05),
                        np.arange(4.0, 4.6, 0.002)])


def fit_from_truth(payload, q0, error=0.01):
    """Return a fit record (``fit_arm_model`` keys) of the linearisation, J_M and K_f off.

    ``J`` and ``K_g`` are read off the Jacobian of eq. (19) (``qdd`` rows: ``-J^-1 (K_f +
    K_g)``, ``J^-1 K_f``); the motor inertias are taken ``1 + error`` and the shaft
    stiffnesses ``1 - error`` times the arm's.
    """
    A = jacobian(ArmPlant(ARM, payload), q0)[0]
    n = len(ARM.joints)
    K = np.diag([j.K_f for j in ARM.joints])
    J = np.linalg.inv(A[n:2 * n, 2 * n:3 * n] @ np.linalg.inv(K))
    J = 0.5 * (J + J.T)
    Kg = -J @ A[n:2 * n, :n] - K
    return {'J': J.tolist(), 'K_g': (0.5 * (Kg + Kg.T)).tolist(),
            'J_M': [j.J_M * (1 + error) for j in ARM.joints], 'B_M': [j.B_M for j in ARM.joints],
            'B': [j.B for j in ARM.joints], 'K_f': [j.K_f * (1 - error) for j in ARM.joints],
            'delay': 1.5 * DT}


def write_folder(folder, conditions, lines, error=0.01, controller=None):
    """Write an identification folder of ``conditions`` on ``lines`` (``error``: no fits)."""
    folder.mkdir(parents=True, exist_ok=True)
    arrays = {}
    for c, (payload, q0) in enumerate(conditions):
        pv, pq = open_loop_truth(ArmPlant(ARM, payload), q0, lines, DT, 1)
        arrays.update({f'c{c}_mimo_w': lines, f'c{c}_mimo_motor_velocity': pv,
                       f'c{c}_mimo_link_angle': pq, f'c{c}_posture': np.array(q0)})
    np.savez_compressed(folder / 'frfs.npz', **arrays)
    record = {'dt': DT, 'payloads': [p for p, _ in conditions],
              'conditions': [[f'c{c}_j1', f'c{c}_j2'] for c in range(len(conditions))],
              'joints': [{'name': j} for j in paper.JOINTS],
              'controller': controller or RUNS}
    if error is not None:
        record['fits'] = [fit_from_truth(p, q0, error) for p, q0 in conditions]
    (folder / 'identification.json').write_text(json.dumps(record), encoding='utf-8')
    return folder
