# dob_tools/design/equaliser.py - method 2: equaliser solution of (15) by a polynomial identity
r"""Independent solution of (15)-(16) for ``k = 1, q = n - 1`` by an equaliser identity.

For :math:`Q \in \Omega(n, 1, n-1)` the numerator is fixed by the denominator,
:math:`M = N - s^n`, so :math:`S_{DOB} = s^n/N`.  With :math:`W_C = 1/(s+\lambda)^n` and
:math:`\lambda \to 0`, :math:`W_C S_{DOB} \to 1/N`, and the constraint of (15) reads
:math:`\gamma^2 + |W_Q M|^2 < |N|^2` for all :math:`\omega`.  The optimum equalises it:

.. math::

    N(s) N(-s) - W_Q(s) W_Q(-s) M(s) M(-s) = \gamma^2 .

For :math:`W_Q = (s + \omega_0)/c` the :math:`\omega^{2n}` coefficient forces
:math:`a_{n-1} = c` (the boundary of (13), see :mod:`.hinf_design`); the remaining
``n`` coefficients of the identity in :math:`x = \omega^2` give ``n`` equations in
:math:`a_0 .. a_{n-2}, \gamma^2`.  For ``n = 3`` they reduce to one quartic in
:math:`a_1` (solved with ``numpy.roots``); otherwise ``scipy.optimize.fsolve`` runs from
several binomial-like starts.  The Hurwitz solution with the largest gamma is returned.

This is an equaliser / spectral-factorisation argument, sharing no code with the
grid optimiser of method 1 (Yun & Su 2014, eq. (15), [14]).
"""

import numpy as np
from numpy.polynomial import polynomial as npp
from scipy.optimize import fsolve

from dob_tools.design._lti import is_hurwitz, mag2_poly, trim

__all__ = ['equaliser_applicable', 'equaliser_design', 'equaliser_312']


def equaliser_applicable(n, k, q, wq):
    """Return ``(ok, reason)``: the identity applies to ``k = 1, q = n - 1``, first-order W_Q."""
    num, den = trim(wq[0]), trim(wq[1])
    if k != 1 or q != n - 1:
        return False, f'equaliser needs k = 1 and q = n - 1, got ({n}, {k}, {q})'
    if num.size != 2 or den.size != 1:
        return False, 'equaliser needs W_Q = (s + w0)/c (first-order numerator, constant den)'
    return True, ''


def _wq_params(wq):
    """Return ``(w0, c)`` of ``W_Q = (s + w0)/c``."""
    num, den = trim(wq[0]), trim(wq[1])
    return num[1] / num[0], den[0] / num[0]


def equaliser_312(c, w0):
    r"""Return ``(a2, a1, a0, gamma)`` of the (3, 1, 2) equaliser for :math:`W_Q = (s+\omega_0)/c`.

    Coefficients of :math:`|N|^2 - (\omega^2 + \omega_0^2)|M|^2/c^2 = \gamma^2`:

    .. math::

        \omega^6: a_2 = c, \quad
        \omega^4: a_0 = \frac{a_1^2 + 2 a_1 c^2 + \omega_0^2 c^2 - c^4}{2 c}, \quad
        \omega^2: (a_1^2 - 2 a_0 c)(1 - \omega_0^2/c^2) = a_0^2/c^2, \quad
        \omega^0: \gamma = a_0 \sqrt{1 - \omega_0^2/c^2}

    Returns ``None`` when no Hurwitz solution exists (e.g. ``c <= w0``).
    """
    if c <= w0:
        return None
    a0_of = np.array([w0 ** 2 * c ** 2 - c ** 4, 2.0 * c ** 2, 1.0]) / (2.0 * c)
    quart = npp.polysub(npp.polymul(npp.polysub([0.0, 0.0, 1.0], 2.0 * c * a0_of),
                                    [1.0 - w0 ** 2 / c ** 2]),
                        npp.polymul(a0_of, a0_of) / c ** 2)
    best = None
    for root in npp.polyroots(quart):
        if abs(root.imag) > 1e-9 * max(1.0, abs(root)):
            continue
        a1 = root.real
        a0 = npp.polyval(a1, a0_of)
        if a1 <= 0 or a0 <= 0 or not is_hurwitz([1.0, c, a1, a0]):
            continue
        gamma = a0 * np.sqrt(1.0 - w0 ** 2 / c ** 2)
        if best is None or gamma > best[3]:
            best = (c, a1, a0, gamma)
    return best


def _residual(n, c, w0, wq2):
    """Return the identity residual as a function of ``[a_0..a_{n-2}, gamma^2]``."""
    def res(z):
        asc = np.r_[z[:n - 1], c, 1.0]
        den = asc[::-1]
        num = den[1:]
        lhs = np.polysub(mag2_poly(den), np.polymul(wq2, mag2_poly(num)))
        lhs = np.polysub(lhs, [z[-1]])
        lhs = np.r_[np.zeros(max(0, n + 1 - lhs.size)), lhs][-(n + 1):]
        scale = np.r_[c ** np.arange(2 * n, -1, -2)][-(n + 1):]
        return (lhs / scale)[1:]          # x^{n-1} .. x^0 (x^n vanishes by a_{n-1} = c)
    return res


def equaliser_design(n, k, q, wq):
    """Return ``(num, den, gamma)`` of the equaliser solution, or raise ``ValueError``.

    Parameters
    ----------
    n, k, q : int
        Structure; must satisfy :func:`equaliser_applicable`.
    wq : tuple
        ``(num, den)`` of ``W_Q = (s + w0)/c``.
    """
    ok, why = equaliser_applicable(n, k, q, wq)
    if not ok:
        raise ValueError(why)
    w0, c = _wq_params(wq)
    if n == 3:
        sol = equaliser_312(c, w0)
        if sol is None:
            raise ValueError(f'no Hurwitz equaliser solution (c = {c:g}, w0 = {w0:g})')
        a2, a1, a0, gamma = sol
        den = np.array([1.0, a2, a1, a0])
        return den[1:].copy(), den, float(gamma)
    wq2 = mag2_poly(np.array([1.0, w0])) / c ** 2
    res = _residual(n, c, w0, wq2)
    best = None
    for scale in np.geomspace(0.2, 2.0, 15):
        wb = scale * c / n
        binom = np.poly(-wb * np.ones(n))[::-1]          # ascending
        z0 = np.r_[binom[:n - 1], (binom[0] ** 2)]
        z, _, flag, _ = fsolve(res, z0, full_output=True, xtol=1e-13)
        if flag != 1 or np.max(np.abs(res(z))) > 1e-8 or z[-1] <= 0:
            continue
        den = np.r_[z[:n - 1], c, 1.0][::-1]
        if not is_hurwitz(den):
            continue
        gamma = float(np.sqrt(z[-1]))
        if best is None or gamma > best[2]:
            best = (den[1:].copy(), den, gamma)
    if best is None:
        raise ValueError(f'no Hurwitz equaliser solution for n = {n}: the optimum of (15) is '
                         'not equalising for this W_Q (a_{n-1} < c); use method 1')
    return best
