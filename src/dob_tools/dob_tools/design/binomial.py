# dob_tools/design/binomial.py - binomial-coefficient Q-filters and their largest robust cutoff
"""Binomial Q-filters of class (n, k, q) (Yun & Su 2014, Sec. II, Fig. 1, Fig. 7)."""

from dob_common.paper import binomial_filter
import numpy as np

from dob_tools.design._lti import hinf_norm, series, trim

__all__ = ['binomial_q', 'max_binomial_cutoff']


def binomial_q(n, k, q, wc):
    r"""Return ``(num, den)`` of the binomial Q-filter of class ``(n, k, q)``.

    .. math::

        Q_b(s) = \frac{\sum_{i=0}^{p} \binom{n}{i} (s/\omega_c)^i}{(s/\omega_c + 1)^n},
        \qquad p = \min(q, n - k)

    For ``q = n - k`` (the usual case, e.g. ``(3, 1, 2)``) this is
    :math:`1 - Q_b = (s/\omega_c)^n/(s/\omega_c + 1)^n`: ``n - k + 1`` zeros of
    :math:`S_{DOB}` at ``s = 0``.

    Parameters
    ----------
    n, k, q : int
        Whole order ``n >= 1``, relative order ``1 <= k <= n``, internal model order
        ``0 <= q <= n - k`` (eq. (16)).
    wc : float > 0
        Cutoff frequency [rad/s].

    Returns
    -------
    num, den : ndarray
        Highest power first; ``den`` monic.

    Notes
    -----
    For ``q < n - k`` the binomial with ``a_l = b_l`` for ``l <= q`` keeps only the first
    ``q + 1`` binomial terms in the numerator, so its relative order is ``n - q > k``
    (a steeper roll-off than the class requires, still admissible for the observer); it
    is the member of the binomial family with exactly internal model order ``q``.

    Examples
    --------
    >>> binomial_q(3, 1, 2, 1.0)[0].tolist()
    [3.0, 3.0, 1.0]
    """
    num, den = binomial_filter(n, k, q, wc)    # the one formula, dob_common.paper
    return np.array(num, dtype=float), np.array(den, dtype=float)


def max_binomial_cutoff(n, k, q, wq, lo=1e-4, hi=1e5, rtol=1e-7):
    """Return the largest ``wc`` [rad/s] with ``||W_Q Q_b||_inf < 1``, eq. (13), by bisection.

    Parameters
    ----------
    n, k, q : int
        Filter class.
    wq : tuple
        ``(num, den)`` of ``W_Q`` (may be improper; ``W_Q Q_b`` must be proper).
    lo, hi : float > 0
        Bracket [rad/s].
    rtol : float > 0
        Relative tolerance of the bisection; the returned cutoff is the passing end.

    Returns
    -------
    float
        Cutoff [rad/s] (``nan`` when even ``lo`` fails).
    """
    def peak(wc):
        num, den = series(wq, binomial_q(n, k, q, wc))
        return hinf_norm(trim(num), trim(den))[0]

    if peak(lo) >= 1.0:
        return float('nan')
    if peak(hi) < 1.0:
        return float(hi)
    while hi / lo - 1.0 > rtol:
        mid = np.sqrt(lo * hi)
        if peak(mid) < 1.0:
            lo = mid
        else:
            hi = mid
    return float(lo)
