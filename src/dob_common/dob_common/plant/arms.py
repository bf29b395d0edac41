# dob_common/plant/arms.py - the arm-model interface the simulator steps against, eq. (19)
r"""Arm models of eq. (19) of Yun & Su [1]_: the interface and its implementations.

Every arm is a planar chain of rigid links in a vertical plane, each driven through an elastic
shaft by a motor (the flexible-joint model (19)):

.. math::

    J(q)\ddot q + B\dot q + C(q, \dot q) + G(q) = K_f (q_M - q) + \tau_{link}

    J_M \ddot q_M + B_M \dot q_M = \tau_M - K_f (q_M - q) + \tau_{motor}

- :class:`ArmModel` is the interface the simulator steps against: the joint count and names,
  the per-joint shaft stiffness ``K_f``, frictions ``B``, ``B_M`` and rotor inertia ``J_M``,
  and for a posture the link inertia matrix ``J(q)``, the centrifugal/Coriolis vector
  ``C(q, qd)``, the gravity vector ``G(q)`` (with its Jacobian and potential). From these it
  gives the accelerations and the state derivative for any joint count.
- :class:`TwoLinkArm` is the paper's arm with the closed-form constants of App. A (typo fixes
  in :mod:`dob_common.paper`); it also supplies the fused scalar RK4 step that is the
  simulator's fast path (:meth:`ArmModel.rk4_kernel`).
- :class:`SerialArm` is the same physics written for ``n >= 1`` links from the kinematics of
  the chain (App. A generalised); with two links it reproduces :class:`TwoLinkArm`.
- :func:`arm_model` builds the model of an :class:`~dob_common.plant.model.ArmParams`.

This module imports only the standard library and numpy (the real-time path).

References
----------
.. [1] Z. Yun and J. Su, "Design of optimal robust disturbance observer and its application
   to a two-link manipulator", IEEE Trans. Control Syst. Technol., 2014.

"""

import abc
from dataclasses import dataclass, replace
import functools
import math

import numpy as np

__all__ = [
    'ArmModel',
    'ArmCoefficients',
    'coefficients',
    'TwoLinkArm',
    'SerialArm',
    'arm_model',
    'joint_vector',
]


def joint_vector(v, n):
    """Return a per-joint argument as an array of shape (n,): None gives zeros, a scalar all."""
    if v is None:
        return np.zeros(n)
    return np.broadcast_to(np.asarray(v, dtype=float), (n,))


