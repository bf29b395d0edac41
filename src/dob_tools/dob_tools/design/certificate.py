# dob_tools/design/certificate.py - robust-stability certificate of a Q-filter
r"""Certificate of a Q-filter against Yun & Su 2014, eqs. (3)-(5), (10)-(13) and the family.

Each condition is reported with ``holds``, ``peak`` (the quantity that must stay below 1),
``margin = 1 - peak`` and the frequency ``w`` [rad/s] where it is tightest (``inf``: the
supremum is the high-frequency limit).  Nothing is assumed from the paper: the given
weights are evaluated as they are.

Two closed loops are evaluated on every member of the plant family of eq. (19)/(20):

- ``family_closed_loop``: the loop *as deployed* by ``dob_controller`` - P on the link angle,
  D and the observer on the velocities named by the spec (``pd_velocity``,
  ``dob_velocity``; default :data:`dob_tools.loop_analysis.CHOSEN_PD_VELOCITY` /
  ``CHOSEN_DOB_VELOCITY``, the motor velocity), computed with
  :func:`dob_tools.loop_analysis.closed_loop_matrix`.  It **counts for CERTIFIED**.
- ``family_closed_loop_paper``: the paper's loop of eq. (3), ``C = K_p + K_d s`` on the link
  angle and the observer on the link angle.  Informative only: it counts for nothing (with
  Table C-I it is unstable for every filter, the shaft mode at the lightest link).

``CERTIFIED`` = nominal stability, (5), (11), (12), (13) and the deployed family loop;
``model_valid`` = (4), i.e. whether ``W_U`` bounds the family's ``Delta``.
"""

from dataclasses import dataclass

from dob_common.dob import CHOSEN_DOB_VELOCITY, CHOSEN_PD_VELOCITY
from dob_common.plant.joint import flexible_joint_tf
from dob_common.qfilter import QFilter
import numpy as np

from dob_tools.design._lti import freqresp, hinf_norm, max_real_pole, series, trim
from dob_tools.design.weights import check_wq
from dob_tools.loop_analysis import closed_loop_matrix, two_mass_ss

__all__ = ['JointContext', 'certify', 'deployed_family_worst', 'velocity_label',
           'condition_title', 'low_frequency_sensitivity', 'format_certificate',
           'PAPER_CONDITIONS', 'DEPLOYED_CONDITIONS', 'CERTIFYING_CONDITIONS', 'MODEL_CONDITIONS',
           'INFORMATIVE_CONDITIONS']

#: Conditions of the paper evaluated on the nominal loop; they count for CERTIFIED.
PAPER_CONDITIONS = ('nominal_stability', 'eq5', 'eq11', 'eq12', 'eq13')
#: Family closed loop with the signals the controller uses; counts for CERTIFIED.
DEPLOYED_CONDITIONS = ('family_closed_loop',)
#: Everything CERTIFIED is decided on.
CERTIFYING_CONDITIONS = PAPER_CONDITIONS + DEPLOYED_CONDITIONS
#: Model checks: do the given weights describe the family? They decide ``model_valid``.
MODEL_CONDITIONS = ('eq4',)
#: Reported, never decisive: the paper's link-velocity loop of eq. (3) on the family.
INFORMATIVE_CONDITIONS = ('family_closed_loop_paper',)

_TITLES = {
    'nominal_stability': 'nominal closed loop with DOB stable (poles of N and 1+L)',
    'eq4': '(4)  |Delta| <= |W_U| over the plant family',
    'eq5': '(5)  ||W_U T||inf < 1, T = (L+Q)/(1+L) of (3)',
    'eq11': '(11) T0 stable and ||W_U T0||inf < 1 (PD loop alone)',
    'eq12': '(12) |W_Q^-1| < E(w) for all w',
    'eq13': '(13) ||W_Q Q||inf < 1',
    'family_closed_loop': 'closed loop as deployed ({}), every family member',
    'family_closed_loop_paper': "closed loop, paper's PD on link velocity (DOB on link angle, "
                                'eq. (3)), every family member',
}


def velocity_label(pd_velocity, dob_velocity):
    """Return e.g. ``'D and DOB on motor velocity'`` for the two velocity sources."""
    if pd_velocity == dob_velocity:
        return f'D and DOB on {pd_velocity} velocity'
    return f'D on {pd_velocity} velocity, DOB on {dob_velocity} velocity'


