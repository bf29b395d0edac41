# dob_tools/identify/fit.py - nominal model, measured perturbation, W_U, E(w), W_Q, spec
r"""From measured frequency responses to a design spec.

The plant models fitted to the measured responses are :mod:`dob_tools.identify.model_fit`.

The multiplicative perturbation of the paper, :math:`\Delta = P/P_n - 1` with
:math:`P_n = 1/(J_n s^2 + B_n s)` of eq. (18) and ``P`` the measured torque -> link angle
response, is computed twice: *as measured* and with the fitted gravity stiffness taken out
(:math:`P^{-1} - k_g`), because the DOB treats gravity as the disturbance it rejects - a
negative :math:`k_g` makes ``P`` unstable and :math:`|\Delta(0)| \ge 1`, which no weight of the
paper's form can bound while (11) holds. :func:`fit_wu` fits a stable, minimum-phase
:math:`W_U` of chosen order above the envelope over every condition (measured lines and the
fitted models in between) with a margin and reports the worst over-bound (the smallest
:math:`|W_U|/|\Delta|`) and where. :func:`design_spec_from_identification` writes the result
in the designer's spec format (:mod:`dob_tools.design.spec`).
"""

from dob_common.plant.joint import loop_tf
import numpy as np
from scipy import optimize

from dob_tools.design._lti import freqresp
from dob_tools.design.weights import check_wq, e_function, suggest_wq

__all__ = ['delta', 'fit_wu', 'wu_tf', 'bound_report', 'choose_nominal',
           'spec_from_identification', 'suggest_joint_wq']


def delta(g_q, w, J_n, B_n, k_g=None):
    r"""Return :math:`\Delta = P/P_n - 1` of a link-angle response (``k_g``: taken out)."""
    s = 1j * np.asarray(w, dtype=float)
    g = np.asarray(g_q)
    if k_g is not None:
        g = 1.0 / (1.0 / g - k_g)
    return g * (J_n * s ** 2 + B_n * s) - 1.0


