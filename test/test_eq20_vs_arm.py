"""Eq. (20) of the designer (dob_common.plant.joint) against the simulator's arm, eq. (19).

The single-joint two-mass transfer function has one home, ``flexible_joint_tf``; these checks
(moved from the simulator's package with its old copy ``model.two_mass_tf``) hold it against
the locked-joint linearisation of the full nonlinear arm the simulator steps.
"""

from dataclasses import replace
import math

from dob_common.plant.joint import flexible_joint_tf
import numpy as np
import pytest

from dob_common.plant import model
from flexible_arm_sim.params import load_arm_params


@pytest.fixture(scope='module')
def arm():
    return load_arm_params()


def joint_tf(arm, joint, J):
    """``(num, den)`` of eq. (20) for ``joint`` of ``arm`` with link inertia ``J``."""
    jp = arm.joints[joint]
    return flexible_joint_tf(jp.K_f, jp.B, jp.B_M, jp.J_M, J)


def poles(tf):
    return np.roots(tf[1])


def locked_joint_poles(arm, q0, joint, eps=1e-6):
    """Linearise (19) with the other joint locked (q_other = q0, qd_other = 0).

    Locking removes the other joint's freedom, so joint `joint` sees the link inertia
    J_ii(q0) and its own shaft and rotor: exactly the single-joint model behind eq. (20),
    plus the gravity stiffness dG_i/dq_i when g > 0. Built from model.inertia/coriolis/gravity.
    """
    tau0, x0 = model.equilibrium_for_posture(arm, q0)
    i = joint
    jp = arm.joints[i]

    def f(z):
        q = np.array(q0, dtype=float)
        qd = np.zeros(2)
        q[i], qd[i] = z[0], z[1]
        shaft = jp.K_f * (z[2] - z[0])
        qdd = (shaft - jp.B * z[1] - model.coriolis(arm, q, qd)[i] - model.gravity(arm, q)[i]
               ) / model.inertia(arm, q)[i, i]
        return np.array([z[1], qdd, z[3], (tau0[i] - shaft - jp.B_M * z[3]) / jp.J_M])

    z0 = np.array([x0[i], 0.0, x0[4 + i], 0.0])
    A = np.column_stack([(f(z0 + dz) - f(z0 - dz)) / (2 * eps) for dz in np.eye(4) * eps])
    return np.linalg.eigvals(A)


def match_poles(p, ref):
    p, ref = list(p), list(ref)
    worst = 0.0
    for r in ref:
        k = int(np.argmin([abs(x - r) for x in p]))
        worst = max(worst, abs(p[k] - r) / max(abs(r), 1.0))
        p.pop(k)
    return worst


@pytest.mark.parametrize('joint', [0, 1])
@pytest.mark.parametrize('payload', [0.0, 10.0])
def test_eq20_poles_match_locked_joint_linearisation(arm, joint, payload):
    q0 = [0.0, math.pi / 2]
    a = replace(model.with_payload(arm, payload), g=0.0)
    J = model.inertia(a, q0)[joint, joint]
    tf = joint_tf(a, joint, J)
    # eq. (20) has a free integrator (pole 0) and the 4 poles of the two-mass system
    assert match_poles(locked_joint_poles(a, q0, joint), poles(tf)) < 1e-6
    # with gravity only the rigid-body poles move; the shaft mode stays within 1 %
    ag = model.with_payload(arm, payload)
    shaft = [p for p in poles(tf) if abs(p.imag) > 1.0]
    locked = [p for p in locked_joint_poles(ag, q0, joint) if abs(p.imag) > 1.0]
    assert len(shaft) == 2 and len(locked) == 2
    assert match_poles(locked, shaft) < 0.01


def test_eq20_denominator_and_low_frequency_limit():
    # q/tau_M = K_f / ((J s^2 + B s + K_f)(J_M s^2 + B_M s + K_f) - K_f^2), from (19).
    J, J_M, B, B_M, K_f = 22.5, 100.0, 40.0, 40.0, 12000.0
    num, den = flexible_joint_tf(K_f, B, B_M, J_M, J)

    def tf(s):
        return np.polyval(num, s) / np.polyval(den, s)

    for w in (0.01, 1.0, 25.0, 300.0):
        s = 1j * w
        ref = K_f / ((J * s ** 2 + B * s + K_f) * (J_M * s ** 2 + B_M * s + K_f) - K_f ** 2)
        assert complex(tf(s)) == pytest.approx(ref, rel=1e-9)
    s = 1e-3j
    rigid = 1.0 / ((J + J_M) * s ** 2 + (B + B_M) * s)   # nominal model (18), B_n = B + B_M
    assert complex(tf(s)) == pytest.approx(rigid, rel=1e-4)
    assert den[1] == pytest.approx(J_M * B + J * B_M)   # typo 4: not J_M B_n + J B_M
