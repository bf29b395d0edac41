# dob_tools/identify/frf.py - closed-loop-safe frequency-response estimation (scipy.signal)
r"""Frequency responses from closed-loop data with the excitation as the reference.

With the loop closed, ``u = r + C(y)`` and ``y = P u + v`` (``v``: sensor noise and
quantisation, fed back through ``C``). The plain estimate :math:`S_{uy}/S_{uu}` is biased
towards :math:`-1/C` wherever ``v`` matters, because ``u`` is correlated with ``v``. The
excitation ``r`` is not, so the indirect (joint input-output) estimate

.. math:: \hat P = \frac{S_{ry}}{S_{ru}}

is consistent (the controller's response cancels in the ratio). Spectra are Welch
cross-spectral densities of :func:`scipy.signal.csd`; for a periodic multisine the segment is
one period with a rectangular window (every line on a bin, no leakage) and only the excited
lines are kept; for other excitations a Hann window with half overlap and the bins where the
excitation has power. The coherence :math:`|S_{ry}|^2/(S_{rr} S_{yy})` of
:func:`scipy.signal.coherence` says how much of ``y`` the excitation explains.
"""

import dataclasses

import numpy as np
from scipy import signal

__all__ = ['FRF', 'estimate_frf', 'estimate_joint_frfs']


@dataclasses.dataclass
class FRF:
    """An estimated frequency response on its grid.

    Attributes
    ----------
    w : ndarray
        Frequencies [rad/s].
    G : ndarray, complex
        Response.
    coherence : ndarray
        Coherence of the excitation with the output, in [0, 1].
    coherence_u : ndarray
        Coherence of the excitation with the input torque.
    label : str
        What it is (e.g. ``'joint1: torque -> motor velocity'``).

    """

    w: np.ndarray
    G: np.ndarray
    coherence: np.ndarray
    coherence_u: np.ndarray
    label: str = ''


