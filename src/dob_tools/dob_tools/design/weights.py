# dob_tools/design/weights.py - uncertainty weight W_U, the bound E(w) and the W_Q weight
r"""Weights of Yun & Su 2014, Sec. III-C: W_U of (4), E(omega) of (10), W_Q of (12)."""

import numpy as np
from scipy.optimize import minimize

from dob_tools.design._lti import freqresp
from dob_tools.design.equaliser import equaliser_312

__all__ = ['fit_wu', 'e_function', 'check_wq', 'suggest_wq', 'scale_wq']


def _wu_poly(p):
    """Return ``(num, den)`` of ``K s (s^2 + a s + b)/((s + c)(s^2 + d s + e))``."""
    K, a, b, c, d, e = np.exp(p)
    return K * np.array([1.0, a, b, 0.0]), np.polymul([1.0, c], [1.0, d, e])


def fit_wu(w, delta_max, margin=0.05, res_freqs=()):
    r"""Fit :math:`W_U = K s (s^2 + a s + b)/((s + c)(s^2 + d s + e))` above ``delta_max``.

    Eq. (4): :math:`|\Delta(j\omega)| \le |W_U(j\omega)|`.  Minimises the mean log excess
    :math:`\log|W_U| - \log\max|\Delta|` subject to a ``margin`` above the family maximum
    at every grid point; the gain ``K`` is finally raised so the bound holds on the grid.

    Parameters
    ----------
    w : ndarray
        Frequency grid [rad/s] (include the family's resonances).
    delta_max : ndarray
        :math:`\max |\Delta(j\omega)|` over the family on ``w``.
    margin : float >= 0
        Relative margin of the bound.
    res_freqs : array_like
        Resonance frequencies [rad/s], used for the initial corner.

    Returns
    -------
    num, den : ndarray
        ``W_U``, stable and minimum phase apart from the zero at ``s = 0``.
    """
    lt = np.log(delta_max * (1.0 + margin))
    slope = delta_max[0] / w[0]
    hf = delta_max[-1]
    wr = float(np.median(res_freqs)) if len(res_freqs) else float(w[np.argmax(delta_max)])
    e = wr ** 2
    c = max(hf / slope, 1e-3 * wr)
    p0 = np.log([hf, wr, e, c, 0.2 * wr, e])

    def logmag(p):
        num, den = _wu_poly(p)
        return np.log(np.abs(freqresp(num, den, w)))

    res = minimize(lambda p: np.mean(logmag(p) - lt), p0, method='SLSQP',
                   constraints=[{'type': 'ineq', 'fun': lambda p: logmag(p) - lt}],
                   options={'maxiter': 300})
    p = res.x
    p[0] += max(0.0, float(np.max(lt - logmag(p))))
    return _wu_poly(p)


def e_function(w, wu, loop):
    r"""Return :math:`E(\omega) = |W_U^{-1}(1 + L)| - |L|`, eq. (10) (:math:`W_{UP} = W_U`)."""
    lw = freqresp(loop[0], loop[1], w)
    return np.abs(1.0 + lw) / np.abs(freqresp(wu[0], wu[1], w)) - np.abs(lw)


def check_wq(w, wq, e_vals):
    r"""Return ``(ratio_peak, w_peak)`` of :math:`|W_Q^{-1}|/E`; (12) holds iff ``ratio_peak < 1``.

    Where :math:`E \le 0` the ratio is ``inf``.
    """
    inv = 1.0 / np.abs(freqresp(wq[0], wq[1], w))
    ratio = np.where(e_vals > 0.0, inv / np.where(e_vals > 0.0, e_vals, 1.0), np.inf)
    i = int(np.argmax(ratio))
    return float(ratio[i]), float(w[i])


def scale_wq(w, wq, e_vals, margin=0.02):
    """Return ``W_Q / rho`` with the gain scaled so (12) holds with ``margin`` (rho <= 1)."""
    peak, _ = check_wq(w, wq, e_vals)
    rho = min(1.0, 1.0 / (peak * (1.0 + margin)))
    return np.asarray(wq[0], dtype=float) / rho, np.asarray(wq[1], dtype=float)


def suggest_wq(w, e_vals, margin=0.05, w0=None):
    r"""Return ``(num, den)`` of :math:`W_Q = (s + \omega_0)/c` satisfying (12) with ``margin``.

    For a given corner :math:`\omega_0`, the largest gain is
    :math:`c = \min_\omega E(\omega)\,|j\omega + \omega_0| / (1 + \mathrm{margin})`.
    Without ``w0`` the corner is chosen on a grid to maximise the (3, 1, 2) equaliser
    gamma of :func:`.equaliser.equaliser_312`, a cheap proxy of the achievable
    disturbance rejection.
    """
    if np.any(e_vals <= 0.0):
        raise ValueError('E(w) <= 0 somewhere: condition (11) fails, no W_Q can satisfy (12)')

    def c_of(w0_):
        return float(np.min(e_vals * np.abs(1j * w + w0_)) / (1.0 + margin))

    if w0 is None:
        best = None
        for cand in np.geomspace(w[0] * 10.0, w[-1] / 10.0, 60):
            c = c_of(cand)
            sol = equaliser_312(c, cand)
            if sol is not None and (best is None or sol[3] > best[0]):
                best = (sol[3], cand)
        if best is None:
            raise ValueError('no corner w0 gives an admissible W_Q')
        w0 = best[1]
    return np.array([1.0, float(w0)]), np.array([c_of(w0)])