@dataclass
class JointContext:
    """Everything the certificate of one joint needs.

    Attributes
    ----------
    name : str
        Joint name.
    loop : tuple
        ``(num, den)`` of ``L = P_n C``.
    nominal : tuple
        ``(J_n, B_n)``.
    kp, kd : float
        PD gains.
    wu, wq : tuple
        ``(num, den)`` of ``W_U`` and ``W_Q``.
    members : list of dict
        Plant family (:func:`.plant.family_members`).
    w : ndarray
        Frequency grid [rad/s].
    delta_max : ndarray
        Family maximum of ``|Delta|`` on ``w``.
    e_vals : ndarray
        ``E(w)`` of (10) on ``w``.
    pd_velocity, dob_velocity : {'motor', 'link'}
        Velocity fed to the D term and to the observer in the deployed loop (default the
        ``dob_tools.loop_analysis.CHOSEN_*`` constants).
    """

    name: str
    loop: tuple
    nominal: tuple
    kp: float
    kd: float
    wu: tuple
    wq: tuple
    members: list
    w: np.ndarray
    delta_max: np.ndarray
    e_vals: np.ndarray
    pd_velocity: str = CHOSEN_PD_VELOCITY
    dob_velocity: str = CHOSEN_DOB_VELOCITY


def _cond(peak, w, extra=None):
    out = {'holds': bool(np.isfinite(peak) and peak < 1.0), 'peak': float(peak),
           'margin': float(1.0 - peak), 'w': float(w)}
    if extra:
        out.update(extra)
    return out


def _family_poly(member, num, den, J_n, B_n, kp, kd):
    """Return the closed-loop characteristic polynomial with plant ``member`` and DOB.

    With ``tau (1 - Q) = C (r - y) - Q P_n^{-1} y`` and ``y = G tau``:
    ``(N - M) d_G + C n_G N + M n_G d_n`` with ``G = n_G/d_G`` and ``P_n = 1/d_n``.
    """
    n_g, d_g = flexible_joint_tf(**member)
    c_poly = np.array([kd, kp])
    d_n = np.array([J_n, B_n, 0.0])
    nm = np.polysub(den, np.r_[np.zeros(len(den) - len(num)), num])
    return trim(np.polyadd(np.polyadd(np.polymul(nm, d_g),
                                      np.polymul(np.polymul(c_poly, n_g), den)),
                           np.polymul(np.polymul(num, n_g), d_n)))


def deployed_family_worst(members, num, den, J_n, B_n, kp, kd, pd_velocity=CHOSEN_PD_VELOCITY,
                          dob_velocity=CHOSEN_DOB_VELOCITY):
    """Return ``(max Re(eig), member)`` of the deployed loop over the plant family.

    Parameters
    ----------
    members : list of dict
        Family members ``{K_f, B, B_M, J_M, J}`` (:func:`.plant.family_members`).
    num, den : array_like or None
        ``Q`` of the observer; ``num = None``: PD only.
    J_n, B_n : float
        Nominal model of the observer [kg m^2], [N m s/rad].
    kp, kd : float
        PD gains; P acts on the link angle.
    pd_velocity, dob_velocity : {'motor', 'link'}
        Velocity fed to the D term and to the observer.

    Returns
    -------
    worst : float
        Largest real part of the closed-loop eigenvalues [1/s] (< 0: stable).
    member : dict
        The family member where it occurs.

    Notes
    -----
    Each member is :func:`dob_tools.loop_analysis.two_mass_ss` with its own ``K_f, B,
    B_M, J_M, J``; the loop is :func:`dob_tools.loop_analysis.closed_loop_matrix`
    with the spec's ``J_n, B_n`` (not re-derived here).
    """
    qf = None if num is None else QFilter(list(trim(num)), list(trim(den)))
    out = (-np.inf, None)
    for m in members:
        plant = two_mass_ss(m['J'], m['J_M'], m['K_f'], m['B'], m['B_M'])
        A = closed_loop_matrix(plant, kp, kd, qf, J_n, B_n, pd_velocity, dob_velocity)
        re = float(np.max(np.linalg.eigvals(A).real))
        if re > out[0]:
            out = (re, m)
    return out


def _family_cond(worst, member, extra=None):
    out = {'holds': bool(worst < 0.0), 'peak': float('nan'), 'margin': float(-worst),
           'w': float('nan'), 'max_real_pole': float(worst),
           'worst_member': {k: float(v) for k, v in member.items()}}
    if extra:
        out.update(extra)
    return out


