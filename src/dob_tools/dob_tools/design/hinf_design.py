# dob_tools/design/hinf_design.py - method 1: direct H-infinity optimisation over Omega(n, k, q)
r"""Optimal Q-filter: direct optimisation of (15) over the class (16) (Yun & Su 2014, III-C).

Method 1 of the designer, valid for any ``n <= 6``, ``1 <= k <= n``, ``0 <= q <= n - k``:
:math:`N` is parametrised by stable factors (``s^2 + e^u s + e^v`` and ``s + e^u``),
:math:`M` by its free coefficients ``b_{q+1}..b_m`` (``b_l = a_l`` for ``l <= q``), and

.. math:: \gamma(Q)^2 = \min_\omega \frac{1 - |W_Q Q(j\omega)|^2}{|W_C S_{DOB}(j\omega)|^2}

is maximised as an epigraph problem with SLSQP on a frequency grid, then verified by the
exact norm of the stacked system of (15) (SLICOT ``ab13dd`` through ``control.linfnorm``).
"""

from dataclasses import dataclass, field
import sys

import control
import numpy as np
from scipy.optimize import minimize

from dob_tools.design._lti import is_hurwitz, trim
from dob_tools.design.binomial import binomial_q, max_binomial_cutoff

__all__ = ['DesignFailed', 'DesignResult', 'wc_weight', 'stacked_norm', 'gamma_exact',
           'design_optimal']


@dataclass
class DesignResult:
    """Outcome of one Q-filter optimisation.

    Attributes
    ----------
    num, den : ndarray
        ``Q = num/den``, highest power first, ``den`` monic.
    gamma : float
        Exact gamma of (15): the largest gamma with stacked norm <= 1 (bisection on
        ``ab13dd``), ``nan`` when not computed.
    gamma_grid : float
        Gamma on the optimiser's frequency grid.
    method : str
        Which method produced it.
    info : dict
        Iterations, starts, message.
    """

    num: np.ndarray
    den: np.ndarray
    gamma: float
    gamma_grid: float
    method: str
    info: dict = field(default_factory=dict)


class DesignFailed(RuntimeError):
    """Raised when method 1 finds no filter of the structure with a positive exact gamma."""


def wc_weight(q, lam):
    r"""Return ``(num, den)`` of :math:`W_C = 1/(s + \lambda)^{q+1}`, eq. (24)."""
    den = np.array([1.0])
    for _ in range(q + 1):
        den = np.polymul(den, [1.0, lam])
    return np.array([1.0]), den


def _stacked_tf(num, den, wq, wcw, gamma):
    """Return the 2x1 ``control.TransferFunction`` of ``[gamma W_C S; W_Q Q]``, eq. (15)."""
    s_num = trim(np.polysub(den, np.r_[np.zeros(len(den) - len(num)), num]))
    a_num = gamma * np.polymul(wcw[0], s_num)
    a_den = np.polymul(wcw[1], den)
    b_num = np.polymul(wq[0], num)
    b_den = np.polymul(wq[1], den)
    return control.tf([[trim(a_num).tolist()], [trim(b_num).tolist()]],
                      [[trim(a_den).tolist()], [trim(b_den).tolist()]])


def stacked_norm(num, den, wq, wcw, gamma):
    """Return ``||[gamma W_C S_DOB; W_Q T_DOB]||_inf`` of (15) (exact, ``ab13dd``)."""
    sys_ = control.ss(_stacked_tf(num, den, wq, wcw, gamma))
    return float(control.linfnorm(sys_)[0])


