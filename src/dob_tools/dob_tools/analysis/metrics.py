# dob_tools/analysis/metrics.py - the metrics of a run: plain functions over numpy arrays.
"""Metrics of the recorded error (Yun & Su 2014, Figs. 9-11) and of a profile swap.

:func:`steady_state_amplitude` (Figs. 9, 10), :func:`step_max_deviation` (Fig. 11),
:func:`swap_analysis` (the bumpless swap), :func:`envelope_growth` (a slow mode that grows or
decays after a kick) and :func:`sample_gaps` (missing samples, which
refuse the metrics of a run).
"""

import math

import numpy as np

__all__ = ['envelope_growth', 'steady_state_amplitude', 'step_max_deviation', 'swap_analysis',
           'sample_gaps']


def steady_state_amplitude(t, e, period, n_periods=1):
    """Half peak-to-peak and max ``|e|`` of a periodic error over its last full period(s).

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times [s], increasing.
    e : array_like, shape (n,)
        Error [rad].
    period : float > 0
        Period of the excitation [s], e.g. ``2*pi/0.4`` for Fig. 9, ``2*pi/0.5`` for Fig. 10.
    n_periods : int >= 1, optional
        Number of periods at the end of the record to use.

    Returns
    -------
    dict
        ``amplitude`` (half peak-to-peak) [rad], ``max_abs`` [rad], ``mean`` [rad],
        ``t_start``, ``t_end`` [s] of the window.

    Raises
    ------
    ValueError
        If the record is shorter than ``n_periods * period``.
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(e, dtype=float)
    span = n_periods * period
    if t.size < 2 or t[-1] - t[0] < span * (1.0 - 1e-9):
        raise ValueError(f'record of {t[-1] - t[0] if t.size else 0:.3g} s is shorter than '
                         f'{n_periods} period(s) of {period:.3g} s')
    mask = (t >= t[-1] - span) & np.isfinite(e)
    w = e[mask]
    return {'amplitude': 0.5 * float(w.max() - w.min()), 'max_abs': float(np.abs(w).max()),
            'mean': float(w.mean()), 't_start': float(t[mask][0]), 't_end': float(t[-1])}


def step_max_deviation(t, e, t_step):
    """Maximum deviation of the error from its pre-step equilibrium.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times [s], increasing.
    e : array_like, shape (n,)
        Error [rad].
    t_step : float
        Time of the step [s]; ``e(t_step^-)`` is the last sample before it.

    Returns
    -------
    dict
        ``max_deviation`` = max ``|e(t) - e(t_step^-)|`` over ``t >= t_step`` [rad],
        ``t_max`` [s] where it occurs, ``e_pre`` [rad], ``signed`` deviation at ``t_max`` [rad].

    Raises
    ------
    ValueError
        If there is no sample before or none after ``t_step``.
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(e, dtype=float)
    before = np.nonzero(t < t_step)[0]
    after = np.nonzero((t >= t_step) & np.isfinite(e))[0]
    if before.size == 0 or after.size == 0:
        raise ValueError(f'step at {t_step} s is not inside the record')
    e_pre = float(e[before[-1]])
    dev = e[after] - e_pre
    k = int(np.argmax(np.abs(dev)))
    return {'max_deviation': float(abs(dev[k])), 't_max': float(t[after[k]]), 'e_pre': e_pre,
            'signed': float(dev[k])}


def _switch_index(t, swap_at, profiles=None):
    """Index of the first sample of the new profile (from ``profiles``, else ``t >= swap_at``)."""
    if profiles is not None and len(profiles):
        changed = [i for i, p in enumerate(profiles) if p != profiles[0]]
        if changed:
            return changed[0]
    idx = np.nonzero(np.asarray(t) >= swap_at)[0]
    return int(idx[0]) if idx.size else len(t) - 1


