# dob_tools/design/_lti.py - small SISO transfer-function helpers shared by the design modules
"""SISO polynomial / frequency-response / H-infinity norm helpers (highest power first)."""

import control
import numpy as np

__all__ = ['trim', 'freqresp', 'series', 'hinf_norm', 'mag2_poly', 'is_hurwitz', 'max_real_pole']


def trim(p):
    """Return ``p`` as a float array without leading zeros (at least one entry)."""
    c = np.atleast_1d(np.asarray(p, dtype=float))
    nz = np.flatnonzero(np.abs(c) > 0.0)
    return c[nz[0]:] if nz.size else c[-1:]


def freqresp(num, den, w):
    """Return the complex response ``num(jw)/den(jw)`` on the grid ``w`` [rad/s]."""
    s = 1j * np.asarray(w, dtype=float)
    return np.polyval(num, s) / np.polyval(den, s)


def series(*tfs):
    """Return ``(num, den)`` of the product of ``(num, den)`` pairs."""
    num, den = np.array([1.0]), np.array([1.0])
    for n, d in tfs:
        num, den = np.polymul(num, n), np.polymul(den, d)
    return trim(num), trim(den)


def mag2_poly(p):
    r"""Return :math:`|p(j\omega)|^2` as a polynomial in :math:`x = \omega^2` (highest first)."""
    p = trim(p)
    deg = p.size - 1
    p_neg = p * (-1.0) ** np.arange(deg, -1, -1)      # p(-s)
    prod = np.polymul(p, p_neg)[::-1]                  # ascending powers of s, even ones only
    even = prod[0::2] * (-1.0) ** np.arange(prod[0::2].size)
    return trim(even[::-1])


def is_hurwitz(den):
    """Return True when every root of ``den`` has a negative real part."""
    return max_real_pole(den) < 0.0


def max_real_pole(den):
    """Return the largest real part of the roots of ``den`` (``-inf`` for a constant)."""
    den = trim(den)
    if den.size < 2:
        return -np.inf
    return float(np.max(np.roots(den).real))


def hinf_norm(num, den):
    """Return ``(peak, w_peak)`` of the L-infinity norm of a proper SISO tf (w may be inf).

    Uses ``control.linfnorm`` (SLICOT ``ab13dd``); ``w_peak = inf`` means the supremum is
    the high-frequency gain.
    """
    num, den = trim(num), trim(den)
    if num.size > den.size:
        return np.inf, np.inf
    if den.size == 1:
        return abs(num[-1] / den[0]) if num.size == 1 else np.inf, np.inf
    peak, fpeak = control.linfnorm(control.tf(num, den))
    peak, fpeak = float(peak), float(fpeak)
    hf = abs(num[0] / den[0]) if num.size == den.size else 0.0
    if hf >= peak * (1.0 - 1e-12):
        return max(peak, hf), np.inf
    return peak, fpeak