def gamma_exact(num, den, wq, wcw, guess, rtol=1e-7, tol=1e-9):
    """Return the largest gamma with ``stacked_norm <= 1 + tol`` by bisection around ``guess``.

    The supremum with a marginal ``|W_Q Q(j inf)| = 1`` (the paper's case, see Notes of
    :func:`design_optimal`) is included by the tolerance ``tol``.
    """
    def ok(g):
        return stacked_norm(num, den, wq, wcw, g) <= 1.0 + tol

    if not ok(0.0):
        return 0.0
    lo, hi = guess * 0.5, guess * 2.0
    while not ok(lo):
        lo, hi = lo * 0.25, lo
        if lo < 1e-12:
            return 0.0
    while ok(hi):
        lo, hi = hi, hi * 4.0
    while hi / lo - 1.0 > rtol:
        mid = np.sqrt(lo * hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return float(lo)


class _Problem:
    """Parametrisation and constraints of (15)-(16) on a frequency grid."""

    def __init__(self, n, k, q, wq, lam, w, hf_margin):
        self.n, self.k, self.q, self.m = n, k, q, n - k
        self.wq = (trim(wq[0]), trim(wq[1]))
        self.wcw = wc_weight(q, lam)
        excess = (self.wq[0].size - 1) - (self.wq[1].size - 1)
        self.set_grid(w)
        if excess > k:
            raise ValueError(f'W_Q Q is improper: W_Q has {excess} more zeros than poles but '
                             f'the relative order is only k = {k}')
        self.hf_gain = self.wq[0][0] / self.wq[1][0] if excess == k else 0.0
        self.hf_margin = hf_margin
        self.n_fac = n
        self.n_free = self.m - q

    def polys(self, x):
        """Return ``(M, N)`` (highest first) of the parameter vector ``x``."""
        n = self.n
        den = np.array([1.0])
        idx = 0
        for _ in range(n // 2):
            den = np.polymul(den, [1.0, np.exp(x[idx]), np.exp(x[idx + 1])])
            idx += 2
        if n % 2:
            den = np.polymul(den, [1.0, np.exp(x[idx])])
            idx += 1
        asc = den[::-1]
        b = np.concatenate([asc[:self.q + 1], x[idx:idx + self.n_free]])
        return b[::-1].copy(), den

    def set_grid(self, w):
        """Use the frequency grid ``w`` [rad/s]."""
        self.w = w
        self.s = 1j * w
        self.wq_resp = np.polyval(self.wq[0], self.s) / np.polyval(self.wq[1], self.s)
        self.wc_resp = 1.0 / np.polyval(self.wcw[1], self.s)

    def bounds(self, wmax, wmin):
        """Return SLSQP box bounds keeping every pole magnitude in ``[wmin, wmax]``."""
        lw, hw = np.log(wmin), np.log(wmax)
        out = []
        for _ in range(self.n // 2):
            out += [(lw + np.log(0.02), hw + np.log(2.0)), (2.0 * lw, 2.0 * hw)]
        if self.n % 2:
            out.append((lw, hw))
        return out + [(None, None)] * self.n_free

    def x_of(self, num, den):
        """Return the parameter vector of ``Q = num/den`` (pairs the roots into factors)."""
        roots = np.roots(den)
        cplx = sorted([r for r in roots if r.imag > 1e-9], key=lambda r: r.real)
        real = sorted([r.real for r in roots if abs(r.imag) <= 1e-9])
        x = []
        for r in cplx:
            x += [np.log(-2.0 * r.real), np.log(abs(r) ** 2)]
        while len(real) >= 2:
            r1, r2 = real.pop(0), real.pop(0)
            x += [np.log(-(r1 + r2)), np.log(r1 * r2)]
        if real:
            x += [np.log(-real[0])]
        asc = trim(num)[::-1]
        free = np.zeros(self.n_free)
        top = min(asc.size, self.m + 1)
        free[:max(0, top - self.q - 1)] = asc[self.q + 1:top]
        return np.array(x + free.tolist())

    def terms(self, x):
        """Return ``(|W_Q Q|^2, |W_C S|^2)`` on the grid."""
        b, a = self.polys(x)
        nw = np.polyval(a, self.s)
        qw = np.polyval(b, self.s) / nw
        sw = 1.0 - qw
        return np.abs(self.wq_resp * qw) ** 2, np.abs(self.wc_resp * sw) ** 2

    def hf(self, x):
        """Return ``|W_Q Q(j inf)|``."""
        if self.hf_gain == 0.0:
            return 0.0
        b, _ = self.polys(x)
        return abs(self.hf_gain * b[0]) if b.size == self.m + 1 else 0.0

    def gamma2_grid(self, x):
        """Return the grid gamma^2 of ``x`` (0 when infeasible)."""
        tq, ts = self.terms(x)
        if np.any(tq >= 1.0) or self.hf(x) > 1.0 - self.hf_margin + 1e-12:
            return 0.0
        return float(np.min((1.0 - tq) / ts))


def design_optimal(n, k, q, wq, lam=1e-3, hf_margin=0.0, max_pole=None, starts=None,
                   points=240, maxiter=150, verbose=False, label=''):
    r"""Solve (15)-(16): maximise gamma over :math:`Q \in \Omega(n, k, q)`, method 1.

    Parameters
    ----------
    n, k, q : int
        Whole, relative and internal model order, eq. (16) (``n <= 6``).
    wq : tuple
        ``(num, den)`` of :math:`W_Q`, eq. (23); may be improper if ``W_Q Q`` is proper.
    lam : float > 0
        :math:`\lambda` of :math:`W_C = 1/(s+\lambda)^{q+1}`, eq. (24).
    hf_margin : float in [0, 1)
        Require :math:`|W_Q Q(j\infty)| \le 1 - \mathrm{hf\_margin}`.
    max_pole : float > 0, optional
        Bound on the pole magnitudes of ``Q`` [rad/s] (default 10x the binomial cutoff;
        the poles are also kept above 1/20 of it, so no slow near-cancelling pole).
        For ``k >= 2`` the supremum of (15) is approached by poles running to infinity
        (``Q`` degenerating to a lower relative order); the bound keeps the filter
        realisable at the controller's sample rate.
    starts : list of (num, den), optional
        Initial filters; default the binomial of the class at its largest admissible
        cutoff and at 0.6 of it.
    points : int
        Grid points (log-spaced, +-2.5 decades around the binomial cutoff).
    maxiter : int
        SLSQP iterations per start.
    verbose : bool
        Print iteration and gamma to stderr.
    label : str
        Prefix of the progress lines.

    Returns
    -------
    DesignResult

    Raises
    ------
    ValueError
        Unsupported structure or a ``W_Q`` no binomial filter satisfies.
    DesignFailed
        No filter of the structure with a positive exact gamma was found (never a
        ``gamma = 0`` result).

    Notes
    -----
    With ``k = 1`` :math:`W_Q Q` is biproper, :math:`|W_Q Q(j\infty)| = b_m/c` for
    :math:`W_Q = (s + \omega_0)/c`, and :math:`\gamma W_C S \to 0`, so the stacked norm of
    (15) tends to :math:`b_m/c` at high frequency.  For ``(3, 1, 2)`` (``b_2 = a_2``) the
    optimum lies on the boundary ``a_2 = c``: it is a supremum where (13) holds only as
    ``<= 1``.  ``hf_margin > 0`` gives a strictly admissible neighbour.
    """
    if not (1 <= n <= 6 and 1 <= k <= n and 0 <= q <= n - k):
        raise ValueError(f'unsupported structure (n, k, q) = ({n}, {k}, {q})')
    wc_b = max_binomial_cutoff(n, k, q, wq)
    if not np.isfinite(wc_b):
        raise ValueError('no binomial filter satisfies ||W_Q Q|| < 1; W_Q is too tight')
    w = np.logspace(np.log10(wc_b) - 2.5, np.log10(wc_b) + 2.5, points)
    prob = _Problem(n, k, q, wq, lam, w, hf_margin)
    wmax = float(max_pole) if max_pole else 10.0 * wc_b
    wmin = wc_b / 20.0
    bounds = prob.bounds(wmax, wmin)
    if starts is None:
        starts = [binomial_q(n, k, q, wc_b * 0.999), binomial_q(n, k, q, wc_b * 0.6)]
    it = [0]
    lower = [-np.inf if b[0] is None else b[0] for b in bounds]
    upper = [np.inf if b[1] is None else b[1] for b in bounds]

    def solve(x0, si):
        x0 = np.clip(x0, lower, upper)
        g0 = max(prob.gamma2_grid(x0), 1e-12)
        t0 = np.log(g0)

        def cons(z):
            tq, ts = prob.terms(z[:-1])
            return 1.0 - tq - np.exp(np.minimum(z[-1] - t0, 50.0)) * g0 * ts

        def cons_hf(z):
            mags = np.abs(np.roots(prob.polys(z[:-1])[1]))
            return np.r_[1.0 - hf_margin - prob.hf(z[:-1]),
                         np.log(mags / wmin), np.log(wmax / mags)]

        def cb(z):
            it[0] += 1
            if verbose:
                print(f'{label}[method 1] start {si} iter {it[0]:3d} '
                      f'gamma {np.sqrt(g0 * np.exp(z[-1] - t0)):.6g}', file=sys.stderr)

        res = minimize(lambda z: -(z[-1] - t0), np.r_[x0, t0], method='SLSQP',
                       constraints=[{'type': 'ineq', 'fun': cons},
                                    {'type': 'ineq', 'fun': cons_hf}],
                       bounds=bounds + [(t0 - 30.0, t0 + 30.0)],
                       callback=cb, options={'maxiter': maxiter, 'ftol': 1e-12})
        return res.x[:-1], prob.gamma2_grid(res.x[:-1]), res

    best = None
    for si, (num0, den0) in enumerate(starts):
        x, g2, res = solve(prob.x_of(num0, den0), si)
        if g2 > 0.0 and is_hurwitz(prob.polys(x)[1]) and (best is None or g2 > best[1]):
            best = (x, g2, res)
    if best is None:
        raise DesignFailed(f'method 1 found no admissible filter for structure '
                           f'(n, k, q) = ({n}, {k}, {q})')
    for _ in range(6):   # cutting planes: add frequencies where the exact norm exceeds 1
        x, g2, res = best
        num, den = prob.polys(x)
        sys_ = control.ss(_stacked_tf(num, den, prob.wq, prob.wcw, np.sqrt(g2) * (1 - 1e-6)))
        peak, fpeak = control.linfnorm(sys_)
        if peak <= 1.0 + 1e-9 or not np.isfinite(fpeak) or fpeak <= 0.0:
            break
        prob.set_grid(np.sort(np.r_[prob.w, fpeak * np.array([0.98, 1.0, 1.02])]))
        x2, g2b, res2 = solve(x, 'refine')
        if g2b > 0.0 and is_hurwitz(prob.polys(x2)[1]):
            best = (x2, g2b, res2)
    x, g2, res = best
    num, den = prob.polys(x)
    g_grid = float(np.sqrt(g2))
    g = gamma_exact(num, den, prob.wq, prob.wcw, g_grid)
    if not (np.isfinite(g) and g > 0.0):
        # the grid optimum violates (13) or (15) between grid points: no solution of this
        # structure was found, and a gamma = 0 filter must never be written as a design
        raise DesignFailed(f'method 1 cannot solve structure (n, k, q) = ({n}, {k}, {q}) for '
                           f'this W_Q: the exact gamma of (15) is {g:.3g} (grid estimate '
                           f'{g_grid:.4g}); choose another structure')
    if verbose:
        print(f'{label}[method 1] done: gamma grid {g_grid:.6g}, exact {g:.6g}',
              file=sys.stderr)
    return DesignResult(num=num, den=den, gamma=g, gamma_grid=g_grid, method='slsqp',
                        info={'iterations': it[0], 'message': str(res.message),
                              'binomial_cutoff': wc_b})
