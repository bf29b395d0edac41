# flexible_arm_sim/model.py - vertical two-link arm with elastic joint shafts, eq. (19)
r"""Two-link flexible-joint manipulator of Yun & Su [1]_, Sec. IV.A-B and App. A.

State ``x = [q (n), qd (n), q_M (n), qd_M (n)]`` with ``n = 2``: link angles measured from
the horizontal in a vertical plane [rad], link rates [rad/s], motor angles converted to the
joint axis [rad] and motor rates [rad/s]. Inputs: motor torque ``tau_M`` per joint [N m],
external torque at the link side ``tau_link`` and at the motor side ``tau_motor`` [N m].

.. math::

    J(q)\ddot q + B\dot q + C(q, \dot q) + G(q) = K_f (q_M - q) + \tau_{link}

    J_M \ddot q_M + B_M \dot q_M = \tau_M - K_f (q_M - q) + \tau_{motor}

Notes
-----
Typo decisions on App. A / eq. (20) of [1]_ (reasons in README_model.md):

1. ``J11`` prints ``m_C2 (l_1 + l_C2 + 2 l_1 l_C2 cos q2)``; the lengths are squared,
   ``m_2 (l_1^2 + l_C2^2 + 2 l_1 l_C2 cos q2)`` (dimensions; standard two-link inertia).
   ``m_C1``, ``m_C2`` are the link masses ``m_1``, ``m_2`` of Table A-1.
2. The second ``J21`` label is ``J22``.
3. The reflected rotor inertias ``k_1^2 I_m1``, ``k_2 I_m2``, ``k_2^2 I_m2`` are left out of
   ``J(q)``: in (19) the rotor sits on the motor side of the shaft and is ``J_M`` (Table C-I).
   The rotor of motor 2 is carried by link 1: its mass ``m_m2`` (``m_m2 l_1^2`` in ``J11``,
   ``m_m2 l_1 g cos q1`` in ``G1``) and unreflected body inertia ``I_m2`` (in ``J11``) stay.
   Check: ``J_M + J11(pi/2) = 200.02 ~ J_n1 = 200``, ``J_M + J22 = 122.5 ~ J_n2 = 130``.
4. Eq. (20): ``a_G2 = J_M B + J B_M`` (the paper's ``B_n`` is a typo) and ``b_G0 = K_f``
   (not ``a_G0``), see :func:`two_mass_tf`.
5. ``C(q, qd)`` is the Christoffel form of ``J(q)``; ``G(q)`` uses angles from the horizontal.

A tip payload ``m_p`` (point mass at the end of link 2) enters ``J`` and ``G`` consistently.

References
----------
.. [1] Z. Yun and J. Su, "Design of optimal robust disturbance observer and its application
   to a two-link manipulator", IEEE Trans. Control Syst. Technol., 2014.

"""

from dataclasses import dataclass, field, replace
import math

import control
import numpy as np
from scipy import optimize

__all__ = [
    'LinkParams',
    'JointParams',
    'ArmParams',
    'ArmCoefficients',
    'state_size',
    'split_state',
    'pack_state',
    'coefficients',
    'with_payload',
    'inertia',
    'coriolis',
    'gravity',
    'gravity_jacobian',
    'dynamics',
    'total_energy',
    'equilibrium_for_posture',
    'equilibrium_for_torque',
    'linearise',
    'two_mass_tf',
    'joint_tf',
]

N_JOINTS = 2


@dataclass(frozen=True)
class LinkParams:
    """One link of the arm and the motor that drives the next joint, Table A-1.

    Parameters
    ----------
    length : float > 0
        ``l_i`` [m].
    com : float >= 0
        ``l_Ci``, joint axis to centre of mass [m].
    mass : float > 0
        ``m_i`` [kg].
    inertia_com : float >= 0
        ``I_Ci`` about the centre of mass [kg m^2].
    rotor_mass : float >= 0
        ``m_mi`` [kg] of the rotor of motor ``i``.
    rotor_inertia : float >= 0
        ``I_mi`` about the rotor axis [kg m^2] (unreflected).
    gear_ratio : float > 0
        ``k_i`` [-]; documentation only, see Notes of the module.

    """

    length: float
    com: float
    mass: float
    inertia_com: float
    rotor_mass: float = 0.0
    rotor_inertia: float = 0.0
    gear_ratio: float = 1.0


