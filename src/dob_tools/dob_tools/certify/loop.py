# dob_tools/certify/loop.py - the discrete closed loop of the arm as dob_controller runs it
r"""Linearised discrete closed loop of the whole arm with PD + DOB on every joint.

Yun & Su 2014, eq. (19) linearised about the gravity equilibrium at a posture and payload
(gravity stiffness and the coupling between the joints included: the full Jacobian of
:func:`dob_common.plant.model.dynamics`), zero-order-hold discretised at the control period
(the simulator holds the torque over a period), and around it the controller as
:class:`dob_common.control_law.ControlLaw` runs it at tick ``k`` (reference zero):

.. math:: \tau_k = -K_p q^m_k - K_d v^m_k + \hat d_k, \quad
          \hat d_k = C_o x_{o,k} + D_o [\omega^m_k;\ \tau_{k-1}], \quad
          x_{o,k+1} = A_o x_{o,k} + B_o [\omega^m_k;\ \tau_{k-1}],

the observer of :func:`dob_common.qfilter.discretise` (Tustin), ``v`` and ``omega`` the
velocities named by :data:`dob_common.dob.CHOSEN_PD_VELOCITY` /
``CHOSEN_DOB_VELOCITY``, and the measurements ``(q, qd, qd_M)^m_k`` taken ``d`` samples
earlier (the sample delay of the sensing). The loop is broken at the plant inputs: the
input ``w`` adds to the torque the plant receives (the observer sees the torque the
controller commanded), so the response from ``w`` to the plant input is the input
sensitivity :math:`S_i = (I + L_i)^{-1}` with :math:`L_i = -K P`.
"""

import dataclasses

from dob_common.dob import CHOSEN_DOB_VELOCITY, CHOSEN_PD_VELOCITY
from dob_common.plant import model
from dob_common.qfilter import discretise
import numpy as np
from scipy import signal

__all__ = ['Controller', 'ClosedLoop', 'plant_jacobian', 'closed_loop', 'unstable_count',
           'input_sensitivity', 'return_difference_det']


@dataclasses.dataclass(frozen=True)
class Controller:
    """The candidate: per joint gains, nominal model and Q-filter, and the loop timing.

    Attributes
    ----------
    joints : tuple of str
        Joint names (the arm's order).
    kp, kd : tuple of float
        PD gains [N m/rad], [N m s/rad].
    j_n, b_n : tuple of float
        Nominal inertia [kg m^2] and damping [N m s/rad] of each observer.
    filters : tuple of (tuple, tuple)
        ``(num, den)`` of each ``Q`` (highest power first); ``None``: PD only.
    dt : float
        Control period [s].
    delay_samples : int
        Measurement delay [samples].
    pd_velocity, dob_velocity : {'motor', 'link'}
        Velocity fed to the D term and to the observer.

    """

    joints: tuple
    kp: tuple
    kd: tuple
    j_n: tuple
    b_n: tuple
    filters: tuple
    dt: float = 1e-3
    delay_samples: int = 1
    pd_velocity: str = CHOSEN_PD_VELOCITY
    dob_velocity: str = CHOSEN_DOB_VELOCITY

    @property
    def n_joints(self):
        """Return the joint count."""
        return len(self.joints)


@dataclasses.dataclass
class ClosedLoop:
    """The discrete closed loop at one condition.

    ``x_{k+1} = A x_k + B w_k``, plant input ``u_k = C x_k + D w_k`` (``w``: the input
    added at the plant inputs, ``u``: what the plant receives), period ``dt``.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float

    def eigenvalues(self):
        """Return the eigenvalues of ``A`` (the closed-loop poles in the ``z`` plane)."""
        return np.linalg.eigvals(self.A)


def plant_jacobian(arm, q0, payload, eps=1e-6):
    """Return ``(A, B)`` of eq. (19) linearised at rest at posture ``q0`` with ``payload``.

    Central differences (:func:`dob_common.plant.model.central_difference_jacobian`) about
    :func:`dob_common.plant.model.equilibrium_for_posture`; state ``(q, qd, q_M, qd_M)``.
    """
    m = model.arm_model(model.with_payload(arm, payload))
    tau0, x0 = model.equilibrium_for_posture(m, np.asarray(q0, dtype=float))
    return model.central_difference_jacobian(m.derivative, x0, tau0, eps)


def _velocity_row(n, j, source):
    """Index of joint ``j``'s velocity ``source`` in the measured vector ``(q, qd, qd_M)``."""
    return (n if source == 'link' else 2 * n) + j


