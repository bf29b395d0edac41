r"""Linearised closed loop of one flexible joint with PD + DOB: which signals to feed back.

Yun & Su 2014, Sec. IV, eqs. (3), (6), (18)-(20), App. A-C. Each joint is the two-mass
model of eq. (19) with the link dynamics linearised (gravity, Coriolis and coupling are
the disturbance the DOB removes), written as a state space with link and motor outputs.
Around it: P on the link angle, D on a chosen velocity, and the continuous observer filter
of :func:`dob_common.qfilter.observer_ss` fed with a chosen velocity. The eigenvalues
over the link-inertia range tell which signal choice is stable; the controller deploys the
choice as :data:`dob_common.dob.CHOSEN_PD_VELOCITY` / ``CHOSEN_DOB_VELOCITY``.
:func:`disturbance_response` is the independent linear prediction of the experiments
(:mod:`dob_tools.analysis.predictions`). Offline only (python-control); moved here from
``dob_controller`` so that the controller package holds only what runs in the loop.

"""

# dob_tools/loop_analysis.py - eigenvalues of the signal choice for PD + DOB on flexible joints.

import dataclasses
import itertools

import control
from dob_common import paper
from dob_common.dob import CHOSEN_DOB_VELOCITY, CHOSEN_PD_VELOCITY, VELOCITY_SOURCES
from dob_common.qfilter import observer_ss, QFilter
import numpy as np

__all__ = [
    'JointModel', 'PAPER_JOINTS', 'VELOCITY_SOURCES', 'CHOSEN_PD_VELOCITY',
    'CHOSEN_DOB_VELOCITY', 'paper_filters', 'binomial_312', 'two_mass_ss', 'nominal_ss',
    'closed_loop_matrix', 'closed_loop_eigenvalues', 'link_inertia_grid',
    'max_real_part_over_range', 'signal_choice_rows', 'signal_choice_table',
    'disturbance_response',
]

_OUT = {'link': 1, 'motor': 3}   # index of the velocity in the state (q, qd, q_M, qd_M)


@dataclasses.dataclass(frozen=True)
class JointModel:
    """Parameters of one flexible joint, Tables B-I and C-I, and its link-inertia law.

    Parameters
    ----------
    name : str
        Joint label.
    K_f : float > 0
        Shaft stiffness [N m/rad].
    B, B_M : float >= 0
        Link and rotor viscous friction [N m s/rad].
    J_M : float > 0
        Rotor inertia referred to the joint [kg m^2].
    J_n : float > 0
        Nominal inertia of the DOB [kg m^2].
    kp, kd : float >= 0
        PD gains, Table B-I [N m/rad], [N m s/rad].
    j_base, j_cos : float
        Link inertia ``J = j_base + j_cos cos q2`` at zero payload [kg m^2].
    p_base, p_cos : float
        Payload terms: ``J += m_p (p_base + p_cos cos q2)`` [m^2].

    """

    name: str
    K_f: float
    B: float
    B_M: float
    J_M: float
    J_n: float
    kp: float
    kd: float
    j_base: float
    j_cos: float = 0.0
    p_base: float = 0.0
    p_cos: float = 0.0

    @property
    def B_n(self):
        """Nominal damping ``B + B_M``: the low-frequency limit of eq. (20) [N m s/rad]."""
        return self.B + self.B_M

    def link_inertia(self, q2, payload=0.0):
        """Return the link inertia ``J(q2, m_p)`` [kg m^2] (array_like inputs broadcast)."""
        c = np.cos(q2)
        return self.j_base + self.j_cos * c + payload * (self.p_base + self.p_cos * c)


def _paper_joints():
    """Return the paper's joints from :mod:`dob_common.paper` (Tables A-1, B-I, C-I)."""
    law = paper.two_link_inertia()
    out = []
    for name in paper.JOINTS:
        c1, b1 = paper.TABLE_C1[name], paper.TABLE_B1[name]
        j_base, j_cos, p_base, p_cos = law[name]
        out.append(JointModel(name, K_f=c1['K_f'], B=c1['B'], B_M=c1['B_M'], J_M=c1['J_M'],
                              J_n=c1['J_n'], kp=b1['kp'], kd=b1['kd'], j_base=j_base,
                              j_cos=j_cos, p_base=p_base, p_cos=p_cos))
    return tuple(out)