@dataclass(frozen=True)
class JointParams:
    """Elastic joint actuator, Table C-I.

    Parameters
    ----------
    K_f : float > 0
        Shaft stiffness [N m/rad].
    B : float >= 0
        Link-side viscous friction [N m s/rad].
    B_M : float >= 0
        Rotor viscous friction [N m s/rad].
    J_M : float > 0
        Rotor inertia converted to the joint axis [kg m^2].
    J_n : float > 0
        Nominal joint inertia used by the DOB nominal model (18) [kg m^2].

    """

    K_f: float
    B: float
    B_M: float
    J_M: float
    J_n: float


@dataclass(frozen=True)
class ArmParams:
    """The whole arm: links, joints, gravity and tip payload.

    Parameters
    ----------
    links : tuple of LinkParams
        One per link, base first.
    joints : tuple of JointParams
        One per joint, same order.
    g : float >= 0
        Gravity [m/s^2]; 0 gives a horizontal arm.
    payload : float >= 0
        Point mass at the tip of the last link [kg].
    joint_names : tuple of str
        Names, same order as ``joints``.

    """

    links: tuple
    joints: tuple
    g: float = 9.8
    payload: float = 0.0
    joint_names: tuple = field(default=())

    @property
    def n_joints(self):
        """Return the number of joints [-]."""
        return len(self.joints)

    @property
    def K_f(self):
        """Shaft stiffnesses as an array [N m/rad]."""
        return np.array([j.K_f for j in self.joints], dtype=float)

    @property
    def B(self):
        """Link-side friction as an array [N m s/rad]."""
        return np.array([j.B for j in self.joints], dtype=float)

    @property
    def B_M(self):
        """Rotor friction as an array [N m s/rad]."""
        return np.array([j.B_M for j in self.joints], dtype=float)

    @property
    def J_M(self):
        """Rotor inertias at the joint axis as an array [kg m^2]."""
        return np.array([j.J_M for j in self.joints], dtype=float)

    @property
    def J_n(self):
        """Nominal inertias of Table C-I as an array [kg m^2]."""
        return np.array([j.J_n for j in self.joints], dtype=float)


@dataclass(frozen=True)
class ArmCoefficients:
    r"""Lumped constants of App. A (with the typo fixes) for fast evaluation.

    ``J11 = a + 2 b cos q2``, ``J12 = d + b cos q2``, ``J22 = d``,
    ``C = b sin q2 [-(2 qd1 qd2 + qd2^2), qd1^2]``,
    ``G1 = g1 cos q1 + g2 cos(q1 + q2)``, ``G2 = g2 cos(q1 + q2)``.
    """

    a: float
    b: float
    d: float
    g1: float
    g2: float


def _check_two_link(arm):
    if arm.n_joints != N_JOINTS or len(arm.links) != N_JOINTS:
        raise ValueError(
            f'the dynamics model is a two-link planar arm; got {len(arm.links)} links and '
            f'{arm.n_joints} joints')


def coefficients(arm):
    """Lumped inertia and gravity constants of App. A, typo-fixed.

    Parameters
    ----------
    arm : ArmParams
        Two-link arm.

    Returns
    -------
    ArmCoefficients
        ``a, b, d`` [kg m^2] and ``g1, g2`` [N m].

    """
    _check_two_link(arm)
    l1, l2 = arm.links
    m_p = arm.payload
    # App. A, fix 1 (squared lengths) and fix 3 (no reflected rotor inertia, I_m2 and m_m2
    # carried by link 1); the payload is a point mass at distance l_2 from joint 2.
    a = (l1.inertia_com + l1.mass * l1.com ** 2 + l2.rotor_inertia + l2.rotor_mass * l1.length ** 2
         + l2.inertia_com + l2.mass * (l1.length ** 2 + l2.com ** 2)
         + m_p * (l1.length ** 2 + l2.length ** 2))
    b = l1.length * (l2.mass * l2.com + m_p * l2.length)
    d = l2.inertia_com + l2.mass * l2.com ** 2 + m_p * l2.length ** 2
    g1 = (l1.mass * l1.com + (l2.rotor_mass + l2.mass + m_p) * l1.length) * arm.g
    g2 = (l2.mass * l2.com + m_p * l2.length) * arm.g
    return ArmCoefficients(a=a, b=b, d=d, g1=g1, g2=g2)


