# dob_tools/identify/model_fit.py - the flexible joint of eq. (19) fitted to measured FRFs
r"""Fitted plant models: one joint, or the whole arm, from measured frequency responses.

Per joint and condition, :func:`fit_joint_model` fits the flexible joint of eq. (19) with
the gravity stiffness :math:`k_g` of the posture and a measurement delay :math:`\tau`,

.. math:: \frac{\omega_M}{u} = \frac{s (J s^2 + B s + K_f + k_g)}{D(s)} e^{-s\tau}, \quad
          \frac{q}{u} = \frac{K_f}{D(s)} e^{-s\tau}, \\
          D = (J_M s^2 + B_M s + K_f)(J s^2 + B s + K_f + k_g) - K_f^2,

to both measured responses at once (:func:`scipy.optimize.least_squares` on the complex
logarithm of model/measurement, i.e. log-magnitude and phase, weighted by the coherence),
started from values read off the data (low-frequency inertia, anti-resonance, resonance).
It gives the low-frequency inertia :math:`J_M + J`, the damping :math:`B + B_M`, :math:`k_g`
and the shaft resonance. :func:`fit_arm_model` fits all joints of a condition together.
The weights and the design spec built on these fits are :mod:`dob_tools.identify.fit`.
"""

import numpy as np
from scipy import optimize

__all__ = ['JointFit', 'initial_guess', 'fit_joint_model', 'model_response', 'resonance',
           'arm_model_response', 'fit_arm_model']


_NAMES = ('J_M', 'J', 'B_M', 'B', 'K_f', 'k_g', 'delay')


def model_response(p, w):
    """Return ``(motor velocity, link angle)`` per torque of the fitted model at ``w``."""
    J_M, J, B_M, B, K, k_g, tau = (p[k] for k in _NAMES)
    s = 1j * np.asarray(w, dtype=float)
    link = J * s ** 2 + B * s + K + k_g
    D = (J_M * s ** 2 + B_M * s + K) * link - K ** 2
    e = np.exp(-s * tau)
    return s * link / D * e, K / D * e


class JointFit(dict):
    """Fitted parameters of one joint and condition (a dict with derived properties)."""

    @property
    def J_total(self):
        """Return the low-frequency inertia seen by the motor ``J_M + J`` [kg m^2]."""
        return self['J_M'] + self['J']

    @property
    def B_total(self):
        """Return ``B + B_M`` [N m s/rad]."""
        return self['B_M'] + self['B']


def resonance(g_v, w, J_tot, B_tot, k_g):
    """Return the frequency of the largest peak of ``|G_v| |J s + B + k_g/s|`` (flexible part)."""
    s = 1j * w
    ratio = np.abs(g_v) * np.abs(J_tot * s + B_tot + k_g / s)
    return float(w[int(np.argmax(ratio))])


def initial_guess(g_v, w, dt):
    """Return parameters read off a motor-velocity response (no prior model needed)."""
    w = np.asarray(w)
    flat = np.abs(g_v) * w                          # ~ 1/J_tot where rigid
    hi = w > 2.0 * w[0]
    k_r = int(np.flatnonzero(hi)[np.argmax(flat[hi])])
    w_r = w[k_r]
    below = np.flatnonzero((w < w_r) & hi)
    w_a = w[below[np.argmin(flat[below])]] if below.size else 0.6 * w_r
    low = w <= max(w[0] * 4.0, 0.3 * w_a)
    J_tot = float(np.median(1.0 / flat[low]))
    J_M = max(J_tot * (w_a / w_r) ** 2, 1e-3 * J_tot)
    J = max(J_tot - J_M, 1e-3 * J_tot)
    return {'J_M': J_M, 'J': J, 'B_M': 0.1 * J_tot, 'B': 0.1 * J_tot, 'K_f': w_a ** 2 * J,
            'k_g': 0.0, 'delay': 1.5 * dt}