#: The paper's two joints (App. A-C, typo-fixed App. A, see :mod:`dob_common.paper`):
#: J11 = 100.02 + 50 cos q2 + m_p (l1^2 + l2^2 + 2 l1 l2 cos q2), J22 = 22.5 + m_p l2^2.
PAPER_JOINTS = _paper_joints()


def binomial_312(wc):
    r"""Return the binomial filter of class ``(n, k, q) = (3, 1, 2)`` with cutoff ``wc``.

    .. math:: Q_b(s) = 1 - \frac{s^3}{(s + \omega_c)^3}
              = \frac{3\omega_c s^2 + 3\omega_c^2 s + \omega_c^3}{(s + \omega_c)^3}.

    Parameters
    ----------
    wc : float > 0
        Cutoff [rad/s].

    Returns
    -------
    QFilter

    """
    return QFilter(*paper.binomial_filter(3, 1, 2, wc), name=f'binomial wc={wc:g}')


def paper_filters():
    """Return ``{'optimal': (Q_opt1, Q_opt2), 'binomial': (Q_b1, Q_b2)}``, eqs. (25)-(26).

    The binomial cutoffs are ``a_2/3`` of the optimal filters (8.2/3 and 6.2/3 rad/s,
    :data:`dob_common.paper.BINOMIAL_CUTOFF`).

    """
    opt = tuple(QFilter(*paper.Q_OPT[j], name=f'Q_opt{i + 1}')
                for i, j in enumerate(paper.JOINTS))
    return {'optimal': opt,
            'binomial': tuple(binomial_312(paper.BINOMIAL_CUTOFF[j]) for j in paper.JOINTS)}


def two_mass_ss(J, J_M, K_f, B, B_M):
    r"""Return ``(A, B, C, D)`` of the two-mass joint of eq. (19), state ``(q, qd, q_M, qd_M)``.

    .. math:: J_M \ddot q_M + B_M \dot q_M = \tau_M - K_f (q_M - q), \quad
              J \ddot q + B \dot q = K_f (q_M - q).

    Input ``tau_M`` [N m]; outputs all four states (``C = I``). From ``tau_M`` to ``q``
    this is eq. (20) with :math:`a_{G2} = J_M B + J B_M`.

    Notes
    -----
    The paper's eq. (20) has two typos (:math:`a_{G2}`, :math:`b_{G0}`); the reasons are in
    :mod:`dob_common.paper` (item 4), eq. (20) itself in
    :func:`dob_common.plant.joint.flexible_joint_tf`.

    """
    A = np.array([[0.0, 1.0, 0.0, 0.0],
                  [-K_f / J, -B / J, K_f / J, 0.0],
                  [0.0, 0.0, 0.0, 1.0],
                  [K_f / J_M, 0.0, -K_f / J_M, -B_M / J_M]])
    Bm = np.array([[0.0], [0.0], [0.0], [1.0 / J_M]])
    return A, Bm, np.eye(4), np.zeros((4, 1))


def nominal_ss(J_n, B_n):
    """Return the rigid nominal plant ``P_n = 1/(J_n s^2 + B_n s)`` of eq. (18) as a state space.

    State ``(q, qd, q, qd)`` padded to the two-mass layout (link and motor outputs equal), so
    :func:`closed_loop_matrix` accepts either plant; the duplicate states are not used.

    """
    A = np.zeros((4, 4))
    A[0, 1] = 1.0
    A[1, 1] = -B_n / J_n
    A[2, 3] = 1.0
    A[3, 3] = -B_n / J_n
    Bm = np.array([[0.0], [1.0 / J_n], [0.0], [1.0 / J_n]])
    return A, Bm, np.eye(4), np.zeros((4, 1))