def with_payload(arm, payload):
    """Return a copy of ``arm`` with a tip payload [kg] (load-inertia variation)."""
    return replace(arm, payload=float(payload))


def state_size(n_joints=N_JOINTS):
    """Length of the state vector, ``4 n``."""
    return 4 * n_joints


def split_state(x):
    """Split ``x`` into views ``(q, qd, q_M, qd_M)``."""
    x = np.asarray(x, dtype=float)
    n = x.shape[0] // 4
    return x[:n], x[n:2 * n], x[2 * n:3 * n], x[3 * n:]


def pack_state(q, qd=None, q_M=None, qd_M=None):
    """Build a state vector; missing rates are zero and ``q_M`` defaults to ``q``."""
    q = np.asarray(q, dtype=float)
    z = np.zeros_like(q)
    return np.concatenate([
        q, z if qd is None else np.asarray(qd, dtype=float),
        q if q_M is None else np.asarray(q_M, dtype=float),
        z if qd_M is None else np.asarray(qd_M, dtype=float)])


def inertia(arm, q):
    """Link inertia matrix ``J(q)`` of App. A, typo-fixed (module Notes 1-3).

    Parameters
    ----------
    arm : ArmParams
        Two-link arm.
    q : array_like, shape (2,)
        Link angles [rad].

    Returns
    -------
    ndarray, shape (2, 2)
        Symmetric positive definite [kg m^2].

    """
    c = coefficients(arm)
    c2 = math.cos(q[1])
    j12 = c.d + c.b * c2
    return np.array([[c.a + 2.0 * c.b * c2, j12], [j12, c.d]])


def coriolis(arm, q, qd):
    """Centrifugal and Coriolis torque vector ``C(q, qd)`` of App. A [N m]."""
    c = coefficients(arm)
    h = c.b * math.sin(q[1])
    return np.array([-h * (2.0 * qd[0] * qd[1] + qd[1] ** 2), h * qd[0] ** 2])


def gravity(arm, q):
    """Gravity torque vector ``G(q)`` of App. A, angles from the horizontal [N m]."""
    c = coefficients(arm)
    c12 = math.cos(q[0] + q[1])
    return np.array([c.g1 * math.cos(q[0]) + c.g2 * c12, c.g2 * c12])


def gravity_jacobian(arm, q):
    """Analytic ``dG/dq`` [N m/rad] (the gravity stiffness of a linearisation)."""
    c = coefficients(arm)
    s12 = math.sin(q[0] + q[1])
    return np.array([[-c.g1 * math.sin(q[0]) - c.g2 * s12, -c.g2 * s12],
                     [-c.g2 * s12, -c.g2 * s12]])


def _vec(v, n):
    if v is None:
        return np.zeros(n)
    return np.broadcast_to(np.asarray(v, dtype=float), (n,))


def dynamics(arm, x, tau_M=None, tau_link=None, tau_motor=None):
    r"""State derivative of the flexible-joint model, eq. (19).

    Reference implementation on arrays; :mod:`flexible_arm_sim.integrators` holds the fast one.

    Parameters
    ----------
    arm : ArmParams
        Two-link arm.
    x : array_like, shape (8,)
        ``[q, qd, q_M, qd_M]`` [rad, rad/s].
    tau_M : array_like, shape (2,), optional
        Motor torques [N m]; zero when omitted.
    tau_link, tau_motor : array_like, shape (2,), optional
        External torques at the link and the motor side [N m].

    Returns
    -------
    ndarray, shape (8,)
        ``dx/dt``.

    Notes
    -----
    .. math::

        \ddot q = J(q)^{-1} (K_f (q_M - q) + \tau_{link} - B \dot q - C - G), \quad
        \ddot q_M = (\tau_M - K_f (q_M - q) + \tau_{motor} - B_M \dot q_M) / J_M

    """
    q, qd, q_M, qd_M = split_state(x)
    n = q.shape[0]
    tau_M, tau_link, tau_motor = _vec(tau_M, n), _vec(tau_link, n), _vec(tau_motor, n)
    shaft = arm.K_f * (q_M - q)
    rhs = shaft + tau_link - arm.B * qd - coriolis(arm, q, qd) - gravity(arm, q)
    qdd = np.linalg.solve(inertia(arm, q), rhs)
    qdd_M = (tau_M - shaft + tau_motor - arm.B_M * qd_M) / arm.J_M
    return np.concatenate([qd, qdd, qd_M, qdd_M])


