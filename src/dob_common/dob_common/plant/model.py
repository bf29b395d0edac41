# dob_common/plant/model.py - parameters, state layout and functions of eq. (19)
r"""Flexible-joint manipulator of Yun & Su [1]_, Sec. IV.A-B and App. A: data and functions.

State ``x = [q (n), qd (n), q_M (n), qd_M (n)]``: link angles (the first from the horizontal,
the others relative, in a vertical plane) [rad], link rates [rad/s], motor angles converted to
the joint axis [rad] and motor rates [rad/s]. Inputs: motor torque ``tau_M`` per joint [N m],
external torque at the link side ``tau_link`` and at the motor side ``tau_motor`` [N m].

.. math::

    J(q)\ddot q + B\dot q + C(q, \dot q) + G(q) = K_f (q_M - q) + \tau_{link}

    J_M \ddot q_M + B_M \dot q_M = \tau_M - K_f (q_M - q) + \tau_{motor}

This module holds the parameters (:class:`ArmParams`), the state layout and the functions of
an arm given by its parameters (:func:`inertia`, :func:`dynamics`, :func:`total_energy`, the
equilibria, :func:`linearise`); the physics is in the arm models of
:mod:`dob_common.plant.arms` (:func:`~dob_common.plant.arms.arm_model`: the paper's closed-form
two-link arm, or the serial chain for any joint count). Only numpy and the standard library
are imported here; :func:`equilibrium_for_torque` (scipy) and :func:`linearise` (python-control)
import theirs when called. The transfer function of one joint, eq. (20), is
``dob_common.plant.joint.flexible_joint_tf``.

Notes
-----
The paper's typos in App. A and eq. (20), and how each is corrected here, are written once, in
:mod:`dob_common.paper` (items 1-4). ``C(q, qd)`` is the Christoffel form of ``J(q)``; ``G(q)``
uses angles from the horizontal.

A tip payload ``m_p`` (point mass at the end of the last link) enters ``J`` and ``G``
consistently.

References
----------
.. [1] Z. Yun and J. Su, "Design of optimal robust disturbance observer and its application
   to a two-link manipulator", IEEE Trans. Control Syst. Technol., 2014.

"""

from dataclasses import dataclass, field, replace

import numpy as np

from dob_common.plant.arms import (arm_model, ArmCoefficients, ArmModel, coefficients,
                                   joint_vector)

__all__ = [
    'LinkParams',
    'JointParams',
    'ArmParams',
    'ArmCoefficients',
    'arm_model',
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
    'central_difference_jacobian',
    'linearise',
]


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
        One per link, base first (as many as joints).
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


def paper_arm(payload=0.0):
    """Return the paper's two-link arm (Tables A-1 and C-I of :mod:`dob_common.paper`).

    The simulator's shipped ``paper_arm.yaml`` holds the same numbers
    (``test/test_paper_constants.py``).
    """
    from dob_common import paper
    links = tuple(LinkParams(**row) for row in paper.TABLE_A1)
    joints = tuple(JointParams(**paper.TABLE_C1[j]) for j in paper.JOINTS)
    return ArmParams(links=links, joints=joints, g=paper.GRAVITY, payload=float(payload),
                     joint_names=paper.JOINTS)


def with_payload(arm, payload):
    """Return a copy of ``arm`` (parameters or model) with a tip payload [kg] (load variation)."""
    if isinstance(arm, ArmModel):
        return arm.with_payload(payload)
    return replace(arm, payload=float(payload))


def state_size(n_joints):
    """Length of the state vector of an arm with ``n_joints`` joints, ``4 n``."""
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
    """Link inertia matrix ``J(q)`` (App. A, typo-fixed: :mod:`dob_common.paper` items 1-3).

    Parameters
    ----------
    arm : ArmParams or dob_common.plant.arms.ArmModel
        Arm with ``n`` joints.
    q : array_like, shape (n,)
        Link angles [rad].

    Returns
    -------
    ndarray, shape (n, n)
        Symmetric positive definite [kg m^2].

    """
    return arm_model(arm).inertia(q)


def coriolis(arm, q, qd):
    """Centrifugal and Coriolis torque vector ``C(q, qd)`` [N m]."""
    return arm_model(arm).coriolis(q, qd)


