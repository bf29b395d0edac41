# dob_tools/certify/between.py - the data certificate between the measured lines
r"""Between the measured lines: the fitted model of a condition with an allowance for its misfit.

``identify_joints`` writes per condition the linearised eq. (19) fitted to the measured
open-loop matrices (:func:`dob_tools.identify.fit.fit_arm_model`, ``fits`` of
``identification.json``). Its discrete plant ``P_f`` (zero-order hold at the period, the
fitted delay less the hold's half sample in whole samples, as
:class:`dob_tools.identify.pipeline.FittedPlant` in the loops) misses the measurement by
``E_k = P_k - P_f(w_k)`` on line ``k``. Between and beyond the lines the truth is taken to lie
in the set where both relative misfits stay below those of the two neighbouring lines (the
larger of the two; held below the first line and above the last): the loop gain's,
:math:`\Delta = K E (K P_f)^{-1}` (``L = (I + Delta) L_f``), :math:`\bar\sigma(\Delta) \le
\rho`, and each measured row's (a link angle or a motor velocity),
:math:`\|E_{r,:}\| \le e_r = \rho_r \|P_{f,r,:}\|`. For every such ``P``, with
:math:`S = (I - L_f)^{-1}` and :math:`T = L_f S`,
:math:`I - L = (I - \Delta T)(I - L_f) = (I - L_f)(I - S K E)`, and

.. math:: \bar\sigma(\Delta T) \le \rho\, \bar\sigma(T), \quad
          \bar\sigma(S K E) \le \textstyle\sum_r \|(S K)_{:,r}\|\, e_r;

the smaller, ``b``, below 1 keeps :math:`\det(I - K P)` off zero. When that holds for
the candidate and for the controller of the runs at every point of a grid refined around
every mode (poles of the fitted plant and of both fitted closed loops), the relative
determinant :math:`\det(I - (K_{new} - K_{id}) G)` of the truth winds as that of the model (a
homotopy from ``P_f`` to ``P`` never crosses zero), so the candidate has as many unstable
closed-loop poles as the fitted loop has more than the fitted loop of the runs - exactly,
from the eigenvalues. The disk margin then holds on the whole set with

.. math:: \mu(S' - I/2) \le \bar\sigma(D (S - I/2) D^{-1}) + \kappa(D)\, \frac{b}{1 - b}\,
          \bar\sigma(S)

(:math:`S' = S (I - \Delta T)^{-1} = (I - S K E)^{-1} S`, any positive diagonal ``D``,
:math:`\kappa` its condition number: the Perron scaling and ``D = I`` everywhere, the
optimal one at the peaks, :mod:`.disk`).
Where the allowance reaches the critical point (``b >= 1``) or the fitted loop of the runs
is not stable, the bound decides nothing and the condition stays ``lines-only``.
"""

import dataclasses

import numpy as np
from scipy import signal

from dob_tools.certify.disk import dscale_bound, perron_bound
from dob_tools.certify.loop import closed_loop, unstable_count
from dob_tools.identify.pipeline import FittedPlant

__all__ = ['fitted_plant', 'plant_response', 'loop_misfit', 'allowance', 'dense_grid',
           'robust_mu', 'bound_condition']


def fitted_plant(fit, names, dt):
    """Return ``(A, B, delay_samples)`` of a fit: continuous ``(A, B)`` and the sample delay."""
    p = FittedPlant(fit, names)
    return p.A, p.B, int(round(max(float(fit['delay']) / dt - 0.5, 0.0)))


def plant_response(A, B, delay, dt, w):
    """Return the discrete open-loop ``P``, ``(len(w), 2 n, n)``, rows ``(q_1, omega_1, ...)``."""
    nx, n = B.shape
    Ad, Bd, _, _, _ = signal.cont2discrete((A, B, np.eye(nx), np.zeros((nx, n))), dt,
                                           method='zoh')
    z = np.exp(1j * np.asarray(w, dtype=float) * dt)
    X = np.linalg.solve(z[:, None, None] * np.eye(nx) - Ad, np.broadcast_to(Bd, (z.size, nx, n)))
    X = X * (z ** -int(delay))[:, None, None]
    P = np.empty((z.size, 2 * n, n), dtype=complex)
    P[:, 0::2], P[:, 1::2] = X[:, :n], X[:, 3 * n:]
    return P