def wu_tf(x, order):
    """Return ``(num, den)`` of the stable, minimum-phase weight for parameters ``x``.

    ``order`` second-order sections (or a first-order one when odd), each
    ``(s^2 + 2 z_n w_n s + w_n^2)/(s^2 + 2 z_d w_d s + w_d^2)`` with positive ``w, z``
    (logarithms in ``x``), times a gain ``exp(x[0])``.
    """
    num, den = np.array([np.exp(x[0])]), np.array([1.0])
    k = 1
    for _ in range(order // 2):
        wn, zn, wd, zd = np.exp(x[k:k + 4])
        num = np.polymul(num, [1.0, 2 * zn * wn, wn ** 2])
        den = np.polymul(den, [1.0, 2 * zd * wd, wd ** 2])
        k += 4
    if order % 2:
        wn, wd = np.exp(x[k:k + 2])
        num = np.polymul(num, [1.0, wn])
        den = np.polymul(den, [1.0, wd])
    # normalise: each section is w_n^2/w_d^2 at DC; the gain carries it
    return num, den


def _wu_logmag(x, order, w):
    r"""Return :math:`\log|W_U(j\omega)|` of :func:`wu_tf` and its Jacobian in ``x``.

    Per section ``p = s^2 + 2 z w_0 s + w_0^2`` (``w_0 = e^a``, ``z = e^b``):
    :math:`\partial_a \log|p| = \mathrm{Re}((2 z w_0 s + 2 w_0^2)/p)`,
    :math:`\partial_b \log|p| = \mathrm{Re}(2 z w_0 s/p)`; first order ``s + w_0``:
    :math:`\partial_a \log|p| = \mathrm{Re}(w_0/p)`. Exact, so SLSQP needs no finite
    differences (the fit was the slowest step from bags to spec with them).
    """
    s = 1j * np.asarray(w, dtype=float)
    x = np.clip(np.asarray(x, dtype=float), -50.0, 50.0)     # exp stays finite
    val = np.full(s.shape, x[0])
    jac = np.zeros((s.size, x.size))
    jac[:, 0] = 1.0
    k = 1
    for _ in range(order // 2):
        for sign, (a, b) in ((1.0, (k, k + 1)), (-1.0, (k + 2, k + 3))):
            w0, z = np.exp(x[a]), np.exp(x[b])
            p = s * s + 2 * z * w0 * s + w0 * w0
            val += sign * np.log(np.abs(p))
            jac[:, a] = sign * np.real((2 * z * w0 * s + 2 * w0 * w0) / p)
            jac[:, b] = sign * np.real(2 * z * w0 * s / p)
        k += 4
    if order % 2:
        for sign, a in ((1.0, k), (-1.0, k + 1)):
            w0 = np.exp(x[a])
            p = s + w0
            val += sign * np.log(np.abs(p))
            jac[:, a] = sign * np.real(w0 / p)
    return val, jac


def fit_wu(w, envelope, order=4, margin=0.1, x0=None):
    r"""Fit a stable, minimum-phase ``W_U`` of ``order`` above ``envelope`` with a margin.

    Minimises the mean log excess :math:`\log|W_U| - \log(\mathrm{env} (1 + m))` subject to
    it being >= 0 at every frequency (SLSQP with the exact gradients of
    :func:`_wu_logmag`), then raises the gain so the bound holds on the grid exactly.

    Parameters
    ----------
    w, envelope : ndarray
        Grid [rad/s] and ``max |Delta|`` over the conditions there.
    order : int >= 1
        Order of ``W_U`` (equal numerator and denominator degree).
    margin : float >= 0
        Relative margin above the envelope.
    x0 : ndarray, optional
        Start parameters of :func:`wu_tf` (default: corners spread up to the peak).

    Returns
    -------
    num, den : ndarray

    """
    w = np.asarray(w, dtype=float)
    lt = np.log(np.asarray(envelope, dtype=float) * (1.0 + margin))
    if x0 is None:
        k_peak = int(np.argmax(envelope))
        x = [float(np.log(max(envelope[0], 1e-4) * (1 + margin)))]
        corners = np.geomspace(max(w[0] * 2, 0.05 * w[k_peak]), w[k_peak], max(order // 2, 1))
        for c in corners[:order // 2]:
            x += [np.log(c * 0.5), np.log(0.7), np.log(c), np.log(0.3)]
        if order % 2:
            x += [np.log(w[k_peak]), np.log(w[k_peak] * 0.5)]
        x0 = np.array(x)

    def logmag(x):
        return _wu_logmag(x, order, w)[0]

    def objective(x):
        v, j = _wu_logmag(x, order, w)
        return float(np.mean(v - lt)), j.mean(axis=0)

    cons = [{'type': 'ineq', 'fun': lambda x: logmag(x) - lt,
             'jac': lambda x: _wu_logmag(x, order, w)[1]}]
    best = None
    for start in (x0, x0 + 0.3, x0 - 0.3):
        res = optimize.minimize(objective, start, jac=True, method='SLSQP', constraints=cons,
                                options={'maxiter': 400})
        x = np.clip(res.x, -50.0, 50.0)
        x[0] += max(0.0, float(np.max(lt - logmag(x))))
        score = float(np.mean(logmag(x) - lt))
        if best is None or score < best[0]:
            best = (score, x)
    return wu_tf(best[1], order)


def bound_report(wu, w, deltas):
    """Return the worst over-bound ``min |W_U|/|Delta|`` (< 1: not bounded) and where.

    ``deltas`` maps a condition label to ``|Delta|`` on ``w``.
    """
    mag = np.abs(freqresp(wu[0], wu[1], w))
    worst = (np.inf, None, None)
    for label, d in deltas.items():
        r = mag / np.maximum(np.abs(d), 1e-300)
        k = int(np.argmin(r))
        if r[k] < worst[0]:
            worst = (float(r[k]), float(w[k]), label)
    return {'ratio': worst[0], 'w': worst[1], 'condition': worst[2],
            'bounded': bool(worst[0] >= 1.0)}


def choose_nominal(j_totals, b_totals):
    """Return ``(J_n, B_n)``: the J_n minimising ``max |J/J_n - 1|``-type spread, median B.

    ``J_n = 2 J_min J_max / (J_min + J_max)`` balances ``J_n/J_min - 1 = 1 - J_n/J_max``,
    the high-frequency side of ``Delta`` below the resonance over the measured range.
    """
    jmin, jmax = float(np.min(j_totals)), float(np.max(j_totals))
    return 2.0 * jmin * jmax / (jmin + jmax), float(np.median(b_totals))


def _lst(a):
    return [float(v) for v in np.asarray(a, dtype=float)]


def spec_from_identification(joints, grid=None, margin=0.02, source=''):
    """Return a design-spec mapping in the designer's format (:mod:`dob_tools.design.spec`).

    Parameters
    ----------
    joints : list of dict
        Per joint: ``name``, ``J_n``, ``B_n``, ``kp``, ``kd``, ``fits`` (list of
        :class:`JointFit` over the conditions), ``W_U`` and ``W_Q`` ``(num, den)``,
        ``structure`` ``(n, k, q)``, optional ``pd_velocity`` / ``dob_velocity``.
    grid : dict, optional
        ``{lo, hi, points}`` of the designer.
    margin : float
        The designer's margin.
    source : str
        Provenance text.

    """
    grid = grid or {'lo': 1.0e-2, 'hi': 1000.0, 'points': 3000}
    out = {'source': source, 'design': {'grid': grid, 'margin': float(margin)}, 'joints': {}}
    for j in joints:
        fits = j['fits']

        def rng(key):
            vals = [float(f[key]) for f in fits]
            lo, hi = min(vals), max(vals)
            return lo if hi - lo <= 1e-9 * max(abs(hi), 1.0) else [lo, hi]

        n, k, q = j.get('structure', (3, 1, 2))
        out['joints'][j['name']] = {
            'nominal': {'J_n': float(j['J_n']), 'B_n': float(j['B_n'])},
            'plant': {'J': rng('J'), 'K_f': rng('K_f'), 'B': rng('B'), 'B_M': rng('B_M'),
                      'J_M': rng('J_M')},
            'controller': {'kp': float(j['kp']), 'kd': float(j['kd']),
                           'pd_velocity': j.get('pd_velocity', 'motor'),
                           'dob_velocity': j.get('dob_velocity', 'motor')},
            'structure': {'n': int(n), 'k': int(k), 'q': int(q)},
            'weights': {'W_U': {'num': _lst(j['W_U'][0]), 'den': _lst(j['W_U'][1])},
                        'W_Q': {'num': _lst(j['W_Q'][0]), 'den': _lst(j['W_Q'][1])},
                        'W_C': {'lambda': 1.0e-3}},
            'binomial_cutoff': 'max'}
    return out


def suggest_joint_wq(w, wu, J_n, B_n, kp, kd, margin=0.05):
    """Return ``(E(w), W_Q)``: the paper's E of (10) for ``W_U`` and a W_Q satisfying (12).

    Raises ``ValueError`` when E <= 0 somewhere ((11) fails: no W_Q exists).
    """
    loop = loop_tf(J_n, B_n, kp, kd)
    e_vals = e_function(w, wu, loop)
    wq = suggest_wq(w, e_vals, margin=margin)
    ratio, _ = check_wq(w, wq, e_vals)
    return e_vals, wq, ratio