def gravity(arm, q):
    """Gravity torque vector ``G(q)``, first angle from the horizontal [N m]."""
    return arm_model(arm).gravity(q)


def gravity_jacobian(arm, q):
    """Analytic ``dG/dq`` [N m/rad] (the gravity stiffness of a linearisation)."""
    return arm_model(arm).gravity_jacobian(q)


def dynamics(arm, x, tau_M=None, tau_link=None, tau_motor=None):
    r"""State derivative of the flexible-joint model, eq. (19).

    Reference implementation on arrays (:meth:`dob_common.plant.arms.ArmModel.derivative`);
    :class:`dob_common.plant.integrators.ArmStepper` steps the fast one.

    Parameters
    ----------
    arm : ArmParams or dob_common.plant.arms.ArmModel
        Arm with ``n`` joints.
    x : array_like, shape (4 n,)
        ``[q, qd, q_M, qd_M]`` [rad, rad/s].
    tau_M : array_like, shape (n,), optional
        Motor torques [N m]; zero when omitted.
    tau_link, tau_motor : array_like, shape (n,), optional
        External torques at the link and the motor side [N m].

    Returns
    -------
    ndarray, shape (4 n,)
        ``dx/dt``.

    Notes
    -----
    .. math::

        \ddot q = J(q)^{-1} (K_f (q_M - q) + \tau_{link} - B \dot q - C - G), \quad
        \ddot q_M = (\tau_M - K_f (q_M - q) + \tau_{motor} - B_M \dot q_M) / J_M

    """
    return arm_model(arm).derivative(x, tau_M, tau_link, tau_motor)


def total_energy(arm, x):
    """Total mechanical energy [J].

    Link kinetic ``qd^T J(q) qd / 2`` + motor kinetic ``sum J_M qd_M^2 / 2`` + shaft spring
    ``sum K_f (q_M - q)^2 / 2`` + gravity potential (zero with every link horizontal), whose
    gradient is ``G(q)``.
    """
    m = arm_model(arm)
    q, qd, q_M, qd_M = split_state(x)
    kinetic = 0.5 * qd @ m.inertia(q) @ qd + 0.5 * np.sum(m.J_M * qd_M ** 2)
    spring = 0.5 * np.sum(m.K_f * (q_M - q) ** 2)
    return float(kinetic + spring + m.potential(q))


def equilibrium_for_posture(arm, q, tau_link=None, tau_motor=None):
    """Motor torque and motor angle that hold the arm at rest at posture ``q``.

    Parameters
    ----------
    arm : ArmParams or dob_common.plant.arms.ArmModel
        Arm with ``n`` joints.
    q : array_like, shape (n,)
        Link angles [rad].
    tau_link, tau_motor : array_like, shape (n,), optional
        Constant external torques [N m].

    Returns
    -------
    tau_M : ndarray, shape (n,)
        ``G(q) - tau_link - tau_motor`` [N m].
    x : ndarray, shape (4 n,)
        Equilibrium state, ``q_M = q + (G(q) - tau_link) / K_f``.

    """
    m = arm_model(arm)
    q = np.asarray(q, dtype=float)
    if q.shape != (m.n_joints,):
        raise ValueError(f'posture of a {m.n_joints}-joint arm needs {m.n_joints} angles, '
                         f'got shape {q.shape}')
    n = q.shape[0]
    tau_link, tau_motor = joint_vector(tau_link, n), joint_vector(tau_motor, n)
    shaft = m.gravity(q) - tau_link             # link side at rest: K_f (q_M - q) = G - tau_link
    tau_M = shaft - tau_motor                   # motor side at rest: tau_M + tau_motor = shaft
    return tau_M, pack_state(q, q_M=q + shaft / m.K_f)