def certify(ctx, num, den):
    """Return the certificate of ``Q = num/den`` for joint ``ctx`` (a :class:`JointContext`).

    Returns
    -------
    dict
        ``conditions`` (one entry per key of :data:`CERTIFYING_CONDITIONS`,
        :data:`MODEL_CONDITIONS`, :data:`INFORMATIVE_CONDITIONS`), ``certified`` (all of
        :data:`CERTIFYING_CONDITIONS` hold: the paper conditions and the family closed
        loop *as deployed*; the paper's link-velocity loop does not count) and
        ``model_valid`` (all of :data:`MODEL_CONDITIONS` hold).
    """
    num, den = trim(num), trim(den)
    nl, dl = trim(ctx.loop[0]), trim(ctx.loop[1])
    char0 = trim(np.polyadd(dl, nl))
    out = {}
    worst = max(max_real_pole(den), max_real_pole(char0))
    out['nominal_stability'] = {'holds': bool(worst < 0.0), 'peak': float('nan'),
                                'margin': float(-worst), 'w': float('nan'),
                                'max_real_pole': float(worst)}
    ratio = ctx.delta_max / np.abs(freqresp(ctx.wu[0], ctx.wu[1], ctx.w))
    i = int(np.argmax(ratio))
    out['eq4'] = _cond(ratio[i], ctx.w[i])
    t0_num, t0_den = nl, char0
    peak, wpk = hinf_norm(*series(ctx.wu, (t0_num, t0_den)))
    stable0 = max_real_pole(char0) < 0.0
    out['eq11'] = _cond(peak if stable0 else np.inf, wpk, {'T0_stable': bool(stable0)})
    rpk, rw = check_wq(ctx.w, ctx.wq, ctx.e_vals)
    out['eq12'] = _cond(rpk, rw, {'min_E': float(np.min(ctx.e_vals))})
    out['eq13'] = _cond(*hinf_norm(*series(ctx.wq, (num, den))))
    t_num = np.polyadd(np.polymul(nl, den), np.polymul(num, dl))
    t_den = np.polymul(den, char0)
    out['eq5'] = _cond(*hinf_norm(*series(ctx.wu, (t_num, t_den))))
    J_n, B_n = ctx.nominal
    fam = [(max_real_pole(_family_poly(m, num, den, J_n, B_n, ctx.kp, ctx.kd)), m)
           for m in ctx.members]
    out['family_closed_loop_paper'] = _family_cond(*max(fam, key=lambda x: x[0]),
                                                   {'pd_velocity': 'link',
                                                    'dob_velocity': 'link'})
    out['family_closed_loop'] = _family_cond(
        *deployed_family_worst(ctx.members, num, den, J_n, B_n, ctx.kp, ctx.kd,
                               ctx.pd_velocity, ctx.dob_velocity),
        {'pd_velocity': ctx.pd_velocity, 'dob_velocity': ctx.dob_velocity})
    certified = all(out[k]['holds'] for k in CERTIFYING_CONDITIONS)
    model_ok = all(out[k]['holds'] for k in MODEL_CONDITIONS)
    return {'conditions': out, 'certified': bool(certified), 'model_valid': bool(model_ok)}


def low_frequency_sensitivity(num, den):
    r"""Return ``(order, gain)``: :math:`|S_{DOB}(j\omega)| \approx \mathrm{gain}\,\omega^{order}`.

    ``S_DOB = (N - M)/N``; ``order = q + 1`` and ``gain = |r_{q+1}/a_0|``.
    """
    num, den = trim(num), trim(den)
    nm = np.polysub(den, np.r_[np.zeros(len(den) - len(num)), num])[::-1]
    scale = np.max(np.abs(den))
    order = int(np.flatnonzero(np.abs(nm) > 1e-10 * scale)[0])
    return order, float(abs(nm[order] / den[-1]))


def condition_title(key, cert):
    """Return the one-line title of condition ``key`` of certificate ``cert``."""
    if key == 'family_closed_loop':
        c = cert['conditions'][key]
        return _TITLES[key].format(velocity_label(c['pd_velocity'], c['dob_velocity']))
    return _TITLES[key]


def format_certificate(joint, label, cert):
    """Return the text block of one certificate (for stdout).

    CERTIFIED rests on the rows of :data:`CERTIFYING_CONDITIONS` (the paper conditions and
    the family closed loop as deployed); the paper's link-velocity loop is marked ``info``.
    """
    lines = [f'  [{joint}] {label}: '
             f"{'CERTIFIED' if cert['certified'] else 'NOT CERTIFIED'}"
             f"{'' if cert['model_valid'] else ' (model checks FAIL)'}"]
    for key in PAPER_CONDITIONS + MODEL_CONDITIONS + INFORMATIVE_CONDITIONS \
            + DEPLOYED_CONDITIONS:
        c = cert['conditions'][key]
        mark = 'ok  ' if c['holds'] else 'FAIL'
        if key in INFORMATIVE_CONDITIONS:
            mark = 'info'
        if key in ('family_closed_loop', 'family_closed_loop_paper'):
            info = (f"{'stable' if c['holds'] else 'unstable'}, worst Re = "
                    f"{c['max_real_pole']:+.4g} 1/s at J = {c['worst_member']['J']:.4g}")
        elif key == 'nominal_stability':
            info = f"max Re(pole) = {c['max_real_pole']:+.4g}"
        else:
            where = 'inf' if np.isinf(c['w']) else f"{c['w']:.4g}"
            db = 20.0 * np.log10(c['peak']) if c['peak'] > 0 and np.isfinite(c['peak']) \
                else float('inf')
            info = (f"peak {c['peak']:.6g} ({db:+.2f} dB), margin {c['margin']:+.3g} "
                    f'at w = {where} rad/s')
        lines.append(f'    {mark} {condition_title(key, cert)}: {info}')
    return '\n'.join(lines)