class ArmModel(abc.ABC):
    """Interface of a flexible-joint arm of eq. (19) with ``n`` joints.

    Subclasses give the rigid-link terms :meth:`inertia`, :meth:`coriolis`, :meth:`gravity`,
    :meth:`gravity_jacobian` and :meth:`potential`; the joint terms come from the parameters.

    Parameters
    ----------
    params : ArmParams
        Links, joints, gravity, payload and joint names
        (:class:`dob_common.plant.model.ArmParams`).

    Attributes
    ----------
    params : ArmParams
        The parameters (immutable).
    n_joints : int
        Joint count ``n``.
    joint_names : tuple of str
        Names, base first.
    K_f, B, B_M, J_M : ndarray, shape (n,)
        Shaft stiffness [N m/rad], link and rotor friction [N m s/rad], rotor inertia at the
        joint axis [kg m^2], per joint.

    """

    def __init__(self, params):
        n = len(params.joints)
        if n < 1 or len(params.links) != n:
            raise ValueError(f'an arm needs one link per joint; got {len(params.links)} links '
                             f'and {n} joints')
        self.params = params
        self.n_joints = n
        self.joint_names = tuple(params.joint_names) or tuple(
            f'joint{i + 1}' for i in range(n))
        self.K_f = np.array([j.K_f for j in params.joints], dtype=float)
        self.B = np.array([j.B for j in params.joints], dtype=float)
        self.B_M = np.array([j.B_M for j in params.joints], dtype=float)
        self.J_M = np.array([j.J_M for j in params.joints], dtype=float)
        for v in (self.K_f, self.B, self.B_M, self.J_M):
            v.setflags(write=False)

    def with_payload(self, payload):
        """Return the same kind of model with a tip payload [kg]."""
        return type(self)(replace(self.params, payload=float(payload)))

    @abc.abstractmethod
    def inertia(self, q):
        """Link inertia matrix ``J(q)``, shape (n, n), symmetric positive definite [kg m^2]."""

    @abc.abstractmethod
    def coriolis(self, q, qd):
        """Centrifugal and Coriolis torques ``C(q, qd)``, shape (n,) [N m]."""

    @abc.abstractmethod
    def gravity(self, q):
        """Gravity torques ``G(q) = dV/dq``, shape (n,) [N m]."""

    @abc.abstractmethod
    def gravity_jacobian(self, q):
        """``dG/dq``, shape (n, n) [N m/rad] (the gravity stiffness of a linearisation)."""

    @abc.abstractmethod
    def potential(self, q):
        """Gravity potential ``V(q)`` [J], zero with every link horizontal."""

    def accelerations(self, q, qd, q_M, qd_M, tau_M, tau_link, tau_motor):
        """Link and motor accelerations of eq. (19), arrays of shape (n,) [rad/s^2].

        Parameters
        ----------
        q, qd, q_M, qd_M : ndarray, shape (n,)
            Link angles and rates, motor angles and rates [rad, rad/s].
        tau_M, tau_link, tau_motor : ndarray, shape (n,)
            Motor torques and external torques at the link and the motor side [N m].

        Returns
        -------
        qdd, qdd_M : ndarray, shape (n,)

        """
        shaft = self.K_f * (q_M - q)
        rhs = shaft + tau_link - self.B * qd - self.coriolis(q, qd) - self.gravity(q)
        qdd = np.linalg.solve(self.inertia(q), rhs)
        qdd_M = (tau_M - shaft + tau_motor - self.B_M * qd_M) / self.J_M
        return qdd, qdd_M

    def derivative(self, x, tau_M=None, tau_link=None, tau_motor=None):
        """State derivative ``dx/dt`` of ``x = [q, qd, q_M, qd_M]`` (length ``4 n``).

        Torques default to zero; a scalar applies to every joint.
        """
        x = np.asarray(x, dtype=float)
        n = self.n_joints
        if x.shape != (4 * n,):
            raise ValueError(f'state of a {n}-joint arm has {4 * n} entries, got shape '
                             f'{x.shape}')
        q, qd, q_M, qd_M = x[:n], x[n:2 * n], x[2 * n:3 * n], x[3 * n:]
        qdd, qdd_M = self.accelerations(q, qd, q_M, qd_M, joint_vector(tau_M, n),
                                        joint_vector(tau_link, n), joint_vector(tau_motor, n))
        return np.concatenate([qd, qdd, qd_M, qdd_M])

    def rk4_kernel(self, substeps):
        """Return a fused RK4 step for this arm, or ``None`` to use the generic one.

        An implementation that can step faster than RK4 over :meth:`derivative` returns
        ``step(x, tau_M, dt, tau_link=None, tau_motor=None) -> x`` doing ``substeps`` classical
        RK4 steps of ``dt / substeps`` with the inputs held
        (:class:`dob_common.plant.integrators.ArmStepper` uses it as is).
        """
        return None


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


def coefficients(params):
    """Lumped inertia and gravity constants of App. A, typo-fixed.

    Parameters
    ----------
    params : ArmParams
        Two-link arm.

    Returns
    -------
    ArmCoefficients
        ``a, b, d`` [kg m^2] and ``g1, g2`` [N m].

    Raises
    ------
    ValueError
        When the arm does not have two links and two joints.

    """
    if len(params.joints) != 2 or len(params.links) != 2:
        raise ValueError(
            f'App. A is the two-link planar arm; got {len(params.links)} links and '
            f'{len(params.joints)} joints')
    l1, l2 = params.links
    m_p = params.payload
    # App. A, fix 1 (squared lengths) and fix 3 (no reflected rotor inertia, I_m2 and m_m2
    # carried by link 1); the payload is a point mass at distance l_2 from joint 2.
    a = (l1.inertia_com + l1.mass * l1.com ** 2 + l2.rotor_inertia + l2.rotor_mass * l1.length ** 2
         + l2.inertia_com + l2.mass * (l1.length ** 2 + l2.com ** 2)
         + m_p * (l1.length ** 2 + l2.length ** 2))
    b = l1.length * (l2.mass * l2.com + m_p * l2.length)
    d = l2.inertia_com + l2.mass * l2.com ** 2 + m_p * l2.length ** 2
    g1 = (l1.mass * l1.com + (l2.rotor_mass + l2.mass + m_p) * l1.length) * params.g
    g2 = (l2.mass * l2.com + m_p * l2.length) * params.g
    return ArmCoefficients(a=a, b=b, d=d, g1=g1, g2=g2)