def equilibrium_for_torque(arm, tau_M, q_guess=None, tau_link=None, tau_motor=None):
    """Posture at rest under a constant motor torque (solves ``G(q) = tau_M + ext``).

    Offline helper: imports ``scipy.optimize`` when called.

    Parameters
    ----------
    arm : ArmParams or dob_common.plant.arms.ArmModel
        Arm with ``n`` joints and ``g > 0``.
    tau_M : array_like, shape (n,)
        Constant motor torques [N m].
    q_guess : array_like, shape (n,), optional
        Starting point; selects one of the several solutions (default zeros).
    tau_link, tau_motor : array_like, shape (n,), optional
        Constant external torques [N m].

    Returns
    -------
    ndarray, shape (4 n,)
        Equilibrium state.

    Raises
    ------
    ValueError
        When no equilibrium is found (torque beyond what gravity can balance).

    """
    from scipy import optimize       # offline only: keeps scipy off the real-time path

    m = arm_model(arm)
    tau_M = np.asarray(tau_M, dtype=float)
    n = tau_M.shape[0]
    tau_link, tau_motor = joint_vector(tau_link, n), joint_vector(tau_motor, n)
    shaft = tau_M + tau_motor
    target = shaft + tau_link
    q0 = np.zeros(n) if q_guess is None else np.asarray(q_guess, dtype=float)
    sol = optimize.root(lambda q: m.gravity(q) - target, q0, jac=m.gravity_jacobian, tol=1e-14)
    if not sol.success or np.max(np.abs(m.gravity(sol.x) - target)) > 1e-8 * (
            1.0 + np.max(np.abs(target))):
        raise ValueError(f'no gravity equilibrium for tau_M={tau_M.tolist()}: {sol.message}')
    return pack_state(sol.x, q_M=sol.x + shaft / m.K_f)


def central_difference_jacobian(f, x0, u0, eps=1e-6):
    """Return ``(A, B)``: central-difference Jacobians of ``dx/dt = f(x, u)`` at ``(x0, u0)``.

    ``A[:, k] = (f(x0 + eps e_k, u0) - f(x0 - eps e_k, u0)) / (2 eps)``, ``B`` likewise in
    ``u``: the linearisation of :func:`linearise`, and of any right-hand side of the same form
    (``dob_tools.identify.truth`` for its plants).

    Parameters
    ----------
    f : callable
        ``f(x, u) -> dx/dt``, arrays of the shapes of ``x0``.
    x0, u0 : numpy.ndarray, shape (nx,), (nu,)
        Operating point.
    eps : float > 0
        Perturbation of each state and input.

    Returns
    -------
    A : numpy.ndarray, shape (nx, nx)
    B : numpy.ndarray, shape (nx, nu)

    """
    nx, nu = x0.shape[0], u0.shape[0]
    A = np.empty((nx, nx))
    B = np.empty((nx, nu))
    for k in range(nx):
        dx = np.zeros(nx)
        dx[k] = eps
        A[:, k] = (f(x0 + dx, u0) - f(x0 - dx, u0)) / (2 * eps)
    for k in range(nu):
        du = np.zeros(nu)
        du[k] = eps
        B[:, k] = (f(x0, u0 + du) - f(x0, u0 - du)) / (2 * eps)
    return A, B


def linearise(arm, q0, eps=1e-6):
    """Linearise eq. (19) about the gravity equilibrium at posture ``q0``.

    Central-difference Jacobian (:func:`central_difference_jacobian`) of :func:`dynamics` about
    ``(x0, tau_M0)`` from
    :func:`equilibrium_for_posture`. Offline helper: imports python-control when called.

    Parameters
    ----------
    arm : ArmParams or dob_common.plant.arms.ArmModel
        Arm with ``n`` joints.
    q0 : array_like, shape (n,)
        Posture [rad].
    eps : float > 0
        Perturbation [rad, rad/s, N m].

    Returns
    -------
    control.StateSpace
        Inputs ``delta tau_M`` (n) [N m], outputs ``delta q`` (n) [rad], states ``delta x``
        (4 n).

    """
    import control                   # offline only: keeps python-control off the real-time path

    m = arm_model(arm)
    tau0, x0 = equilibrium_for_posture(m, q0)
    nx, n = x0.shape[0], tau0.shape[0]
    A, Bm = central_difference_jacobian(m.derivative, x0, tau0, eps)
    C = np.hstack([np.eye(n), np.zeros((n, nx - n))])
    return control.ss(A, Bm, C, np.zeros((n, n)))