def swap_analysis(t, e, tau, d_hat, swap_at, period, profiles=None, window=1.0):
    """Torque / estimate jump at a profile swap and the error amplitude before and after it.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times [s].
    e, tau, d_hat : array_like, shape (n,)
        Error [rad], total torque [N m], disturbance estimate [N m].
    swap_at : float
        Requested swap time [s]; the first sample whose ``profiles`` entry differs from the
        first one is used as the switch when ``profiles`` is given and changes.
    period : float > 0
        Period of the excitation [s] for the error amplitudes.
    profiles : sequence of str, optional
        Active profile per sample.
    window : float > 0, optional
        Length [s] before the switch over which the typical per-cycle change is taken.

    Returns
    -------
    dict
        ``t_switch`` [s]; ``tau_jump``, ``d_hat_jump``: max ``|delta|`` over the cycle of the
        switch and the next one [N m]; ``tau_typical``, ``d_hat_typical``: median ``|delta|``
        per cycle in ``window`` before [N m]; ``tau_typical_max``, ``d_hat_typical_max``: the
        maxima there; ``tau_jump_ratio``, ``d_hat_jump_ratio``: jump / typical max;
        ``amplitude_before`` (period before the switch), ``amplitude_after`` (last period) [rad].
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(e, dtype=float)
    i = max(1, _switch_index(t, swap_at, profiles))
    out = {'t_switch': float(t[i]), 'swap_at': float(swap_at)}
    before = np.nonzero((t >= t[i] - window) & (t < t[i]))[0]
    before = before[before >= 1]
    for key, x in (('tau', tau), ('d_hat', d_hat)):
        dx = np.abs(np.diff(np.asarray(x, dtype=float)))      # dx[k] = |x[k+1] - x[k]|
        jump = float(np.nanmax(dx[i - 1:i + 1]))
        typ = dx[before - 1] if before.size else np.array([math.nan])
        out[f'{key}_jump'] = jump
        out[f'{key}_typical'] = float(np.nanmedian(typ))
        out[f'{key}_typical_max'] = float(np.nanmax(typ))
        tmax = out[f'{key}_typical_max']
        out[f'{key}_jump_ratio'] = jump / tmax if tmax > 0 else math.inf
    pre = (t >= t[i] - period) & (t < t[i])
    out['amplitude_before'] = (0.5 * float(np.ptp(e[pre])) if np.count_nonzero(pre) > 1
                               else math.nan)
    try:
        out['amplitude_after'] = steady_state_amplitude(t[i:], e[i:], period)['amplitude']
    except ValueError:
        out['amplitude_after'] = 0.5 * float(np.ptp(e[i:]))
    return out


def envelope_growth(t, e, t_start, window=20.0, segment=2.0, floor=1e-6):
    """Envelope of the error after ``t_start``: first vs last window, and its fitted growth rate.

    The envelope of a stretch of the record is its half peak-to-peak (so a constant offset does
    not count). ``early`` is the envelope of ``[t_start, t_start + window]``, ``late`` that of
    the last ``window`` of the record. The record from ``t_start`` is cut into consecutive
    segments of ``segment`` seconds (longer than the period of the mode); the growth rate is
    the least-squares slope of the log of their envelopes against their mid times, over the
    segments whose envelope is at least ``floor`` times the largest (a decay into the
    numerical floor would otherwise flatten the fit).

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times [s], increasing.
    e : array_like, shape (n,)
        Error [rad].
    t_start : float
        Start of the envelope [s] (the end of the kick).
    window : float > 0, optional
        Length of the first and last window [s].
    segment : float > 0, optional
        Length of the segments of the fit [s].
    floor : float, optional
        Relative envelope below which a segment is left out of the fit.

    Returns
    -------
    dict
        ``early``, ``late`` [rad]; ``ratio`` = late / early; ``rate`` [1/s] (> 0: grows);
        ``time_constant`` = 1 / |rate| [s]; ``segments`` fitted; ``grows`` (``ratio > 1``);
        ``t_start``, ``t_end``, ``window`` [s].

    Raises
    ------
    ValueError
        If the record after ``t_start`` is shorter than two windows.
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(e, dtype=float)
    keep = (t >= t_start) & np.isfinite(e)
    t, e = t[keep], e[keep]
    if t.size < 2 or t[-1] - t[0] < 2 * window * (1.0 - 1e-9):
        raise ValueError(f'record after t_start = {t_start:g} s is shorter than two windows of '
                         f'{window:g} s')

    def env(mask):
        return 0.5 * float(np.ptp(e[mask])) if np.count_nonzero(mask) > 1 else math.nan

    early = env(t <= t[0] + window)
    late = env(t >= t[-1] - window)
    k = np.floor((t - t[0]) / segment).astype(int)
    n = int((t[-1] - t[0]) // segment)               # full segments only
    mids = t[0] + segment * (np.arange(n) + 0.5)
    envs = np.array([env(k == i) for i in range(n)])
    ok = np.isfinite(envs) & (envs > 0)
    ok &= envs >= floor * (envs[ok].max() if ok.any() else 0.0)
    rate = (float(np.polyfit(mids[ok], np.log(envs[ok]), 1)[0]) if np.count_nonzero(ok) > 1
            else math.nan)
    return {'early': early, 'late': late, 'ratio': late / early if early > 0 else math.inf,
            'rate': rate, 'time_constant': 1.0 / abs(rate) if rate else math.inf,
            'segments': int(np.count_nonzero(ok)), 'grows': bool(late > early),
            't_start': float(t[0]), 't_end': float(t[-1]), 'window': float(window)}


def sample_gaps(t, rate_hz):
    """Missing samples in a stream that should have one sample per ``1/rate_hz``.

    >>> sample_gaps(np.array([0.0, 0.001, 0.004]), 1000.0)
    {'gaps': 1, 'missing': 2}
    """
    if t.size < 2 or not rate_hz:
        return {'gaps': 0, 'missing': 0}
    steps = np.round(np.diff(t) * float(rate_hz)).astype(int)
    big = steps[steps > 1]
    return {'gaps': int(big.size), 'missing': int(np.sum(big - 1))}