class TwoLinkArm(ArmModel):
    """The paper's vertical two-link arm, closed form of App. A (typo-fixed).

    Parameters
    ----------
    params : ArmParams
        Two links and two joints (Tables A-1 and C-I: ``config/paper_arm.yaml``).

    Attributes
    ----------
    coefficients : ArmCoefficients
        The lumped constants.

    """

    def __init__(self, params):
        self.coefficients = coefficients(params)
        super().__init__(params)

    def inertia(self, q):  # noqa: D102 (documented by the interface)
        c = self.coefficients
        c2 = math.cos(q[1])
        j12 = c.d + c.b * c2
        return np.array([[c.a + 2.0 * c.b * c2, j12], [j12, c.d]])

    def coriolis(self, q, qd):  # noqa: D102
        h = self.coefficients.b * math.sin(q[1])
        return np.array([-h * (2.0 * qd[0] * qd[1] + qd[1] ** 2), h * qd[0] ** 2])

    def gravity(self, q):  # noqa: D102
        c = self.coefficients
        c12 = math.cos(q[0] + q[1])
        return np.array([c.g1 * math.cos(q[0]) + c.g2 * c12, c.g2 * c12])

    def gravity_jacobian(self, q):  # noqa: D102
        c = self.coefficients
        s12 = math.sin(q[0] + q[1])
        return np.array([[-c.g1 * math.sin(q[0]) - c.g2 * s12, -c.g2 * s12],
                         [-c.g2 * s12, -c.g2 * s12]])

    def potential(self, q):  # noqa: D102
        c = self.coefficients
        return c.g1 * math.sin(q[0]) + c.g2 * math.sin(q[0] + q[1])

    def rk4_kernel(self, substeps):
        """Fused RK4 on the 8 scalars of the state: closed-form 2x2 solve, no arrays inside.

        The simulator's fast path (the benchmark ``benchmark/bench_dynamics.py`` prints its
        real-time factor); it agrees with RK4 over :meth:`derivative` to rounding.
        """
        c = self.coefficients
        j1, j2 = self.params.joints
        # constants bound once, read by the closures below (no unpacking per call)
        a, b, d, g1, g2 = c.a, c.b, c.d, c.g1, c.g2
        K1, K2, B1, B2, BM1, BM2 = j1.K_f, j2.K_f, j1.B, j2.B, j1.B_M, j2.B_M
        iJM1, iJM2 = 1.0 / j1.J_M, 1.0 / j2.J_M
        cos, sin = math.cos, math.sin
        substeps = int(substeps)

        def step(x, tau_M, dt, tau_link=None, tau_motor=None):
            q1, q2, w1, w2, m1, m2, v1, v2 = np.asarray(x, dtype=float).tolist()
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

            h = dt / substeps
            hh = 0.5 * h
            h6 = h / 6.0
            for _ in range(substeps):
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

        return step


