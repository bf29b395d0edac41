# dob_tools/certify/disk.py - MIMO (multiloop) disk margin: mu upper bound with D scales
r"""Multiloop symmetric disk margin of a loop broken at the plant inputs.

Seiler, Packard & Gahinet, "An introduction to disk margins", IEEE Control Systems Magazine
40(5), 2020: every plant input ``i`` is multiplied by its own, independent factor
:math:`f_i = (1 + \delta_i (1 - \sigma)/2) / (1 - \delta_i (1 + \sigma)/2)`, ``|delta_i| <
alpha``. With the balanced disk (skew :math:`\sigma = 0`) the loop stays stable for all of
them, simultaneously, iff :math:`\alpha < \alpha_{max}`,

.. math:: \alpha_{max} = 1 \Big/ \sup_\omega \mu_\Delta\big(S_i - I/2\big)
          = 1 \Big/ \sup_\omega \mu_\Delta\big((S_i - T_i)/2\big),

``Delta`` diagonal complex, :math:`S_i = (I + L_i)^{-1}`, :math:`T_i = I - S_i`. ``mu`` is
bounded above by :math:`\inf_D \bar\sigma(D M D^{-1})` over positive diagonal ``D`` (exact for
up to three channels, never smaller than ``mu`` otherwise): the margin computed here is a lower
bound of the true one (the safe side). ``alpha`` maps to the disk-based gain margin
``[(2 - alpha)/(2 + alpha), (2 + alpha)/(2 - alpha)]`` and phase margin
``+-2 atan(alpha/2)`` in every channel at once.

The bound is first the Perron scaling (vectorised over the frequency grid), then the optimal
``D`` (:func:`scipy.optimize.minimize` on ``log D``, where ``log sigma_max`` is convex) at the
grid lines that can hold the supremum, then a bounded search between the lines around it.
"""

import numpy as np
from scipy import optimize

__all__ = ['perron_bound', 'dscale_bound', 'mu_upper', 'disk_margin', 'disk_gain_phase']


def _smax(M):
    """Return the largest singular value of each matrix of a stack."""
    return np.linalg.svd(M, compute_uv=False)[..., 0]


def perron_bound(M):
    r"""Return :math:`\bar\sigma(D_P M D_P^{-1})` with the Perron scaling, per matrix.

    ``D_P = diag(sqrt(y_i / x_i))`` from the right and left Perron vectors ``x``, ``y`` of
    ``|M|`` (Safonov's choice); the smaller of it and :math:`\bar\sigma(M)` is returned, with
    the scaling (``d``, shape ``(..., n)``, ``1`` where the unscaled value is smaller).
    """
    M = np.asarray(M, dtype=complex)
    n = M.shape[-1]
    A = np.abs(M) + 1e-300
    # power iteration on |M| + I (same Perron vector, converges for irreducible |M|)
    x = np.ones(M.shape[:-1])
    y = np.ones(M.shape[:-1])
    B = A + np.eye(n) * np.max(A, axis=(-2, -1), keepdims=True)
    for _ in range(60):
        x = np.einsum('...ij,...j->...i', B, x)
        y = np.einsum('...ji,...j->...i', B, y)
        x /= np.max(x, axis=-1, keepdims=True)
        y /= np.max(y, axis=-1, keepdims=True)
    d = np.sqrt(np.maximum(y, 1e-300) / np.maximum(x, 1e-300))
    d /= d[..., -1:]
    scaled = _smax(d[..., :, None] * M / d[..., None, :])
    plain = _smax(M)
    use = scaled < plain
    return np.where(use, scaled, plain), np.where(use[..., None], d, 1.0)