def estimate_frf(r, u, y, dt, period=None, min_rel_power=1e-3, label=''):
    """Estimate ``y/u`` as ``S_ry / S_ru`` with the excitation ``r`` as the reference.

    Parameters
    ----------
    r, u, y : ndarray, shape (N,)
        Excitation, input torque and output, sampled at ``dt``, transients already cut.
    dt : float > 0
        Sample period [s].
    period : float, optional
        Multisine period [s]: one-period rectangular segments, excited lines only. Without
        it: Hann segments of ``N/8`` samples, half overlap.
    min_rel_power : float
        Keep bins where ``S_rr`` exceeds this fraction of its maximum.
    label : str
        Stored in the result.

    Returns
    -------
    FRF

    """
    r, u, y = (np.asarray(a, dtype=float) for a in (r, u, y))
    fs = 1.0 / dt
    if period is not None:
        nper = int(round(period / dt))
        if abs(nper * dt - period) > 1e-6 * dt * nper:
            raise ValueError(f'{label}: the multisine period {period!r} s is not a whole number '
                             f'of samples of {dt!r} s (its lines would leak)')
        if r.size < nper:
            raise ValueError(f'{label}: {r.size} samples hold no full period of {nper}')
        n_use = (r.size // nper) * nper
        r, u, y = r[:n_use], u[:n_use], y[:n_use]
        kw = {'fs': fs, 'window': 'boxcar', 'nperseg': nper, 'noverlap': 0,
              'detrend': False}
    else:
        nper = max(256, r.size // 8)
        kw = {'fs': fs, 'window': 'hann', 'nperseg': nper, 'noverlap': nper // 2,
              'detrend': 'constant'}
    f, t_all, coh, s_rr = _ratio_to_reference(r, np.vstack([y, u]), kw)
    s_ry, s_ru = t_all[0] * s_rr, t_all[1] * s_rr
    c_y, c_u = coh[0], coh[1]
    keep = (f > 0) & (s_rr > min_rel_power * np.max(s_rr)) & (np.abs(s_ru) > 0)
    return FRF(w=2 * np.pi * f[keep], G=s_ry[keep] / s_ru[keep], coherence=c_y[keep],
               coherence_u=c_u[keep], label=label)


def estimate_joint_frfs(rec, joint, skip=None, period=None):
    """Return ``{'motor_velocity': FRF, 'link_angle': FRF}`` of one excited joint of a run.

    Parameters
    ----------
    rec : dob_tools.identify.harness.Recording
        The run (from the harness or read from a bag).
    joint : int
        Index of the excited joint.
    skip : float, optional
        Seconds cut from the start of the excitation (transient); default one period (or 10 %
        of the excitation window without a period).
    period : float, optional
        Multisine period [s]; default from ``rec.meta['excitation']`` when it is a multisine.

    """
    exc = (rec.meta.get('excitation') or {}).get(rec.names[joint], {})
    if period is None and exc.get('type') == 'multisine':
        period = float(exc['period'])
    r = rec.excitation[:, joint]
    on = np.flatnonzero(r != 0.0)
    if on.size == 0:
        raise ValueError(f'joint {rec.names[joint]} was not excited in this run')
    dt = rec.dt
    start = int(on[0])
    end = int(on[-1]) + 1
    if period is not None:
        start += int(round((period if skip is None else skip) / dt))
    else:
        start += int(round((0.1 * (end - start) * dt if skip is None else skip) / dt))
    sl = slice(start, end)
    u = rec.total_torque[sl, joint]
    name = rec.names[joint]
    return {'motor_velocity': estimate_frf(r[sl], u, rec.motor_velocity[sl, joint], dt, period,
                                           label=f'{name}: torque -> motor velocity'),
            'link_angle': estimate_frf(r[sl], u, rec.position[sl, joint], dt, period,
                                       label=f'{name}: torque -> link angle')}


@dataclasses.dataclass
class MimoFRF:
    """Open-loop frequency-response matrices estimated from one run per excited joint.

    Attributes
    ----------
    w : ndarray
        Frequencies [rad/s].
    motor_velocity, link_angle : ndarray, complex, shape (n, n, len(w))
        ``[i, j]``: output of joint ``i`` per torque of joint ``j`` (all other torques zero).
    coherence : ndarray, shape (n, len(w))
        Per experiment ``j``: the smallest coherence of its excitation with any output.
    names : tuple of str
        Joint names.

    """

    w: np.ndarray
    motor_velocity: np.ndarray
    link_angle: np.ndarray
    coherence: np.ndarray
    names: tuple = ()


def _ratio_to_reference(r, x, kw):
    """Return ``S_rx / S_rr`` (responses to the excitation), the coherences and ``S_rr``.

    ``x`` is ``(k, N)``: all outputs of a run in one :func:`scipy.signal.csd` and one
    :func:`scipy.signal.welch` call (the coherence :math:`|S_{rx}|^2/(S_{rr} S_{xx})` from
    the same spectra, as :func:`scipy.signal.coherence` computes it).
    """
    f, s_rr = signal.welch(r, **kw)
    _, s_rx = signal.csd(r[None, :], x, **kw)
    _, s_xx = signal.welch(x, **kw)
    safe = np.where(s_rr > 0, s_rr, 1.0)
    coh = np.abs(s_rx) ** 2 / safe / np.where(s_xx > 0, s_xx, 1.0)
    return f, s_rx / safe, coh, s_rr


def estimate_mimo_frf(recs, skip=None, period=None):
    r"""Estimate the open-loop matrices from ``n`` runs, run ``j`` exciting joint ``j``.

    For each run ``j`` and line, the responses of all torques and outputs to its excitation,
    :math:`T_{ru} = S_{ru}/S_{rr}`, :math:`T_{ry} = S_{ry}/S_{rr}`, form the columns of
    ``U`` and ``Y``; then :math:`P = Y U^{-1}` - the multi-reference form of the closed-loop-safe
    estimate (each controller's response cancels), giving the plant with every *other torque
    zero*, which the per-joint ratio of :func:`estimate_frf` (other joints in their loops)
    does not separate from the loops.

    Parameters
    ----------
    recs : list of Recording
        One run per joint, in joint order, the same multisine lines in each.
    skip, period : float, optional
        As :func:`estimate_joint_frfs`.

    """
    n = len(recs[0].names)
    if len(recs) != n:
        raise ValueError(f'{n} joints need {n} runs (one per excited joint), got {len(recs)}')
    cols_u, cols_v, cols_q, cohs = [], [], [], []
    w_ref = None
    for j, rec in enumerate(recs):
        exc = (rec.meta.get('excitation') or {}).get(rec.names[j], {})
        per = period if period is not None else float(exc['period'])
        dt = rec.dt
        nper = int(round(per / dt))
        r = rec.excitation[:, j]
        on = np.flatnonzero(r != 0.0)
        if on.size == 0:
            raise ValueError(f'run {j}: joint {rec.names[j]} was not excited')
        start = int(on[0]) + int(round((per if skip is None else skip) / dt))
        end = start + ((int(on[-1]) + 1 - start) // nper) * nper
        if end <= start:
            raise ValueError(f'run {j}: no full period after the transient')
        sl = slice(start, end)
        kw = {'fs': 1.0 / dt, 'window': 'boxcar', 'nperseg': nper, 'noverlap': 0,
              'detrend': False}
        x = np.concatenate([rec.total_torque[sl].T, rec.motor_velocity[sl].T,
                            rec.position[sl].T])                     # (3 n, N)
        f, t_all, c_all, s_rr = _ratio_to_reference(r[sl], x, kw)
        cu, cv, cq = t_all[:n], t_all[n:2 * n], t_all[2 * n:]
        ch = np.minimum(c_all[n:2 * n], c_all[2 * n:])
        keep = (f > 0) & (s_rr > 1e-3 * np.max(s_rr))
        w = 2 * np.pi * f[keep]
        if w_ref is None:
            w_ref = w
        elif w.shape != w_ref.shape or not np.allclose(w, w_ref):
            raise ValueError(f'run {j}: its excited lines differ from run 0 (same multisine '
                             'band and period needed)')
        cols_u.append(np.array(cu)[:, keep])
        cols_v.append(np.array(cv)[:, keep])
        cols_q.append(np.array(cq)[:, keep])
        cohs.append(np.min(np.array(ch)[:, keep], axis=0))
    U = np.stack(cols_u, axis=1)          # (n joints, n runs, W)
    V = np.stack(cols_v, axis=1)
    Q = np.stack(cols_q, axis=1)
    Uinv = np.linalg.inv(np.moveaxis(U, -1, 0))      # (W, n, n)
    pv = np.moveaxis(np.moveaxis(V, -1, 0) @ Uinv, 0, -1)
    pq = np.moveaxis(np.moveaxis(Q, -1, 0) @ Uinv, 0, -1)
    return MimoFRF(w=w_ref, motor_velocity=pv, link_angle=pq, coherence=np.array(cohs),
                   names=tuple(recs[0].names))