class SerialArm(ArmModel):
    r"""Planar serial chain of ``n >= 1`` elastic-joint links in a vertical plane, eq. (19).

    The assumptions of App. A (typo fixes: :mod:`dob_common.paper`), written for any
    ``n``: link ``i`` has its centre of mass at ``l_Ci`` on its axis; the rotor of motor
    ``i + 1`` (mass ``m_m(i+1)``, unreflected body inertia ``I_m(i+1)``) is carried by link
    ``i`` at its tip; motor 1 sits on the base; the payload is a point mass at the tip of the
    last link; angles are relative, the first from the horizontal.

    Notes
    -----
    With absolute angles :math:`\theta_a = \sum_{k \le a} q_k` a point of link ``i`` at
    distance ``r`` from joint ``i`` has lever arms :math:`L_a = l_a` (``a < i``),
    :math:`L_i = r`, so the kinetic energy is :math:`\tfrac12 \sum_{ab} M_{ab}
    \dot\theta_a \dot\theta_b` with :math:`M_{ab} = c_{ab} \cos(\theta_a - \theta_b)`,
    :math:`c_{ab} = \sum m L_a L_b` over the masses beyond both joints (plus the body
    inertias on the diagonal), and the potential :math:`V = \sum_a w_a \sin\theta_a`,
    :math:`w_a = g \sum m L_a`. Lagrange's equations in :math:`\theta` give
    :math:`M \ddot\theta + h + w \cos\theta` with :math:`h_a = \sum_b c_{ab}
    \sin(\theta_a - \theta_b) \dot\theta_b^2`; with :math:`\theta = S q` (``S`` lower
    triangular ones), :math:`J = S^T M S`, :math:`C = S^T h`, :math:`G = S^T (w \cos\theta)`.
    For ``n = 2`` this is App. A: ``c_11 + c_22 = a``, ``c_12 = b``, ``c_22 = d``,
    ``w = (g1, g2)``.

    Parameters
    ----------
    params : ArmParams
        ``n`` links and ``n`` joints.

    Examples
    --------
    >>> from dob_common.plant.model import ArmParams, JointParams, LinkParams
    >>> one = ArmParams(links=(LinkParams(1.0, 0.5, 2.0, 0.0),),
    ...                 joints=(JointParams(100.0, 0.0, 0.0, 1.0, 1.5),), g=10.0)
    >>> arm = SerialArm(one)
    >>> arm.inertia([0.0]).tolist(), arm.gravity([0.0]).tolist()
    ([[0.5]], [10.0])

    """

    def __init__(self, params):
        super().__init__(params)
        n = self.n_joints
        links = params.links
        # (mass, lever arms L_0..L_i, index i of the link it rides on, body inertia)
        bodies = []
        for i, link in enumerate(links):
            arms = [lk.length for lk in links[:i]]
            bodies.append((link.mass, arms + [link.com], i, link.inertia_com))
            if i + 1 < n:                   # rotor of motor i + 1 at the tip of link i
                nxt = links[i + 1]
                bodies.append((nxt.rotor_mass, arms + [link.length], i, nxt.rotor_inertia))
        bodies.append((params.payload, [lk.length for lk in links], n - 1, 0.0))
        c = np.zeros((n, n))
        w = np.zeros(n)
        for mass, lever, i, body_inertia in bodies:
            L = np.asarray(lever)
            c[:i + 1, :i + 1] += mass * np.outer(L, L)
            c[i, i] += body_inertia
            w[:i + 1] += params.g * mass * L
        self._c = c
        self._w = w
        self._U = np.triu(np.ones((n, n)))     # S^T: (U v)_i = sum of v_a over a >= i
        self._UT = self._U.T.copy()
        self._outer_max = np.maximum.outer(np.arange(n), np.arange(n))

    def _absolute(self, q):
        theta = np.cumsum(q)
        return theta, theta[:, None] - theta[None, :]

    def _inertia(self, diff):
        K = self._U @ (self._c * np.cos(diff)) @ self._UT
        return 0.5 * (K + K.T)          # symmetric to the last bit (sums in either order)

    def _coriolis(self, diff, qd):
        thd = np.cumsum(qd)
        return self._U @ ((self._c * np.sin(diff)) @ (thd * thd))

    def inertia(self, q):  # noqa: D102 (documented by the interface)
        return self._inertia(self._absolute(q)[1])

    def coriolis(self, q, qd):  # noqa: D102
        return self._coriolis(self._absolute(q)[1], qd)

    def gravity(self, q):  # noqa: D102
        return self._U @ (self._w * np.cos(np.cumsum(q)))

    def gravity_jacobian(self, q):  # noqa: D102
        # dG_i/dq_j = sum over a >= max(i, j) of -w_a sin(theta_a)
        return (self._U @ (-self._w * np.sin(np.cumsum(q))))[self._outer_max]

    def potential(self, q):  # noqa: D102
        return float(self._w @ np.sin(np.cumsum(q)))

    def accelerations(self, q, qd, q_M, qd_M, tau_M, tau_link, tau_motor):
        """Eq. (19) with the trigonometry of the chain evaluated once (see the interface)."""
        theta, diff = self._absolute(q)
        shaft = self.K_f * (q_M - q)
        rhs = (shaft + tau_link - self.B * qd - self._coriolis(diff, qd)
               - self._U @ (self._w * np.cos(theta)))
        qdd = np.linalg.solve(self._inertia(diff), rhs)
        qdd_M = (tau_M - shaft + tau_motor - self.B_M * qd_M) / self.J_M
        return qdd, qdd_M


@functools.lru_cache(maxsize=64)
def _cached_model(params):
    if len(params.links) == 2 and len(params.joints) == 2:
        return TwoLinkArm(params)
    return SerialArm(params)


def arm_model(arm):
    """Return the :class:`ArmModel` of ``arm`` (an ``ArmParams`` or already a model).

    Two links and two joints give the closed-form :class:`TwoLinkArm` (the simulator's fast
    path), any other count the :class:`SerialArm`. Models of equal parameters are shared (they
    are immutable).

    Raises
    ------
    ValueError
        When the link and joint counts differ or are zero.

    """
    if isinstance(arm, ArmModel):
        return arm
    try:
        return _cached_model(arm)
    except TypeError:                   # unhashable parameters (lists): build a fresh model
        return (TwoLinkArm if len(arm.links) == len(arm.joints) == 2 else SerialArm)(arm)