def closed_loop(ctrl, A, B):
    """Return the :class:`ClosedLoop` of controller ``ctrl`` around the plant ``(A, B)``.

    Parameters
    ----------
    ctrl : Controller
        Gains, filters, period, delay.
    A, B : ndarray
        Continuous plant of :func:`plant_jacobian` (``4 n`` states, ``n`` torques).

    Returns
    -------
    ClosedLoop
        State ``(plant, measurement delay line, observers, previous torque)``.

    """
    n = ctrl.n_joints
    nx = A.shape[0]
    if B.shape != (nx, n) or nx != 4 * n:
        raise ValueError(f'plant of {B.shape[1]} inputs for a controller of {n} joints')
    Ad, Bd, _, _, _ = signal.cont2discrete((A, B, np.eye(nx), np.zeros((nx, n))), ctrl.dt,
                                           method='zoh')
    Cy = np.zeros((3 * n, nx))                       # measured (q, qd, qd_M)
    Cy[:n, :n] = np.eye(n)
    Cy[n:2 * n, n:2 * n] = np.eye(n)
    Cy[2 * n:, 3 * n:] = np.eye(n)
    d = int(ctrl.delay_samples)
    ny = 3 * n
    obs = [None if f is None else discretise(f[0], f[1], ctrl.dt, jn, bn)
           for f, jn, bn in zip(ctrl.filters, ctrl.j_n, ctrl.b_n)]
    sizes = [0 if o is None else o[0].shape[0] for o in obs]
    no = int(sum(sizes))
    N = nx + d * ny + no + n                         # plant, delay line, observers, tau_prev
    i_dl, i_ob, i_tp = nx, nx + d * ny, nx + d * ny + no
    # measured vector as a row block of the state: the delay line's oldest entry (d > 0)
    Ym = np.zeros((ny, N))
    if d == 0:
        Ym[:, :nx] = Cy
    else:
        Ym[:, i_dl + (d - 1) * ny:i_dl + d * ny] = np.eye(ny)
    # controller output u_c = F x (no direct feedthrough: the observer takes tau_{k-1})
    F = np.zeros((n, N))
    An = np.zeros((N, N))
    off = i_ob
    for j in range(n):
        F[j] -= ctrl.kp[j] * Ym[j]
        F[j] -= ctrl.kd[j] * Ym[_velocity_row(n, j, ctrl.pd_velocity)]
        if obs[j] is None:
            continue
        Ao, Bo, Co, Do = obs[j]
        sl = slice(off, off + sizes[j])
        omega = Ym[_velocity_row(n, j, ctrl.dob_velocity)]
        tau_prev = np.zeros(N)
        tau_prev[i_tp + j] = 1.0
        F[j, sl] += Co[0]
        F[j] += Do[0, 0] * omega + Do[0, 1] * tau_prev
        An[sl, sl] = Ao
        An[sl] += np.outer(Bo[:, 0], omega) + np.outer(Bo[:, 1], tau_prev)
        off += sizes[j]
    # plant with u = u_c + w; delay line shifts; tau_prev <- u_c
    An[:nx, :nx] = Ad
    An[:nx] += Bd @ F
    if d > 0:
        An[i_dl:i_dl + ny, :nx] = Cy
        for k in range(1, d):
            An[i_dl + k * ny:i_dl + (k + 1) * ny, i_dl + (k - 1) * ny:i_dl + k * ny] = np.eye(ny)
    An[i_tp:i_tp + n] = F
    Bw = np.zeros((N, n))
    Bw[:nx] = Bd
    return ClosedLoop(An, Bw, F, np.eye(n), ctrl.dt)


def unstable_count(loop, tol=1e-9):
    """Return the number of closed-loop eigenvalues with ``|z| > 1 + tol``."""
    return int(np.count_nonzero(np.abs(loop.eigenvalues()) > 1.0 + tol))


def input_sensitivity(loop, w):
    r"""Return :math:`S_i(e^{j\omega dt})`, shape ``(len(w), n, n)``, from ``w`` to ``u``.

    Evaluated on the (stable or not) closed-loop state space: a batched solve per frequency.
    """
    z = np.exp(1j * np.asarray(w, dtype=float) * loop.dt)
    N = loop.A.shape[0]
    M = z[:, None, None] * np.eye(N) - loop.A
    X = np.linalg.solve(M, np.broadcast_to(loop.B, (z.size,) + loop.B.shape))
    return loop.C @ X + loop.D


def return_difference_det(S):
    r"""Return :math:`\det(I + L_i) = 1/\det S_i` per frequency (the MIMO Nyquist curve)."""
    return 1.0 / np.linalg.det(S)