def closed_loop_matrix(plant, kp, kd, qfilter=None, j_n=1.0, b_n=0.0,
                       pd_velocity='motor', dob_velocity='motor'):
    r"""Return the state matrix of plant + PD + (optionally) the continuous DOB, ``r = 0``.

    .. math:: \tau_M = -K_p q - K_d v_{PD} + \hat\tau_d, \quad
              \hat\tau_d = Q\,\tau_M - Q\,(J_n s + B_n)\,v_{DOB}.

    Parameters
    ----------
    plant : tuple
        ``(A, B, C, D)`` with state/outputs ``(q, qd, q_M, qd_M)``, e.g. :func:`two_mass_ss`.
    kp, kd : float
        PD gains.
    qfilter : QFilter or None
        ``None``: PD only.
    j_n, b_n : float
        Nominal model of the observer.
    pd_velocity, dob_velocity : {'link', 'motor'}
        Velocity fed to the D term and to the observer.

    Returns
    -------
    ndarray
        Closed-loop state matrix, state ``(plant, observer)``.

    """
    Ap, Bp = plant[0], plant[1]
    K = np.zeros((1, Ap.shape[0]))
    K[0, 0] = -kp
    K[0, _OUT[pd_velocity]] -= kd
    if qfilter is None:
        return Ap + Bp @ K
    Af, Bf, Cf, Df = observer_ss(qfilter, None, j_n, b_n)
    sel = np.zeros((1, Ap.shape[0]))
    sel[0, _OUT[dob_velocity]] = 1.0
    # tau = K x + Cf xf + Df_w v + Df_t tau  ->  tau = (K x + Df_w v + Cf xf)/(1 - Df_t)
    g = 1.0 / (1.0 - Df[0, 1])
    Tx = g * (K + Df[0, 0] * sel)
    Tf = g * Cf
    top = np.hstack([Ap + Bp @ Tx, Bp @ Tf])
    bot = np.hstack([Bf[:, :1] @ sel + Bf[:, 1:] @ Tx, Af + Bf[:, 1:] @ Tf])
    return np.vstack([top, bot])


def closed_loop_eigenvalues(joint, J, qfilter=None, pd_velocity='motor',
                            dob_velocity='motor'):
    """Return the closed-loop eigenvalues of ``joint`` (a :class:`JointModel`) at inertia ``J``."""
    plant = two_mass_ss(J, joint.J_M, joint.K_f, joint.B, joint.B_M)
    A = closed_loop_matrix(plant, joint.kp, joint.kd, qfilter, joint.J_n, joint.B_n,
                           pd_velocity, dob_velocity)
    return np.linalg.eigvals(A)


def link_inertia_grid(joint, payloads=(0.0, 5.0, 10.0, 15.0, 20.0), n_angles=72):
    """Return the sorted unique link inertias over payloads [kg] and ``q2`` in ``[0, 2 pi)``."""
    q2 = np.linspace(0.0, 2.0 * np.pi, n_angles, endpoint=False)
    J = joint.link_inertia(q2[None, :], np.asarray(payloads, dtype=float)[:, None])
    return np.unique(np.round(J.ravel(), 9))


def max_real_part_over_range(joint, qfilter=None, pd_velocity='motor', dob_velocity='motor',
                             inertias=None):
    """Return ``(max Re(eig), J at the max, damping ratio of that eigenvalue)`` over inertias."""
    inertias = link_inertia_grid(joint) if inertias is None else inertias
    worst = (-np.inf, np.nan, np.nan)
    for J in inertias:
        eig = closed_loop_eigenvalues(joint, J, qfilter, pd_velocity, dob_velocity)
        i = int(np.argmax(eig.real))
        if eig[i].real > worst[0]:
            zeta = -eig[i].real / max(abs(eig[i]), 1e-300)
            worst = (float(eig[i].real), float(J), float(zeta))
    return worst


