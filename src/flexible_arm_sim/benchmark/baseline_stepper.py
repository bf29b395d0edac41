# flexible_arm_sim/benchmark/baseline_stepper.py - the stepper before the arm interface
"""Frozen copy of ``integrators.ArmStepper`` at commit bc95649, benchmark only.

``bench_dynamics.py`` times it side by side with today's stepper, in one run, so the claim
"the fast path is as fast as before" is measured, not remembered. Only the import of the
constants changed (``coefficients`` moved from ``model`` to ``arms``; same formula). Not used
by the simulator; delete it with the comparison once nobody needs the figure.
"""

import math

from dob_common.plant.arms import coefficients
import numpy as np

__all__ = ['BaselineArmStepper']

DEFAULT_SUBSTEPS = 2


class BaselineArmStepper:
    """Fast RK4 stepper for the two-link flexible arm of eq. (19), scalar arithmetic.

    The 2x2 ``J(q)`` solve is a closed-form inverse; no arrays are created inside the
    substeps, only the returned state.

    Parameters
    ----------
    arm : ArmParams
        Two-link arm (constants are copied at construction; build a new stepper to
        change them, e.g. a payload).
    substeps : int >= 1
        RK4 steps per call of :meth:`step`.

    Examples
    --------
    >>> from flexible_arm_sim.params import load_arm_params
    >>> s = BaselineArmStepper(load_arm_params())
    >>> s.step([0.0] * 8, [0.0, 0.0], 1e-3).shape
    (8,)

    """

    def __init__(self, arm, substeps=DEFAULT_SUBSTEPS):
        if int(substeps) < 1:
            raise ValueError(f'substeps must be >= 1, got {substeps}')
        self.arm = arm
        self.substeps = int(substeps)
        c = coefficients(arm)
        j1, j2 = arm.joints
        self._c = (c.a, c.b, c.d, c.g1, c.g2, j1.K_f, j2.K_f, j1.B, j2.B,
                   j1.B_M, j2.B_M, 1.0 / j1.J_M, 1.0 / j2.J_M)

    def step(self, x, tau_M, dt, tau_link=None, tau_motor=None):
        """Advance the state by one control period with inputs held.

        Parameters
        ----------
        x : array_like, shape (8,)
            ``[q1, q2, qd1, qd2, qM1, qM2, qdM1, qdM2]`` [rad, rad/s].
        tau_M : array_like, shape (2,)
            Motor torques [N m].
        dt : float > 0
            Control period [s].
        tau_link, tau_motor : array_like, shape (2,), optional
            External torques at the link and the motor side [N m].

        Returns
        -------
        ndarray, shape (8,)
            State after ``dt``.

        """
        a, b, d, g1, g2, K1, K2, B1, B2, BM1, BM2, iJM1, iJM2 = self._c
        cos, sin = math.cos, math.sin
        q1, q2, w1, w2, m1, m2, v1, v2 = (float(v) for v in x)
        u1, u2 = float(tau_M[0]), float(tau_M[1])
        e1 = e2 = 0.0
        if tau_link is not None:
            e1, e2 = float(tau_link[0]), float(tau_link[1])
        if tau_motor is not None:
            u1 += float(tau_motor[0])
            u2 += float(tau_motor[1])

        def f(q1, q2, w1, w2, m1, m2, v1, v2):
            c2, s2 = cos(q2), sin(q2)
            c12 = cos(q1 + q2)
            h = b * s2
            s1 = K1 * (m1 - q1)
            s2_ = K2 * (m2 - q2)
            r1 = s1 + e1 - B1 * w1 + h * (2.0 * w1 * w2 + w2 * w2) - g1 * cos(q1) - g2 * c12
            r2 = s2_ + e2 - B2 * w2 - h * w1 * w1 - g2 * c12
            j11 = a + 2.0 * b * c2
            j12 = d + b * c2
            idet = 1.0 / (j11 * d - j12 * j12)
            return ((d * r1 - j12 * r2) * idet, (j11 * r2 - j12 * r1) * idet,
                    (u1 - s1 - BM1 * v1) * iJM1, (u2 - s2_ - BM2 * v2) * iJM2)

        h = dt / self.substeps
        hh = 0.5 * h
        h6 = h / 6.0
        for _ in range(self.substeps):
            a1, a2, a3, a4 = f(q1, q2, w1, w2, m1, m2, v1, v2)
            # stage 2: velocities of stage 1 are (w, v), accelerations a*
            p1, p2, p3, p4 = w1 + hh * a1, w2 + hh * a2, v1 + hh * a3, v2 + hh * a4
            b1, b2, b3, b4 = f(q1 + hh * w1, q2 + hh * w2, p1, p2,
                               m1 + hh * v1, m2 + hh * v2, p3, p4)
            r1, r2, r3, r4 = w1 + hh * b1, w2 + hh * b2, v1 + hh * b3, v2 + hh * b4
            c1, c2, c3, c4 = f(q1 + hh * p1, q2 + hh * p2, r1, r2,
                               m1 + hh * p3, m2 + hh * p4, r3, r4)
            t1, t2, t3, t4 = w1 + h * c1, w2 + h * c2, v1 + h * c3, v2 + h * c4
            d1, d2, d3, d4 = f(q1 + h * r1, q2 + h * r2, t1, t2,
                               m1 + h * r3, m2 + h * r4, t3, t4)
            q1 += h6 * (w1 + 2.0 * (p1 + r1) + t1)
            q2 += h6 * (w2 + 2.0 * (p2 + r2) + t2)
            m1 += h6 * (v1 + 2.0 * (p3 + r3) + t3)
            m2 += h6 * (v2 + 2.0 * (p4 + r4) + t4)
            w1 += h6 * (a1 + 2.0 * (b1 + c1) + d1)
            w2 += h6 * (a2 + 2.0 * (b2 + c2) + d2)
            v1 += h6 * (a3 + 2.0 * (b3 + c3) + d3)
            v2 += h6 * (a4 + 2.0 * (b4 + c4) + d4)
        return np.array((q1, q2, w1, w2, m1, m2, v1, v2))
