# dob_common/plant/integrators.py - fixed-step RK4 for the flexible-joint arm, eq. (19)
"""Fixed-step fourth-order Runge-Kutta with ``N`` substeps per control period.

The inputs (motor torque, external torques) are held constant over one control period
(zero-order hold, as a digital controller running at the period would apply them).

Notes
-----
Substep choice (``DEFAULT_SUBSTEPS = 2`` at a 1 ms control period, ``h = 0.5 ms``): the
fastest mode of the linearised arm (Table C-I shafts) is 29 rad/s at ``q2 = pi/2`` and 44 rad/s
at ``q2 = 0``, so ``omega h <= 0.022``.
Convergence test of ``test/test_integrators.py`` (motor PD of Table B-I from rest at
``q = [0, pi/2]``, 1 N m link-side step on both joints at t = 0.5 s, 3 s): max ``|dq|`` between
``N`` and ``2N`` substeps is 4.9e-10 rad (N = 1), 3.1e-11 (N = 2), 1.9e-12 (N = 4), the
factor 16 of a fourth-order method. One substep already meets the 1e-7 rad tolerance; two
give a margin of 3000 for stiffer shafts or heavier payloads at ~80x real time.
The package README ("Integrator") has the figures.

References
----------
.. [1] Z. Yun and J. Su, IEEE Trans. Control Syst. Technol., 2014, eq. (19), App. A.

"""

import numpy as np

from dob_common.plant.arms import arm_model

__all__ = ['DEFAULT_SUBSTEPS', 'rk4_step', 'ArmStepper']

DEFAULT_SUBSTEPS = 2


def rk4_step(f, x, dt, substeps=1):
    """Advance ``x' = f(x)`` by ``dt`` with ``substeps`` classical RK4 steps (generic, arrays).

    Parameters
    ----------
    f : callable
        ``f(x) -> dx/dt`` on 1-D arrays.
    x : array_like
        State at the start.
    dt : float > 0
        Interval [s].
    substeps : int >= 1
        Number of RK4 steps of ``dt / substeps``.

    Returns
    -------
    ndarray
        State at the end.

    """
    x = np.array(x, dtype=float)
    h = dt / substeps
    for _ in range(substeps):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


class ArmStepper:
    """RK4 stepper of an arm of eq. (19) with the inputs held over the control period.

    Generic over :class:`dob_common.plant.arms.ArmModel`: an arm that supplies a fused kernel
    (:meth:`~dob_common.plant.arms.ArmModel.rk4_kernel`; the paper's
    :class:`~dob_common.plant.arms.TwoLinkArm`: scalar arithmetic, closed-form 2x2 solve, no
    arrays inside the substeps) is stepped by it, any other by :func:`rk4_step` over
    :meth:`~dob_common.plant.arms.ArmModel.derivative` (numpy, any joint count).

    Parameters
    ----------
    arm : ArmParams or dob_common.plant.arms.ArmModel
        The arm (constants are copied at construction; build a new stepper to change them,
        e.g. a payload).
    substeps : int >= 1
        RK4 steps per call of :meth:`step`.

    Attributes
    ----------
    arm : ArmParams or ArmModel
        As given.
    model : dob_common.plant.arms.ArmModel
        The model stepped.
    n_joints : int
        Joint count ``n``; the state has ``4 n`` entries.

    Examples
    --------
    >>> from dob_common.plant.model import paper_arm
    >>> s = ArmStepper(paper_arm())
    >>> s.step([0.0] * 8, [0.0, 0.0], 1e-3).shape
    (8,)

    """

    def __init__(self, arm, substeps=DEFAULT_SUBSTEPS):
        if int(substeps) < 1:
            raise ValueError(f'substeps must be >= 1, got {substeps}')
        self.arm = arm
        self.model = arm_model(arm)
        self.n_joints = self.model.n_joints
        self.substeps = int(substeps)
        kernel = self.model.rk4_kernel(self.substeps)
        if kernel is not None:
            self.step = kernel      # the fast path: no extra call per step

    def step(self, x, tau_M, dt, tau_link=None, tau_motor=None):
        """Advance the state by one control period with inputs held.

        Parameters
        ----------
        x : array_like, shape (4 n,)
            ``[q, qd, q_M, qd_M]`` [rad, rad/s].
        tau_M : array_like, shape (n,)
            Motor torques [N m].
        dt : float > 0
            Control period [s].
        tau_link, tau_motor : array_like, shape (n,), optional
            External torques at the link and the motor side [N m].

        Returns
        -------
        ndarray, shape (4 n,)
            State after ``dt``.

        """
        n = self.n_joints
        u = np.array(tau_M, dtype=float).reshape(n)
        e = np.zeros(n) if tau_link is None else np.array(tau_link, dtype=float).reshape(n)
        if tau_motor is not None:
            u = u + np.asarray(tau_motor, dtype=float).reshape(n)
        zero = np.zeros(n)
        accelerations = self.model.accelerations

        def f(z):
            qd, qd_M = z[n:2 * n], z[3 * n:]
            qdd, qdd_M = accelerations(z[:n], qd, z[2 * n:3 * n], qd_M, u, e, zero)
            return np.concatenate((qd, qdd, qd_M, qdd_M))

        x = np.asarray(x, dtype=float)
        if x.shape != (4 * n,):
            raise ValueError(f'state of a {n}-joint arm has {4 * n} entries, got shape '
                             f'{x.shape}')
        return rk4_step(f, x, dt, self.substeps)