def signal_choice_rows(joints=PAPER_JOINTS, filters=None):
    """Return one row per (joint, filter, D velocity, DOB velocity) with the worst eigenvalue.

    Parameters
    ----------
    joints : sequence of JointModel
        Joints to analyse (default: the paper's two).
    filters : dict of str -> sequence of QFilter, optional
        Filter sets, one filter per joint; default :func:`paper_filters` plus ``'none'``
        (PD only).

    Returns
    -------
    list of dict
        Keys ``joint, filter, pd_velocity, dob_velocity, max_real, J_worst, zeta_worst,
        stable`` (``dob_velocity`` is ``'-'`` without DOB).

    """
    filters = dict(paper_filters() if filters is None else filters)
    rows = []
    for j_idx, joint in enumerate(joints):
        inertias = link_inertia_grid(joint)
        for pd_v in VELOCITY_SOURCES:
            re, J, z = max_real_part_over_range(joint, None, pd_v, 'motor', inertias)
            rows.append({'joint': joint.name, 'filter': 'none', 'pd_velocity': pd_v,
                         'dob_velocity': '-', 'max_real': re, 'J_worst': J,
                         'zeta_worst': z, 'stable': re < 0.0})
        for (fname, fset), pd_v, dob_v in itertools.product(
                filters.items(), VELOCITY_SOURCES, VELOCITY_SOURCES):
            re, J, z = max_real_part_over_range(joint, fset[j_idx], pd_v, dob_v, inertias)
            rows.append({'joint': joint.name, 'filter': fname, 'pd_velocity': pd_v,
                         'dob_velocity': dob_v, 'max_real': re, 'J_worst': J,
                         'zeta_worst': z, 'stable': re < 0.0})
    return rows


def signal_choice_table(rows=None):
    """Return :func:`signal_choice_rows` as a printable text table."""
    rows = signal_choice_rows() if rows is None else rows
    lines = ['joint   filter    D on    DOB on  max Re(eig) [1/s]  at J [kg m^2]  zeta  stable',
             '-' * 80]
    for r in rows:
        lines.append(f"{r['joint']:<7} {r['filter']:<9} {r['pd_velocity']:<7} "
                     f"{r['dob_velocity']:<7} {r['max_real']:>17.4f}  {r['J_worst']:>13.2f}"
                     f"  {r['zeta_worst']:>5.3f}  {'yes' if r['stable'] else 'NO'}")
    return '\n'.join(lines)


def disturbance_response(joint, J, qfilter=None, side='link', pd_velocity=CHOSEN_PD_VELOCITY,
                         dob_velocity=CHOSEN_DOB_VELOCITY, b_n=None):
    r"""Return the linear closed loop from an external torque to the tracking error ``-q``.

    The loop of :func:`closed_loop_matrix` (two-mass joint at link inertia ``J``, PD, the
    continuous observer) with the external torque added at the link side
    (:math:`J \ddot q + \dots = K_f (q_M - q) + d`) or at the motor side
    (:math:`J_M \ddot q_M + \dots = \tau_M + d - K_f (q_M - q)`). The observer only sees
    the torque it commanded, so at the link side it learns ``d`` only through the shaft. This is
    the independent linear prediction of the Figs. 10-11 experiments (``r = 0``).

    Parameters
    ----------
    joint : JointModel
        The joint (gains, nominal model, shaft).
    J : float > 0
        Link inertia [kg m^2].
    qfilter : QFilter or None
        ``None``: PD only.
    side : {'link', 'motor'}
        Where the external torque enters.
    pd_velocity, dob_velocity : {'link', 'motor'}
        Velocity fed to the D term and to the observer.
    b_n : float, optional
        Nominal damping of the observer [N m s/rad]; default ``joint.B_n`` (``B + B_M``).

    Returns
    -------
    control.StateSpace
        From ``d`` [N m] to ``e = r - q`` [rad].

    """
    if side not in ('link', 'motor'):
        raise ValueError(f"side must be 'link' or 'motor', got {side!r}")
    plant = two_mass_ss(J, joint.J_M, joint.K_f, joint.B, joint.B_M)
    A = closed_loop_matrix(plant, joint.kp, joint.kd, qfilter, joint.J_n,
                           joint.B_n if b_n is None else b_n, pd_velocity, dob_velocity)
    n = A.shape[0]
    Bd = np.zeros((n, 1))
    if side == 'link':
        Bd[1, 0] = 1.0 / J
    else:
        Bd[3, 0] = 1.0 / joint.J_M
    C = np.zeros((1, n))
    C[0, 0] = -1.0
    return control.ss(A, Bd, C, np.zeros((1, 1)))