def fit_joint_model(frf_v, frf_q, dt, w_max_factor=2.5, p0=None):
    """Fit eq. (19) with gravity stiffness and delay to the measured responses of one joint.

    Parameters
    ----------
    frf_v, frf_q : dob_tools.identify.frf.FRF
        Torque -> motor velocity and torque -> link angle, same lines.
    dt : float
        Sample period [s] (scales the initial delay).
    w_max_factor : float
        Fit up to this multiple of the resonance read off the data.
    p0 : dict, optional
        Start values (default :func:`initial_guess`).

    Returns
    -------
    JointFit
        ``J_M, J, B_M, B, K_f, k_g, delay`` plus ``w_res`` (resonance of the fitted model,
        the largest peak of its flexible part), ``cost`` and ``band``.

    """
    w = frf_v.w
    p0 = dict(p0 or initial_guess(frf_v.G, w, dt))
    w_r0 = resonance(frf_v.G, w, p0['J_M'] + p0['J'], 0.0, 0.0)
    sel = w <= w_max_factor * w_r0
    wf = w[sel]
    gv, gq = frf_v.G[sel], frf_q.G[sel]
    wt_v = np.sqrt(np.clip(frf_v.coherence[sel], 1e-6, 1.0))
    wt_q = np.sqrt(np.clip(frf_q.coherence[sel], 1e-6, 1.0))
    scale = {k: max(abs(v), 1e-6) for k, v in p0.items()}
    scale['k_g'] = max(p0['J_M'] + p0['J'], 1.0)
    scale['delay'] = dt

    def unpack(x):
        p = {k: scale[k] * np.exp(x[i]) for i, k in enumerate(_NAMES[:5])}
        p['k_g'] = scale['k_g'] * x[5]
        p['delay'] = scale['delay'] * x[6]
        return p

    def resid(x):
        mv, mq = model_response(unpack(x), wf)
        rv = np.log(mv / gv) * wt_v
        rq = np.log(mq / gq) * wt_q
        rv = np.angle(np.exp(1j * rv.imag)) * 1j + rv.real
        rq = np.angle(np.exp(1j * rq.imag)) * 1j + rq.real
        return np.concatenate([rv.real, rv.imag, rq.real, rq.imag])

    x0 = np.r_[np.zeros(5), p0['k_g'] / scale['k_g'], p0['delay'] / scale['delay']]
    lb = np.r_[np.full(5, -np.inf), -np.inf, 0.0]
    ub = np.r_[np.full(5, np.inf), np.inf, 20.0]
    res = optimize.least_squares(resid, x0, bounds=(lb, ub), x_scale='jac', max_nfev=2000)
    p = JointFit(unpack(res.x))
    gv_fit = model_response(p, np.geomspace(max(w[0], 1.0), w[-1], 6000))[0]
    p['w_res'] = resonance(gv_fit, np.geomspace(max(w[0], 1.0), w[-1], 6000), p.J_total,
                           p.B_total, p['k_g'])
    p['cost'] = float(res.cost)
    p['band'] = [float(wf[0]), float(wf[-1])]
    return p


def arm_model_response(p, w):
    """Return ``(motor velocity, link angle)`` matrices ``(n, n, W)`` of the linearised arm.

    ``p``: ``J`` and ``K_g`` (``n x n`` symmetric: link inertia and gravity stiffness
    ``dG/dq``), per-joint arrays ``J_M, B_M, B, K_f`` and a scalar ``delay``.
    """
    J, Kg = np.asarray(p['J']), np.asarray(p['K_g'])
    n = J.shape[0]
    K = np.diag(p['K_f'])
    s = 1j * np.asarray(w, dtype=float)[:, None, None]          # (W, 1, 1), batched solve
    top = np.concatenate([J * s ** 2 + np.diag(p['B']) * s + K + Kg,
                          np.broadcast_to(-K, (s.shape[0], n, n))], axis=2)
    bot = np.concatenate([np.broadcast_to(-K, (s.shape[0], n, n)),
                          np.diag(p['J_M']) * s ** 2 + np.diag(p['B_M']) * s + K], axis=2)
    rhs = np.broadcast_to(np.vstack([np.zeros((n, n)), np.eye(n)]), (s.shape[0], 2 * n, n))
    X = np.linalg.solve(np.concatenate([top, bot], axis=1), rhs) * np.exp(-s * p['delay'])
    return np.moveaxis(s * X[:, n:], 0, -1), np.moveaxis(X[:, :n], 0, -1)