def _smax(M):
    return np.linalg.svd(M, compute_uv=False)[..., 0]


def _right_divide(X, Y):
    """Return ``X Y^-1`` of stacks of square matrices."""
    return np.swapaxes(np.linalg.solve(np.swapaxes(Y, -1, -2), np.swapaxes(X, -1, -2)), -1, -2)


def loop_misfit(K, P_meas, P_fit):
    r"""Return :math:`\bar\sigma(\Delta)`, :math:`\Delta = K (P - P_f) (K P_f)^{-1}`, per line."""
    return _smax(_right_divide(K @ (P_meas - P_fit), K @ P_fit))


def allowance(w_lines, rho, w):
    """Return ``rho`` at ``w``: the larger of the two neighbouring lines (held outside)."""
    right = np.clip(np.searchsorted(w_lines, w), 0, w_lines.size - 1)
    left = np.clip(right - 1, 0, w_lines.size - 1)
    return np.maximum(rho[left], rho[right])


def dense_grid(w_lines, dt, continuous_poles, points=1500, span=50.0):
    """Return the grid: log-spaced, the lines, and refined around every pole's frequency.

    ``continuous_poles``: poles ``s`` [1/s]; around each, 41 points within +-4 % of its
    frequency and 41 within five times its distance from the axis. From ``w_lines[0] /
    span`` to just below the Nyquist frequency.
    """
    lo, hi = float(w_lines[0]) / span, 0.999 * np.pi / dt
    s = np.asarray(continuous_poles, dtype=complex)
    s = s[np.isfinite(s)]
    wn, sig = np.abs(s.imag), np.abs(s.real)
    keep = (wn > lo) & (wn < hi)
    wn, sig = wn[keep], np.maximum(sig[keep], 1e-4 * wn[keep])
    extra = np.r_[np.outer(wn, 1.0 + np.linspace(-0.04, 0.04, 41)).ravel(),
                  (wn[:, None] + np.outer(sig, np.linspace(-5.0, 5.0, 41))).ravel()]
    w = np.unique(np.r_[np.geomspace(lo, hi, points), w_lines, extra])
    return w[(w >= lo) & (w <= hi)]


def _discrete_poles(loop, dt):
    """Return the closed-loop poles of ``loop`` as continuous ``s = log(z) / dt``."""
    z = loop.eigenvalues()
    z = z[np.abs(z) > 1e-12]
    return np.log(z.astype(complex)) / dt


def _sens_bound(K, P, rho, e):
    r"""Return ``(S, b)``: the input sensitivity and the smaller of the two bounds of the misfit.

    :math:`\rho \bar\sigma(L_f S)` (loop gain) and :math:`\sum_r \|(S K)_{:,r}\| e_r` (rows).
    """
    L = K @ P
    S = np.linalg.inv(np.eye(P.shape[-1]) - L)
    rows = np.sum(np.linalg.norm(S @ K, axis=1) * e, axis=-1)
    return S, np.minimum(rho * _smax(L @ S), rows)


def _kappa(d):
    return np.max(d, axis=-1) / np.min(d, axis=-1)


def robust_mu(S, b, max_refine=40):
    r"""Return the bound of :math:`\mu(S' - I/2)` per grid point over the misfit set."""
    n = S.shape[-1]
    M = S - 0.5 * np.eye(n)
    grow = b / (1.0 - b) * _smax(S)
    mu, d = perron_bound(M)
    bound = np.minimum(mu + _kappa(d) * grow, _smax(M) + grow)     # D = Perron, D = I
    done = np.zeros(bound.size, dtype=bool)
    for _ in range(max_refine):
        i = int(np.argmax(bound))
        if done[i]:
            break
        val, dopt = dscale_bound(M[i])
        bound[i] = min(bound[i], val + float(_kappa(dopt)) * grow[i])
        done[i] = True
    return bound