def total_energy(arm, x):
    """Total mechanical energy [J].

    Link kinetic ``qd^T J(q) qd / 2`` + motor kinetic ``sum J_M qd_M^2 / 2`` + shaft spring
    ``sum K_f (q_M - q)^2 / 2`` + gravity potential (zero with both links horizontal), whose
    gradient is ``G(q)``.
    """
    q, qd, q_M, qd_M = split_state(x)
    c = coefficients(arm)
    kinetic = 0.5 * qd @ inertia(arm, q) @ qd + 0.5 * np.sum(arm.J_M * qd_M ** 2)
    spring = 0.5 * np.sum(arm.K_f * (q_M - q) ** 2)
    potential = c.g1 * math.sin(q[0]) + c.g2 * math.sin(q[0] + q[1])
    return float(kinetic + spring + potential)


def equilibrium_for_posture(arm, q, tau_link=None, tau_motor=None):
    """Motor torque and motor angle that hold the arm at rest at posture ``q``.

    Parameters
    ----------
    arm : ArmParams
        Two-link arm.
    q : array_like, shape (2,)
        Link angles [rad].
    tau_link, tau_motor : array_like, shape (2,), optional
        Constant external torques [N m].

    Returns
    -------
    tau_M : ndarray, shape (2,)
        ``G(q) - tau_link - tau_motor`` [N m].
    x : ndarray, shape (8,)
        Equilibrium state, ``q_M = q + (G(q) - tau_link) / K_f``.

    """
    q = np.asarray(q, dtype=float)
    n = q.shape[0]
    tau_link, tau_motor = _vec(tau_link, n), _vec(tau_motor, n)
    shaft = gravity(arm, q) - tau_link          # link side at rest: K_f (q_M - q) = G - tau_link
    tau_M = shaft - tau_motor                   # motor side at rest: tau_M + tau_motor = shaft
    return tau_M, pack_state(q, q_M=q + shaft / arm.K_f)


def equilibrium_for_torque(arm, tau_M, q_guess=None, tau_link=None, tau_motor=None):
    """Posture at rest under a constant motor torque (solves ``G(q) = tau_M + ext``).

    Parameters
    ----------
    arm : ArmParams
        Two-link arm with ``g > 0``.
    tau_M : array_like, shape (2,)
        Constant motor torques [N m].
    q_guess : array_like, shape (2,), optional
        Starting point; selects one of the several solutions (default ``[0, 0]``).
    tau_link, tau_motor : array_like, shape (2,), optional
        Constant external torques [N m].

    Returns
    -------
    ndarray, shape (8,)
        Equilibrium state.

    Raises
    ------
    ValueError
        When no equilibrium is found (torque beyond what gravity can balance).

    """
    tau_M = np.asarray(tau_M, dtype=float)
    n = tau_M.shape[0]
    tau_link, tau_motor = _vec(tau_link, n), _vec(tau_motor, n)
    shaft = tau_M + tau_motor
    target = shaft + tau_link
    q0 = np.zeros(n) if q_guess is None else np.asarray(q_guess, dtype=float)
    sol = optimize.root(lambda q: gravity(arm, q) - target, q0,
                        jac=lambda q: gravity_jacobian(arm, q), tol=1e-14)
    if not sol.success or np.max(np.abs(gravity(arm, sol.x) - target)) > 1e-8 * (
            1.0 + np.max(np.abs(target))):
        raise ValueError(f'no gravity equilibrium for tau_M={tau_M.tolist()}: {sol.message}')
    return pack_state(sol.x, q_M=sol.x + shaft / arm.K_f)