def dscale_bound(M, d0=None):
    r"""Return ``(bound, d)``: :math:`\min_D \bar\sigma(D M D^{-1})` for one ``n x n`` matrix.

    ``D = diag(d)`` with ``d_n = 1``; optimised over ``log d`` (Nelder-Mead from ``d0``, default
    the Perron scaling).
    """
    M = np.asarray(M, dtype=complex)
    n = M.shape[0]
    if n == 1:
        return float(abs(M[0, 0])), np.ones(1)
    start, d_start = perron_bound(M)
    d_start = d_start if d0 is None else np.asarray(d0, dtype=float)
    x0 = np.log(d_start[:-1] / d_start[-1])

    def f(x):
        d = np.exp(np.r_[np.clip(x, -60.0, 60.0), 0.0])
        return np.linalg.norm(d[:, None] * M / d[None, :], 2)

    res = optimize.minimize(f, x0, method='Nelder-Mead',
                            options={'xatol': 1e-7, 'fatol': 1e-12 * max(start, 1e-300),
                                     'maxiter': 400 * n})
    best = min(float(res.fun), float(f(x0)))
    x = res.x if res.fun <= f(x0) else x0
    return best, np.exp(np.r_[x, 0.0])


def mu_upper(M):
    """Return the optimal D-scale bound of each matrix of a stack ``(W, n, n)``."""
    M = np.asarray(M, dtype=complex)
    return np.array([dscale_bound(m)[0] for m in M])


def disk_margin(sens, w, max_refine=40, between=True):
    r"""Return the multiloop disk margin of the input sensitivity ``sens``.

    Parameters
    ----------
    sens : callable
        ``sens(w) -> S_i``, shape ``(len(w), n, n)``, at frequencies ``w`` [rad/s].
    w : ndarray
        Frequency grid [rad/s], increasing (the peak is refined between its lines).
    max_refine : int
        Most grid lines optimised beyond the Perron scaling.
    between : bool
        Search the supremum between the lines around the largest (``False``: ``sens`` is
        known on the lines ``w`` only, measured data).

    Returns
    -------
    dict
        ``alpha`` (:math:`1/\sup_\omega \mu`), ``frequency`` [rad/s] of the supremum, ``mu``
        (the bound on the grid, shape ``(len(w),)``), ``w`` (the grid).

    Notes
    -----
    A response that is not finite (a closed-loop pole on the unit circle) gives ``alpha = 0``.
    The Perron bound is an upper bound of the optimal one; a line is optimised only while its
    bound is the largest left, so the grid maximum is the optimal bound's maximum.
    """
    w = np.asarray(w, dtype=float)
    S = sens(w)
    n = S.shape[-1]
    M = S - 0.5 * np.eye(n)
    finite = np.all(np.isfinite(M), axis=(-2, -1))
    if not np.all(finite):          # a closed-loop pole on the unit circle: no margin
        i = int(np.argmin(finite))
        return {'alpha': 0.0, 'frequency': float(w[i]),
                'mu': np.where(finite, np.nan, np.inf), 'w': w}
    mu, _ = perron_bound(M)
    done = np.zeros(w.size, dtype=bool)
    for _ in range(max_refine):
        i = int(np.argmax(mu))
        if done[i]:
            break
        mu[i] = min(mu[i], dscale_bound(M[i])[0])
        done[i] = True
    i = int(np.argmax(mu))
    peak, w_peak = float(mu[i]), float(w[i])
    lo, hi = w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]
    if between and hi > lo:
        def neg(wv):
            return -dscale_bound(sens(np.array([wv]))[0] - 0.5 * np.eye(n))[0]
        res = optimize.minimize_scalar(neg, bounds=(lo, hi), method='bounded',
                                       options={'xatol': 1e-6 * w_peak})
        if -res.fun > peak:
            peak, w_peak = float(-res.fun), float(res.x)
    alpha = float('inf') if peak <= 0.0 else 1.0 / peak
    return {'alpha': alpha, 'frequency': w_peak, 'mu': mu, 'w': w}


def disk_gain_phase(alpha):
    """Return ``(gain_low, gain_high, phase_deg)`` of a balanced disk of size ``alpha``."""
    if not alpha < 2.0:
        return 0.0, float('inf'), 180.0 if np.isinf(alpha) else float(
            np.degrees(2.0 * np.arctan(alpha / 2.0)))
    return ((2.0 - alpha) / (2.0 + alpha), (2.0 + alpha) / (2.0 - alpha),
            float(np.degrees(2.0 * np.arctan(alpha / 2.0))))