def bound_condition(cond, fit, ctrl_new, ctrl_id, k_of, points=1500):
    """Return the between-lines bound of one condition (a dict).

    Parameters
    ----------
    cond : dict
        ``w`` (the lines) and ``P`` (measured, ``(W, 2 n, n)``) of
        :func:`.data_form.load_identification`.
    fit : dict
        The condition's fitted model (``identification.json`` ``fits``).
    ctrl_new, ctrl_id : dob_tools.certify.loop.Controller
        The candidate and the controller of the runs.
    k_of : callable
        ``k_of(ctrl, z) -> K`` of shape ``(len(z), n, 2 n)``.
    points : int
        Log-spaced points of the grid (besides the lines and the refinements).

    Returns
    -------
    dict
        ``decided`` (bool), ``unstable_poles`` (int, ``None`` undecided), ``alpha`` and
        ``alpha_frequency`` over the set, ``allowance`` (the largest ``b``) and its
        ``allowance_frequency``, ``misfit`` (largest relative loop-gain misfit on the lines),
        ``points``, ``reason`` (why undecided, else ``''``).

    """
    dt = ctrl_new.dt
    names = ctrl_new.joints
    A, B, delay = fitted_plant(fit, names, dt)
    w_lines = cond['w']
    z_lines = np.exp(1j * w_lines * dt)
    P_lines = plant_response(A, B, delay, dt, w_lines)
    rho = [loop_misfit(k_of(c, z_lines), cond['P'], P_lines) for c in (ctrl_new, ctrl_id)]
    rows = np.linalg.norm(cond['P'] - P_lines, axis=-1) / np.linalg.norm(P_lines, axis=-1)
    out = {'decided': False, 'unstable_poles': None, 'alpha': float('nan'),
           'alpha_frequency': float('nan'), 'allowance': float('nan'),
           'allowance_frequency': float('nan'), 'misfit': float(np.max(rho[0])),
           'points': 0, 'reason': ''}
    loops = [closed_loop(dataclasses.replace(c, delay_samples=delay), A, B)
             for c in (ctrl_new, ctrl_id)]
    u_new, u_id = (unstable_count(lp) for lp in loops)
    if u_id:
        out['reason'] = (f'the fitted model does not hold the loop of the runs stable '
                         f'({u_id} unstable poles): it cannot bound the data')
        return out
    poles = np.r_[np.linalg.eigvals(A), _discrete_poles(loops[0], dt),
                  _discrete_poles(loops[1], dt)]
    w = dense_grid(w_lines, dt, poles, points)
    P = plant_response(A, B, delay, dt, w)
    z = np.exp(1j * w * dt)
    e = allowance(w_lines, rows, w) * np.linalg.norm(P, axis=-1)
    S, b_new = _sens_bound(k_of(ctrl_new, z), P, allowance(w_lines, rho[0], w), e)
    _, b_id = _sens_bound(k_of(ctrl_id, z), P, allowance(w_lines, rho[1], w), e)
    b = np.maximum(b_new, b_id)
    k = int(np.argmax(b))
    out.update(allowance=float(b[k]), allowance_frequency=float(w[k]), points=int(w.size))
    if not b[k] < 1.0:
        out['reason'] = (f'the misfit allowance reaches the critical point at {w[k]:.4g} '
                         f'rad/s (misfit bound {b[k]:.3g} >= 1)')
        return out
    out.update(decided=True, unstable_poles=int(u_new))
    if u_new:
        out.update(alpha=0.0)
        return out
    mu = robust_mu(S, b_new)
    i = int(np.argmax(mu))
    out.update(alpha=float(1.0 / mu[i]) if mu[i] > 0 else float('inf'),
               alpha_frequency=float(w[i]))
    return out
