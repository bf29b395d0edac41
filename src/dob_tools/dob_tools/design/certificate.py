# dob_tools/design/certificate.py - robust-stability certificate of a Q-filter
r"""Certificate of a Q-filter against Yun & Su 2014, eqs. (3)-(5), (10)-(13) and the family.

Each condition is reported with ``holds``, ``peak`` (the quantity that must stay below 1),
``margin = 1 - peak`` and the frequency ``w`` [rad/s] where it is tightest (``inf``: the
supremum is the high-frequency limit).  Nothing is assumed from the paper: the given
weights are evaluated as they are.
"""

from dataclasses import dataclass

import numpy as np

from dob_tools.design._lti import freqresp, hinf_norm, max_real_pole, series, trim
from dob_tools.design.plant import flexible_joint_tf
from dob_tools.design.weights import check_wq

__all__ = ['JointContext', 'certify', 'low_frequency_sensitivity', 'format_certificate',
           'PAPER_CONDITIONS', 'MODEL_CONDITIONS']

PAPER_CONDITIONS = ('nominal_stability', 'eq5', 'eq11', 'eq12', 'eq13')
MODEL_CONDITIONS = ('eq4', 'family_closed_loop')

_TITLES = {
    'nominal_stability': 'nominal closed loop with DOB stable (poles of N and 1+L)',
    'eq4': '(4)  |Delta| <= |W_U| over the plant family',
    'eq5': '(5)  ||W_U T||inf < 1, T = (L+Q)/(1+L) of (3)',
    'eq11': '(11) T0 stable and ||W_U T0||inf < 1 (PD loop alone)',
    'eq12': '(12) |W_Q^-1| < E(w) for all w',
    'eq13': '(13) ||W_Q Q||inf < 1',
    'family_closed_loop': 'closed loop with DOB stable for every family member, eq. (20)',
}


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


def certify(ctx, num, den):
    """Return the certificate of ``Q = num/den`` for joint ``ctx`` (dict, see module doc)."""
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
    wfam, mfam = max(fam, key=lambda x: x[0])
    out['family_closed_loop'] = {'holds': bool(wfam < 0.0), 'peak': float('nan'),
                                 'margin': float(-wfam), 'w': float('nan'),
                                 'max_real_pole': float(wfam),
                                 'worst_member': {k: float(v) for k, v in mfam.items()}}
    paper_ok = all(out[k]['holds'] for k in PAPER_CONDITIONS)
    model_ok = all(out[k]['holds'] for k in MODEL_CONDITIONS)
    return {'conditions': out, 'certified': bool(paper_ok), 'model_valid': bool(model_ok)}


def low_frequency_sensitivity(num, den):
    r"""Return ``(order, gain)``: :math:`|S_{DOB}(j\omega)| \approx \mathrm{gain}\,\omega^{order}`.

    ``S_DOB = (N - M)/N``; ``order = q + 1`` and ``gain = |r_{q+1}/a_0|``.
    """
    num, den = trim(num), trim(den)
    nm = np.polysub(den, np.r_[np.zeros(len(den) - len(num)), num])[::-1]
    scale = np.max(np.abs(den))
    order = int(np.flatnonzero(np.abs(nm) > 1e-10 * scale)[0])
    return order, float(abs(nm[order] / den[-1]))


def format_certificate(joint, label, cert):
    """Return the text block of one certificate (for stdout)."""
    lines = [f'  [{joint}] {label}: '
             f"{'CERTIFIED' if cert['certified'] else 'NOT CERTIFIED'}"
             f"{'' if cert['model_valid'] else ' (model checks FAIL)'}"]
    for key in ('nominal_stability',) + PAPER_CONDITIONS[1:] + MODEL_CONDITIONS:
        c = cert['conditions'][key]
        mark = 'ok  ' if c['holds'] else 'FAIL'
        if key in ('nominal_stability', 'family_closed_loop'):
            info = f"max Re(pole) = {c['max_real_pole']:+.4g}"
            if key == 'family_closed_loop' and not c['holds']:
                info += f" (worst J = {c['worst_member']['J']:.4g})"
        else:
            where = 'inf' if np.isinf(c['w']) else f"{c['w']:.4g}"
            db = 20.0 * np.log10(c['peak']) if c['peak'] > 0 and np.isfinite(c['peak']) \
                else float('inf')
            info = (f"peak {c['peak']:.6g} ({db:+.2f} dB), margin {c['margin']:+.3g} "
                    f'at w = {where} rad/s')
        lines.append(f'    {mark} {_TITLES[key]}: {info}')
    return '\n'.join(lines)