def fit_arm_model(mimo, dt, w_max_factor=2.5, starts=(), log_bound=8.0, own_starts=True):
    r"""Fit the linearised eq. (19) of all joints to the open-loop matrices of :class:`MimoFRF`.

    Unknowns: the symmetric link inertia ``J(q0)`` and gravity stiffness ``dG/dq``, per joint
    ``J_M, B_M, B, K_f``, one delay; the structure of the linearisation is exact (Coriolis
    terms vanish at rest), so the coupling is part of the model rather than an error of it.
    Starts from the single-joint fits of the diagonal (:func:`fit_joint_model`). Residuals:
    model minus measurement of every element, relative to :math:`\sqrt{|P_{ii} P_{jj}|}`,
    weighted by the coherence, on the lines up to ``w_max_factor`` times the highest
    resonance. ``starts``: further start points, earlier results of this function (e.g. the
    fits of the arm's other conditions: ``J_M, B_M, B, K_f`` do not depend on the posture);
    ``log_bound``: bound of the logarithms of the unknowns relative to the single fits'
    values (a single fit can lose a link inertia by e^15: on the simulated paper arm at
    10 kg, q2 = 0, J = 1e-5 for a true 32.5; the start points of other conditions need a
    wider bound to stay reachable, see :func:`.pipeline.identify_conditions`);
    ``own_starts=False``: only ``starts`` (not the three starts from the single fits).

    Returns
    -------
    dict
        ``J``, ``K_g`` (lists of lists), ``J_M, B_M, B, K_f`` (lists), ``delay``, per joint
        ``J_total = J_M + J_ii``, ``B_total``, ``k_g = K_g[i][i]``, ``w_locked`` (shaft mode,
        other joints locked) and ``cost``.

    """
    from dob_tools.identify.frf import FRF
    n = mimo.motor_velocity.shape[0]
    w = mimo.w
    singles = []
    for i in range(n):
        ones = np.ones(w.size)
        singles.append(fit_joint_model(FRF(w, mimo.motor_velocity[i, i], ones, ones),
                                       FRF(w, mimo.link_angle[i, i], ones, ones), dt,
                                       w_max_factor))
    w_hi = w_max_factor * max(f['w_res'] for f in singles)
    sel = w <= w_hi
    wf = w[sel]
    pv, pq = mimo.motor_velocity[:, :, sel], mimo.link_angle[:, :, sel]
    coh = np.sqrt(np.clip(mimo.coherence[:, sel], 1e-6, 1.0))        # per excited joint
    nv = np.sqrt(np.abs(np.einsum('iik->ik', pv)[:, None] * np.einsum('iik->ik', pv)[None]))
    nq = np.sqrt(np.abs(np.einsum('iik->ik', pq)[:, None] * np.einsum('iik->ik', pq)[None]))
    iu = np.triu_indices(n, 1)
    j_link = np.array([f['J'] for f in singles])
    jscale = np.mean(j_link)
    kscale = np.mean([f['J_M'] + f['J'] for f in singles])
    base = {k: np.array([f[k] for f in singles]) for k in ('J_M', 'B_M', 'B', 'K_f')}
    for key in ('B_M', 'B'):     # a friction the single fit lost still needs a scale
        base[key] = np.maximum(base[key], 1e-3 * np.array([f.J_total for f in singles]))

    def unpack(x):
        k = 0
        J = np.diag(np.exp(x[k:k + n]) * j_link)
        k += n
        J[iu] = J[iu[::-1]] = x[k:k + len(iu[0])] * jscale
        k += len(iu[0])
        Kg = np.zeros((n, n))
        ti = np.triu_indices(n)
        Kg[ti] = x[k:k + len(ti[0])] * kscale
        Kg = Kg + np.triu(Kg, 1).T
        k += len(ti[0])
        p = {'J': J, 'K_g': Kg}
        for key in ('J_M', 'B_M', 'B', 'K_f'):
            p[key] = base[key] * np.exp(x[k:k + n])
            k += n
        p['delay'] = dt * x[k]
        return p

    def resid(x):
        mv, mq = arm_model_response(unpack(x), wf)
        rv = (mv - pv) / nv * coh[None]
        rq = (mq - pq) / nq * coh[None]
        return np.concatenate([rv.real.ravel(), rv.imag.ravel(), rq.real.ravel(),
                               rq.imag.ravel()])

    kg0 = np.zeros(n * (n + 1) // 2)
    kg0[[sum(range(n, n - i, -1)) for i in range(n)]] = [f['k_g'] / kscale for f in singles]
    x0 = np.r_[np.zeros(n), np.zeros(len(iu[0])), kg0, np.zeros(4 * n),
               np.mean([f['delay'] for f in singles]) / dt]
    lb = np.r_[np.full(x0.size - 1, -float(log_bound)), 0.0]
    ub = np.r_[np.full(x0.size - 1, float(log_bound)), 20.0]
    lb[n:n + len(iu[0])] = ub[n:n + len(iu[0])] = np.inf
    lb[n:n + len(iu[0])] *= -1
    res = None
    # a second start with the friction split evenly guards against the B/B_M local minimum
    even = x0.copy()
    k_b = n + len(iu[0]) + n * (n + 1) // 2 + n
    b_tot = base['B_M'] + base['B']
    even[k_b:k_b + n] = np.log(0.5 * b_tot / base['B_M'])
    even[k_b + n:k_b + 2 * n] = np.log(0.5 * b_tot / base['B'])
    typical = x0.copy()       # friction a quarter of the low-frequency inertia per second
    typical[k_b:k_b + n] = np.log(0.25 * base['J_M'] / base['B_M'])
    typical[k_b + n:k_b + 2 * n] = np.log(0.25 * base['J_M'] / base['B'])

    def pack(q):
        x = np.empty(x0.size)
        Jq, Kq = np.asarray(q['J'], float), np.asarray(q['K_g'], float)
        x[:n] = np.log(np.maximum(np.diag(Jq), 1e-12) / j_link)
        k = n + len(iu[0])
        x[n:k] = Jq[iu] / jscale
        ti = np.triu_indices(n)
        x[k:k + len(ti[0])] = Kq[ti] / kscale
        k += len(ti[0])
        for key in ('J_M', 'B_M', 'B', 'K_f'):
            x[k:k + n] = np.log(np.maximum(np.asarray(q[key], float), 1e-12) / base[key])
            k += n
        x[k] = q['delay'] / dt
        return x

    for start in ([x0, even, typical] if own_starts else []) + [pack(q) for q in starts]:
        r = optimize.least_squares(resid, np.clip(start, lb + 1e-9, ub - 1e-9), bounds=(lb, ub),
                                   x_scale='jac', max_nfev=3000)
        if res is None or r.cost < res.cost:
            res = r
    p = unpack(res.x)
    from dob_tools.identify.truth import locked_resonance
    out = {'J': p['J'].tolist(), 'K_g': p['K_g'].tolist(),
           **{k: p[k].tolist() for k in ('J_M', 'B_M', 'B', 'K_f')},
           'delay': float(p['delay']), 'cost': float(res.cost),
           'band': [float(wf[0]), float(wf[-1])], 'joints': []}
    for i in range(n):
        out['joints'].append({
            'J_total': float(p['J_M'][i] + p['J'][i, i]), 'J_link': float(p['J'][i, i]),
            'J_M': float(p['J_M'][i]), 'B_total': float(p['B_M'][i] + p['B'][i]),
            'B': float(p['B'][i]), 'B_M': float(p['B_M'][i]),
            'k_g': float(p['K_g'][i, i]), 'K_f': float(p['K_f'][i]),
            'w_locked': locked_resonance(p['J'][i, i], p['J_M'][i], p['K_f'][i],
                                         p['K_g'][i, i])})
    return out