def linearise(arm, q0, eps=1e-6):
    """Linearise eq. (19) about the gravity equilibrium at posture ``q0``.

    Central-difference Jacobian of :func:`dynamics` about ``(x0, tau_M0)`` from
    :func:`equilibrium_for_posture`.

    Parameters
    ----------
    arm : ArmParams
        Two-link arm.
    q0 : array_like, shape (2,)
        Posture [rad].
    eps : float > 0
        Perturbation [rad, rad/s, N m].

    Returns
    -------
    control.StateSpace
        Inputs ``delta tau_M`` (2) [N m], outputs ``delta q`` (2) [rad], states ``delta x`` (8).

    """
    tau0, x0 = equilibrium_for_posture(arm, q0)
    nx, n = x0.shape[0], tau0.shape[0]
    A = np.empty((nx, nx))
    Bm = np.empty((nx, n))
    for k in range(nx):
        dx = np.zeros(nx)
        dx[k] = eps
        A[:, k] = (dynamics(arm, x0 + dx, tau0) - dynamics(arm, x0 - dx, tau0)) / (2 * eps)
    for k in range(n):
        du = np.zeros(n)
        du[k] = eps
        Bm[:, k] = (dynamics(arm, x0, tau0 + du) - dynamics(arm, x0, tau0 - du)) / (2 * eps)
    C = np.hstack([np.eye(n), np.zeros((n, nx - n))])
    return control.ss(A, Bm, C, np.zeros((n, n)))


def two_mass_tf(J, J_M, B, B_M, K_f):
    r"""Two-mass transfer function from ``tau_M`` to ``q``, eq. (20) with fix 4.

    .. math::

        G_{q\tau_M}(s) = \frac{K_f}{s\,[J_M J s^3 + (J_M B + J B_M) s^2
            + (K_f (J_M + J) + B_M B) s + K_f (B_M + B)]}

    Parameters
    ----------
    J : float > 0
        Link inertia [kg m^2].
    J_M : float > 0
        Rotor inertia at the joint axis [kg m^2].
    B, B_M : float >= 0
        Link and rotor viscous friction [N m s/rad].
    K_f : float > 0
        Shaft stiffness [N m/rad].

    Returns
    -------
    control.TransferFunction

    Notes
    -----
    The paper prints ``a_G2 = J_M B_n + J B_M``; from (19) with one joint,
    ``(J s^2 + B s + K_f) q = K_f q_M`` and ``(J_M s^2 + B_M s + K_f) q_M = tau_M + K_f q``, so
    ``q / tau_M = K_f / ((J s^2 + B s + K_f)(J_M s^2 + B_M s + K_f) - K_f^2)``, whose
    ``s^3`` coefficient is ``J_M B + J B_M``. The paper also prints ``b_G0 = a_G0``; the
    numerator is ``b_G0 = K_f`` (with ``b_G0 = K_f (B_M + B)`` the low-frequency gain would be
    ``1/s``, dimensionally wrong, and ``Delta(0)`` of Fig. 3 would not vanish). The
    low-frequency limit is ``1 / ((J + J_M) s^2 + (B + B_M) s)``, hence ``B_n = B + B_M``.

    """
    a3 = J_M * J
    a2 = J_M * B + J * B_M
    a1 = K_f * (J_M + J) + B_M * B
    a0 = K_f * (B_M + B)
    return control.tf([K_f], [a3, a2, a1, a0, 0.0])   # b_G0 = K_f (Notes)


def joint_tf(arm, joint, J=None, q=None):
    """Eq. (20) for one joint of ``arm`` (single-joint two-mass model).

    Parameters
    ----------
    arm : ArmParams
        Arm.
    joint : int
        Joint index (0-based).
    J : float > 0, optional
        Link inertia [kg m^2]; default ``J_ii(q)`` from :func:`inertia`.
    q : array_like, optional
        Posture for the default ``J`` (default zeros, i.e. ``cos q2 = 1``).

    Returns
    -------
    control.TransferFunction

    """
    jp = arm.joints[joint]
    if J is None:
        q = np.zeros(arm.n_joints) if q is None else q
        J = inertia(arm, q)[joint, joint]
    return two_mass_tf(J, jp.J_M, jp.B, jp.B_M, jp.K_f)
