# dob_tools/analysis.py - metrics, paper comparison and report of the DOB experiments (ROS-free).
"""Analyse the recorded experiments of Yun & Su (2014), Sec. IV.C, Figs. 9-11, plus a profile swap.

Each experiment is a rosbag2-style MCAP bag directory ``<out>/<name>/`` with the topic
``/dob_controller/controller_state`` (``dob_msgs/msg/ControllerState``) and a JSON sidecar
``<out>/<name>.json`` written by ``run_experiments`` (format ``dob_experiment_sidecar/1``: the
run's entry of the experiment file, the live controller parameters, process exit statuses). The
bags are decoded with the schema they embed (:func:`mcap_ros2.reader.read_ros2_messages`), so no
ROS installation is needed.

Metrics are plain functions over numpy arrays: :func:`steady_state_amplitude`,
:func:`step_max_deviation` and :func:`swap_analysis`. :func:`analyse` applies to every run the
metrics its own entry names (``metrics:``; never a figure-name rule), keys the results by run
name, refuses metrics over a gap in the recorded controller state, pairs the binomial and
optimal run of each ``compare`` group and compares them with the paper;
:func:`linear_step_bound` gives an independent bound from the
linear nominal loop; :func:`write_report` writes ``report.md``, ``results.json`` and the figures.
"""

import glob
import json
import math
import os

import numpy as np

__all__ = [
    'AnalysisError', 'CONTROLLER_STATE_TOPIC', 'PAPER', 'TABLE_B1', 'analyse', 'find_mcap',
    'format_table', 'linear_step_bound', 'run_prediction', 'load_controller_state',
    'load_sidecars', 'step_max_deviation',
    'steady_state_amplitude', 'swap_analysis', 'write_report',
]

CONTROLLER_STATE_TOPIC = '/dob_controller/controller_state'

#: Relative difference from the paper above which a measured value is flagged.
TOLERANCE = 0.2

#: Paper values, per joint in message order (joint1, joint2). Fig. 11 maxima in rad.
PAPER = {
    'fig9': {'metric': 'amplitude', 'ratio': None,
             'note': 'optimal (solid) smaller than binomial (dotted); no number given'},
    'fig10': {'metric': 'amplitude', 'ratio': [3.0, 3.0],
              'note': 'errors by the proposed DOB "about 3 times smaller"'},
    'fig11': {'metric': 'max_deviation', 'binomial': [0.0095, 0.0053],
              'optimal': [0.003, 0.0026], 'ratio': [0.0095 / 0.003, 0.0053 / 0.0026],
              'note': 'maximum deviation from equilibrium after a 1 N m step at t = 20 s'},
}

#: Nominal models and PD gains per joint (Table B-I, nominal inertia / friction of the design).
TABLE_B1 = {'J_n': [200.0, 130.0], 'B_n': [80.0, 80.0], 'kp': [1200.0, 1800.0],
            'kd': [1000.0, 900.0], 'binomial_cutoff': [8.2 / 3.0, 6.2 / 3.0]}

#: Q-filter denominators of eqs. (25), (26); numerator = denominator minus s^3.
Q_OPT_DEN = [[1.0, 8.2, 28.8476, 48.2734], [1.0, 6.2, 16.6408, 21.2412]]

SIDES = ('link', 'motor')
PROFILES = ('binomial', 'optimal')


# ---------------------------------------------------------------------------------------------
# Loading

def find_mcap(bag_dir):
    """Return the MCAP file of a bag directory (``<name>_0.mcap`` preferred).

    Parameters
    ----------
    bag_dir : str
        Bag directory ``<out>/<name>/``.

    Returns
    -------
    str
        Path of the MCAP file.

    Raises
    ------
    FileNotFoundError
        If the directory holds no ``.mcap`` file.
    """
    name = os.path.basename(os.path.normpath(bag_dir))
    first = os.path.join(bag_dir, f'{name}_0.mcap')
    if os.path.isfile(first):
        return first
    files = sorted(glob.glob(os.path.join(bag_dir, '*.mcap')))
    if not files:
        raise FileNotFoundError(f'no .mcap file in {bag_dir}')
    return files[0]


def load_controller_state(bag_dir, topic=CONTROLLER_STATE_TOPIC):
    """Read the controller state of one bag into numpy arrays.

    Parameters
    ----------
    bag_dir : str
        Bag directory holding ``metadata.yaml`` and ``<name>_0.mcap``.
    topic : str, optional
        Topic of ``dob_msgs/msg/ControllerState``.

    Returns
    -------
    dict
        ``t`` (n,) header stamps [s], sorted; ``joints`` names (from the first message);
        ``error``, ``reference``, ``position``, ``d_hat``, ``tau``, ``pd_torque`` dicts of
        joint name -> (n,) arrays ([rad], [N m]; NaN where a message lacks the joint);
        ``active_profile`` (n,) list of str; ``dob_enabled`` (n,) bool array.

    Raises
    ------
    ValueError
        If the bag has no message on ``topic``.
    """
    from mcap_ros2.reader import read_ros2_messages

    fields = {'error': 'error', 'reference': 'reference', 'position': 'position',
              'd_hat': 'disturbance_estimate', 'tau': 'total_torque', 'pd_torque': 'pd_torque'}
    stamps, profiles, enabled, rows, joints = [], [], [], [], None
    for item in read_ros2_messages(find_mcap(bag_dir), topics=[topic]):
        msg = item.ros_msg
        stamps.append(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
        profiles.append(str(msg.active_profile))
        enabled.append(bool(msg.dob_enabled))
        by_name = {j.name: j for j in msg.joints}
        if joints is None:
            joints = [j.name for j in msg.joints]
        rows.append([[float(getattr(by_name[n], f)) if n in by_name else math.nan
                      for f in fields.values()] for n in joints])
    if not stamps:
        raise ValueError(f'no {topic} message in {bag_dir}')
    order = np.argsort(np.asarray(stamps), kind='stable')
    data = np.asarray(rows, dtype=float)[order]          # (n, joints, fields)
    out = {'t': np.asarray(stamps)[order], 'joints': joints,
           'active_profile': [profiles[i] for i in order],
           'dob_enabled': np.asarray(enabled, dtype=bool)[order]}
    for k, key in enumerate(fields):
        out[key] = {n: data[:, i, k] for i, n in enumerate(joints)}
    return out


class AnalysisError(ValueError):
    """Bad input of the analysis (missing directory, no experiment, malformed sidecar)."""


SIDECAR_FORMAT = 'dob_experiment_sidecar/1'
_METRIC_FIELDS = {'amplitude': ('frequency', 'periods'), 'max_deviation': ('t_step',),
                  'swap': ('frequency', 'window')}


def _check_sidecar(path, car):
    """Raise :class:`AnalysisError` naming ``path`` and the key if ``car`` is malformed."""
    def bad(key, why):
        raise AnalysisError(f'{path}: {key}: {why}')

    if car.get('format') != SIDECAR_FORMAT:
        bad('format', f'must be {SIDECAR_FORMAT!r}, got {car.get("format")!r} (re-run the '
                      'experiment with run_experiments)')
    for key in ('name', 'status'):
        if not isinstance(car.get(key), str) or not car[key]:
            bad(key, f'must be a non-empty string, got {car.get(key)!r}')
    run = car.get('run')
    if not isinstance(run, dict):
        bad('run', 'must be the run entry (a mapping)')
    metrics = run.get('metrics')
    if not isinstance(metrics, list):
        bad('run.metrics', f'must be a list, got {metrics!r}')
    for i, m in enumerate(metrics):
        kind = m.get('type') if isinstance(m, dict) else None
        if kind not in _METRIC_FIELDS:
            bad(f'run.metrics[{i}].type', f'must be one of {", ".join(_METRIC_FIELDS)}, got '
                                          f'{kind!r}')
        for key in _METRIC_FIELDS[kind]:
            v = m.get(key, {'periods': 1, 'window': 1.0}.get(key))
            if key == 'periods':
                if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                    bad(f'run.metrics[{i}].periods', f'must be an integer >= 1, got {v!r}')
            elif isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v < 0 or (key != 't_step' and v == 0):
                bad(f'run.metrics[{i}].{key}', f'must be a finite number > 0, got {v!r}')
        if kind == 'swap' and not isinstance(run.get('swap'), dict):
            bad('run.swap', 'a swap metric needs the swap of the run')
    if car['name'] != os.path.splitext(os.path.basename(path))[0]:
        bad('name', f'{car["name"]!r} does not match the file name')


def load_sidecars(out_dir):
    """Return the sidecars of ``run_experiments`` in ``out_dir``, sorted by run name.

    Parameters
    ----------
    out_dir : str
        Directory holding ``<name>.json`` and ``<name>/``.

    Returns
    -------
    list of dict
        One sidecar per run; JSON files that are not sidecars (``results.json``,
        ``experiments.json``) are skipped.

    Raises
    ------
    AnalysisError
        If ``out_dir`` does not exist or holds no sidecar, or a sidecar is malformed (names the
        file and the key).
    """
    if not os.path.isdir(out_dir):
        raise AnalysisError(f'{out_dir}: no such directory')
    cars = []
    for path in sorted(glob.glob(os.path.join(out_dir, '*.json'))):
        stem = os.path.splitext(path)[0]
        try:
            with open(path, encoding='utf-8') as f:
                car = json.load(f)
        except OSError as err:
            raise AnalysisError(f'{path}: cannot read: {err.strerror}') from None
        except ValueError as err:
            if os.path.isdir(stem):
                raise AnalysisError(f'{path}: not JSON: {err}') from None
            continue
        if not isinstance(car, dict):
            if os.path.isdir(stem):
                raise AnalysisError(f'{path}: must be a JSON object (a sidecar)')
            continue
        if not str(car.get('format', '')).startswith('dob_experiment_sidecar') and not (
                os.path.isdir(stem) and 'name' in car):
            continue
        _check_sidecar(path, car)
        car['_path'] = path
        cars.append(car)
    if not cars:
        raise AnalysisError(f'{out_dir}: no experiment (no sidecar <name>.json of '
                            'run_experiments)')
    return cars


# ---------------------------------------------------------------------------------------------
# Metrics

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


# ---------------------------------------------------------------------------------------------
# Linear nominal bound

def _joint_value(sidecar, keys, name, index, default):
    """Per-joint number from the sidecar (dict keyed by joint name, or list), else the default."""
    for key in keys:
        val = (sidecar or {}).get(key)
        if isinstance(val, dict) and name in val:
            return float(val[name])
        if isinstance(val, (list, tuple)) and index < len(val):
            return float(val[index])
    return float(default[index]) if index < len(default) else math.nan


def linear_step_bound(J_n, B_n, kp, kd, q_num, q_den, step=1.0, t_end=30.0, n=30001):
    r"""Peak error of the linear nominal loop for a torque step, and the PD static deflection.

    .. math:: e(s) = -\frac{P_n(s)\,(1 - Q(s))}{1 + P_n(s) C(s)}\,\frac{d}{s},\quad
              P_n = \frac{1}{J_n s^2 + B_n s},\quad C = K_p + K_d s

    Parameters
    ----------
    J_n, B_n : float > 0
        Nominal inertia [kg m^2] and viscous friction [N m s/rad].
    kp, kd : float > 0
        PD gains [N m/rad], [N m s/rad].
    q_num, q_den : array_like
        Q-filter coefficients, highest power first.
    step : float, optional
        Step size [N m].
    t_end : float > 0, optional
        Simulated horizon [s].
    n : int, optional
        Number of time samples.

    Returns
    -------
    dict
        ``peak`` max ``|e|`` [rad], ``t_peak`` [s], ``pd_static`` = ``step/kp`` [rad].
    """
    import control as ct

    s = ct.tf('s')
    p_n = 1 / (J_n * s**2 + B_n * s)
    c = kp + kd * s
    q = ct.tf(q_num, q_den)
    g = ct.minreal(-p_n * (1 - q) / (1 + p_n * c), verbose=False)
    t = np.linspace(0.0, t_end, n)
    resp = ct.step_response(g * step, t)
    y = np.squeeze(resp.outputs)
    k = int(np.argmax(np.abs(y)))
    return {'peak': float(abs(y[k])), 't_peak': float(t[k]), 'pd_static': step / kp}


def _bounds(joints, sidecar):
    """Linear-model bounds per joint for the binomial and optimal filters of the paper."""
    out = {}
    for i, name in enumerate(joints):
        J_n = _joint_value(sidecar, ('J_n', 'inertia'), name, i, TABLE_B1['J_n'])
        B_n = _joint_value(sidecar, ('B_n', 'damping'), name, i, TABLE_B1['B_n'])
        kp = _joint_value(sidecar, ('kp', 'Kp'), name, i, TABLE_B1['kp'])
        kd = _joint_value(sidecar, ('kd', 'Kd'), name, i, TABLE_B1['kd'])
        wc = _joint_value(sidecar, ('binomial_cutoffs',), name, i, TABLE_B1['binomial_cutoff'])
        row = {'J_n': J_n, 'B_n': B_n, 'kp': kp, 'kd': kd, 'binomial_cutoff': wc}
        if not all(math.isfinite(v) for v in row.values()):
            out[name] = row
            continue
        den_b = np.poly([-wc] * 3)
        row['binomial'] = linear_step_bound(J_n, B_n, kp, kd, den_b[1:], den_b)
        if i < len(Q_OPT_DEN):
            den = np.asarray(Q_OPT_DEN[i])
            row['optimal'] = linear_step_bound(J_n, B_n, kp, kd, den[1:], den)
        row['pd_static'] = 1.0 / kp
        out[name] = row
    return out


def run_prediction(sidecar, posture_q2=0.0):
    """Linear prediction of a run's first metric for the filters it actually loaded.

    Two-mass joint of eq. (19) at the link inertia of the posture (the runs hold ``q = 0``),
    PD with D on the motor velocity, observer on the motor velocity
    (:func:`dob_controller.loop_analysis.disturbance_response`), with the live filter of the
    run's active profile at start (``live_parameters.start``). Only for runs whose first metric
    is ``amplitude`` (one sinusoidal term per joint: ``A |G(j w)|``) or ``max_deviation`` (one
    step term per joint: ``A max |g_step(t)|``), without a swap.

    Returns
    -------
    dict
        ``{joint: {'predicted': value [rad], 'J': link inertia}}``; empty if not applicable.
    """
    import control
    from dob_controller.loop_analysis import disturbance_response, PAPER_JOINTS
    from dob_controller.qfilter import QFilter

    run = sidecar['run']
    dist = run.get('disturbance')
    metrics = run.get('metrics') or []
    if not dist or not metrics or run.get('swap') or metrics[0]['type'] not in (
            'amplitude', 'max_deviation'):
        return {}
    kind = 'sinusoid' if metrics[0]['type'] == 'amplitude' else 'step'
    sim_joints = (sidecar.get('joints') or {}).get('simulator') or []
    live = (sidecar.get('live_parameters') or {}).get('start') or {}
    ctl_joints = list(live.get('joints') or [])
    out = {}
    t = np.linspace(0.0, 10.0, 10001)
    for i, name in enumerate(ctl_joints[:len(PAPER_JOINTS)]):
        terms = [term for term in dist['terms']
                 if term['joint'] == '*' or term['joint'] == name
                 or (isinstance(term['joint'], int) and term['joint'] < len(sim_joints)
                     and sim_joints[term['joint']] == name)]
        num, den = live.get(f'{name}.q_num'), live.get(f'{name}.q_den')
        if len(terms) != 1 or terms[0]['type'] != kind or not num or not den:
            continue
        jm = PAPER_JOINTS[i]
        J = float(jm.link_inertia(posture_q2, 0.0))
        G = disturbance_response(jm, J, QFilter(num, den), dist['side'])
        amp = abs(float(terms[0]['amplitude']))
        if kind == 'sinusoid':
            value = amp * float(abs(control.evalfr(G, 1j * float(terms[0]['frequency']))))
        else:
            value = amp * float(np.max(np.abs(control.step_response(G, t).outputs)))
        out[name] = {'predicted': value, 'J': J}
    return out


# ---------------------------------------------------------------------------------------------
# Analysis

def _gaps(t, rate_hz):
    """Missing samples in a stream that should have one sample per ``1/rate_hz``."""
    if t.size < 2 or not rate_hz:
        return {'gaps': 0, 'missing': 0}
    steps = np.round(np.diff(t) * float(rate_hz)).astype(int)
    big = steps[steps > 1]
    return {'gaps': int(big.size), 'missing': int(np.sum(big - 1))}


def _deployed(live):
    """Active profile and live filter per joint from a parameter dump."""
    if not live:
        return None
    joints = list(live.get('joints') or [])
    return {'active_profile': live.get('active_profile'),
            'filters': {j: {'num': live.get(f'{j}.q_num'), 'den': live.get(f'{j}.q_den')}
                        for j in joints}}


def _metric(m, data, run):
    """Per-joint values of one metric entry of the run."""
    out = {}
    for n in data['joints']:
        if m['type'] == 'amplitude':
            out[n] = steady_state_amplitude(data['t'], data['error'][n],
                                            2 * math.pi / float(m['frequency']),
                                            int(m.get('periods', 1)))
        elif m['type'] == 'max_deviation':
            out[n] = step_max_deviation(data['t'], data['error'][n], float(m['t_step']))
        elif m['type'] == 'swap':
            out[n] = swap_analysis(data['t'], data['error'][n], data['tau'][n],
                                   data['d_hat'][n], float(run['swap']['at']),
                                   2 * math.pi / float(m['frequency']),
                                   profiles=data['active_profile'],
                                   window=float(m.get('window', 1.0)))
    return out


def _base(car):
    """Return the fields of a sidecar that every result carries."""
    run = car['run']
    cmp_ = run.get('compare') or {}
    return {'name': car['name'], 'figure': run.get('figure'), 'profile': run.get('profile'),
            'side': run.get('side'), 'description': run.get('description'),
            'group': cmp_.get('group'), 'filter': cmp_.get('filter'),
            'duration': run.get('duration'), 'rate_hz': run.get('rate_hz'),
            'timing': run.get('timing'), 'swap': run.get('swap'),
            'metric': (run.get('metrics') or [{}])[0].get('type'),
            'controller_params': car.get('controller_params'),
            'deployed': {k: _deployed(v)
                         for k, v in (car.get('live_parameters') or {}).items()},
            'step_times': [float(m['t_step']) for m in run.get('metrics') or []
                           if m.get('type') == 'max_deviation'],
            'loop_start': car.get('loop_start'), 'sidecar': car.get('_path'), 'joints': {},
            'metrics': {}}


def _analyse_one(car, data):
    """Metrics of one run, as its entry asks."""
    run = car['run']
    exp = _base(car)
    exp['samples'] = int(data['t'].size)
    exp['active_profiles'] = sorted(set(data['active_profile']))
    exp['gaps'] = _gaps(data['t'], run.get('rate_hz'))
    if exp['gaps']['missing']:
        raise ValueError(f'{exp["gaps"]["missing"]} controller_state samples missing in '
                         f'{exp["gaps"]["gaps"]} gap(s) of the bag: metrics refused')
    for k, m in enumerate(run.get('metrics') or []):
        values = _metric(m, data, run)
        exp['metrics'][m['type'] if m['type'] not in exp['metrics'] else f'{m["type"]}_{k}'] = \
            values
        if k == 0:
            exp['joints'] = values
    return exp


def _rel(measured, paper):
    """Relative difference ``measured/paper - 1``."""
    return measured / paper - 1.0


def _compare(experiments):
    """Binomial / optimal rows per comparison group and joint, with paper values and flags."""
    rows = []
    groups = {}
    for exp in experiments.values():
        if exp.get('group') and exp.get('filter') in PROFILES:
            groups.setdefault(exp['group'], {})[exp['filter']] = exp
    for group, pair in sorted(groups.items()):
        first = next(iter(pair.values()))
        figure, side, metric = first.get('figure'), first.get('side'), first.get('metric')
        paper = PAPER.get(figure, {})
        names = []
        for exp in pair.values():
            names += [n for n in exp['joints'] if n not in names]
        for i, n in enumerate(names):
            row = {'group': group, 'figure': figure, 'side': side, 'joint': n,
                   'metric': metric}
            for prof in PROFILES:
                exp = pair.get(prof)
                row[f'{prof}_run'] = exp['name'] if exp else None
                val = (exp['joints'].get(n, {}).get(metric)
                       if exp and 'error' not in exp and exp.get('metric') == metric else None)
                row[prof] = val
                row[f'paper_{prof}'] = (paper[prof][i] if prof in paper and i < len(paper[prof])
                                        else None)
            b, o = row['binomial'], row['optimal']
            row['ratio'] = b / o if b is not None and o is not None and o > 0 else None
            pr = paper.get('ratio')
            row['paper_ratio'] = pr[i] if pr and i < len(pr) else None
            flags = []
            for prof in PROFILES:
                m, p = row[prof], row[f'paper_{prof}']
                if m is not None and p is not None and abs(_rel(m, p)) > TOLERANCE:
                    flags.append(f'{prof} {_rel(m, p):+.0%} vs paper')
            if row['ratio'] is not None:
                if row['ratio'] < 1.0:
                    flags.append('pattern: optimal not smaller than binomial')
                if (row['paper_ratio'] is not None
                        and abs(_rel(row['ratio'], row['paper_ratio'])) > TOLERANCE):
                    flags.append(f'ratio {_rel(row["ratio"], row["paper_ratio"]):+.0%} vs paper')
            elif b is None or o is None:
                flags.append('missing ' + ' and '.join(p for p in PROFILES if row[p] is None))
            row['flags'] = flags
            rows.append(row)
    return rows


def _params_summary(live):
    """Gains, nominal model, binomial cutoffs and profile filters from a parameter dump."""
    out = {}
    names = {'kp': 'kp', 'kd': 'kd', 'nominal_inertia': 'J_n', 'nominal_damping': 'B_n'}
    for joint in live.get('joints') or []:
        for src, dst in names.items():
            if live.get(f'{joint}.{src}') is not None:
                out.setdefault(dst, {})[joint] = float(live[f'{joint}.{src}'])
        for prof in live.get('profiles') or []:
            num = live.get(f'profile.{prof}.{joint}.q_num')
            den = live.get(f'profile.{prof}.{joint}.q_den')
            if num and den:
                out.setdefault('filters', {}).setdefault(prof, {})[joint] = (
                    [float(v) for v in num], [float(v) for v in den])
        den = live.get(f'profile.binomial.{joint}.q_den')
        if den and len(den) == 4:
            out.setdefault('binomial_cutoffs', {})[joint] = float(den[1]) / float(den[0]) / 3
    return out


def analyse(out_dir):
    """Analyse every run of ``out_dir`` (its sidecars and bags) and compare with the paper.

    Parameters
    ----------
    out_dir : str
        Directory of the sidecars ``<name>.json`` and bags ``<name>/`` of ``run_experiments``.

    Returns
    -------
    dict
        ``experiments``: run name -> its fields, ``deployed`` (file list and live filters at
        start / end, from the controller's parameter services), ``metrics`` (every metric of
        its entry, per joint), ``joints`` (its first metric) or ``error``;
        ``comparison``: rows per comparison group and joint with ``binomial``, ``optimal``,
        ``ratio``, paper values and ``flags``; ``linear_bound``: per joint the PD static
        deflection and the linear nominal peaks for a 1 N m step; ``prediction``: run name ->
        joint -> linear prediction of its first metric; ``binomial_cutoffs`` used;
        ``_series``: the loaded arrays per run (for the plots; not written to JSON).

    Raises
    ------
    AnalysisError
        If ``out_dir`` does not exist, holds no experiment or a sidecar is malformed.
    """
    experiments, series, predictions = {}, {}, {}
    joints, bound_live, first_live = [], None, None
    for car in load_sidecars(out_dir):
        name = car['name']
        if car['status'] != 'ok':
            exp = _base(car)
            exp['error'] = f'run failed: {car.get("reason")}'
            experiments[name] = exp
            continue
        try:
            data = load_controller_state(os.path.join(out_dir, name))
        except Exception as exc:  # noqa: B902 - a torn or unfinished bag is reported, not fatal
            exp = _base(car)
            exp['error'] = f'{type(exc).__name__}: {exc}'
            experiments[name] = exp
            continue
        try:
            exp = _analyse_one(car, data)
        except ValueError as exc:
            exp = _base(car)
            exp['error'] = str(exc)
        experiments[name] = exp
        series[name] = data
        joints += [n for n in data['joints'] if n not in joints]
        live = (car.get('live_parameters') or {}).get('start') or {}
        first_live = first_live or live
        if bound_live is None and exp.get('metric') == 'max_deviation':
            bound_live = live
        if 'error' not in exp:
            try:
                predictions[name] = run_prediction(car)
            except (ValueError, ImportError) as exc:
                predictions[name] = {'error': str(exc)}
    params = _params_summary(bound_live or first_live or {})
    cutoffs = params.get('binomial_cutoffs') or {}
    source = ('live parameters of the controller (run sidecar)' if params
              else 'Table B-I defaults')
    return {'out_dir': os.path.abspath(out_dir), 'experiments': experiments,
            'comparison': _compare(experiments), 'joints': joints,
            'binomial_cutoffs': cutoffs or None,
            'linear_bound': _bounds(joints or ['joint1', 'joint2'], params),
            'prediction': predictions, 'linear_bound_source': source,
            'tolerance': TOLERANCE, 'paper': PAPER, '_series': series}


# ---------------------------------------------------------------------------------------------
# Report

def _fmt(x, spec='.4g'):
    """Format a number for the tables ('-' for missing)."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return '-'
    return format(x, spec)


def format_table(results):
    """Markdown table of the binomial / optimal comparison groups against the paper.

    Parameters
    ----------
    results : dict
        Output of :func:`analyse`.

    Returns
    -------
    str
        One row per comparison group and joint.
    """
    lines = ['| group | figure | side | joint | metric | binomial [rad] | paper | optimal [rad] '
             '| paper | ratio b/o | paper ratio | flags |',
             '|---|---|---|---|---|---|---|---|---|---|---|---|']
    for r in results['comparison']:
        lines.append(
            f'| {r["group"]} | {r["figure"] or "-"} | {r["side"] or "-"} | {r["joint"]} '
            f'| {r["metric"]} | {_fmt(r["binomial"])} | {_fmt(r["paper_binomial"])} '
            f'| {_fmt(r["optimal"])} | {_fmt(r["paper_optimal"])} | {_fmt(r["ratio"], ".3g")} '
            f'| {_fmt(r["paper_ratio"], ".3g")} | {"; ".join(r["flags"]) or "ok"} |')
    return '\n'.join(lines)


def _jsonable(obj):
    """Copy of ``obj`` with numpy scalars as floats and non-finite floats as None."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items() if not str(k).startswith('_')}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    return obj


def _style(profile):
    """Line style of the paper: binomial dotted, optimal solid."""
    return {'binomial': ':', 'optimal': '-'}.get(profile, '--')


def _plot_grid(results, figure, exps, path):
    """Error plots of the runs of one figure label: rows = joints, columns = sides."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    series = results['_series']
    joints = results['joints']
    sides = sorted({str(e.get('side')) for e in exps},
                   key=lambda s: (s not in SIDES, SIDES.index(s) if s in SIDES else 0, s))
    fig, axes = plt.subplots(len(joints), len(sides), squeeze=False, sharex=True,
                             figsize=(5.5 * len(sides), 3.0 * len(joints)))
    for c, side in enumerate(sides):
        for r, name in enumerate(joints):
            ax = axes[r][c]
            for exp in exps:
                data = series[exp['name']]
                if str(exp.get('side')) != side or name not in data['error']:
                    continue
                ax.plot(data['t'], data['error'][name], _style(exp.get('filter')),
                        label=exp['name'], lw=1.2)
            steps = {ts for e in exps for ts in e.get('step_times', [])}
            for ts in steps:
                ax.axvline(ts, color='grey', lw=0.8)
            ax.set_title(f'{name}' + ('' if side == 'None' else f', {side} side'))
            ax.set_ylabel('error [rad]')
            ax.grid(True)
            ax.legend(fontsize='small')
        axes[-1][c].set_xlabel('time [s]')
    fig.suptitle(f'{figure or "runs without a figure"}: errors')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _plot_swap(results, exp, path):
    """Error and d_hat around the swap, one column per joint, a vertical line at the switch."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    data = results['_series'][exp['name']]
    joints = data['joints']
    fig, axes = plt.subplots(2, len(joints), squeeze=False, sharex=True,
                             figsize=(5.5 * len(joints), 6.0))
    t = data['t']
    to = (exp.get('swap') or {}).get('to')
    for c, name in enumerate(joints):
        m = exp['metrics'].get('swap', {}).get(name, {})
        ts = m.get('t_switch', (exp.get('swap') or {}).get('at') or 0.0)
        half = 10.0
        sel = (t >= ts - half) & (t <= ts + half)
        for r, (key, label) in enumerate((('error', 'error [rad]'),
                                          ('d_hat', 'd_hat [N m]'))):
            ax = axes[r][c]
            ax.plot(t[sel], data[key][name][sel], lw=1.2, label=key)
            if key == 'd_hat':
                ax.plot(t[sel], data['tau'][name][sel], lw=0.8, alpha=0.6, label='tau')
            ax.axvline(ts, color='red', lw=0.9, label=f'swap to {to} at {ts:.3f} s')
            ax.set_ylabel(label)
            ax.set_title(f'{name}: {key}')
            ax.grid(True)
            ax.legend(fontsize='small')
        axes[-1][c].set_xlabel('time [s]')
    fig.suptitle(f'Profile swap ({exp["name"]})')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _filter_text(f):
    den = f.get('den') if f else None
    return '-' if not den else '[' + ', '.join(f'{float(v):.6g}' for v in den) + ']'


def _report_md(results, figures):
    """Text of report.md."""
    cut = results.get('binomial_cutoffs')
    lb = results['linear_bound']
    exps = results['experiments']
    lines = ['# DOB experiments vs. Yun & Su (2014), Sec. IV.C', '',
             f'Bags: `{results["out_dir"]}`. Flags: measured value differs from the paper by '
             f'more than {results["tolerance"]:.0%}, or the pattern differs (ratio < 1).', '',
             'Binomial cutoffs (live, profile binomial) [rad/s]: '
             + (', '.join(f'{k} = {v:.4g}' for k, v in cut.items()) if cut else
                'not in the live parameters; Table defaults '
                + ', '.join(f'{v["binomial_cutoff"]:.4g}' for v in lb.values())), '',
             '## Paper vs measured', '',
             'Each run names its metric in its entry of the experiment file: amplitude = '
             'half peak-to-peak over the last period(s) of the excitation; max_deviation = '
             'max |e(t) - e(t_step^-)| after the step. Rows pair the binomial and optimal run of '
             'one comparison group.', '', format_table(results), '']
    for fig_key, paper in PAPER.items():
        lines.append(f'- {fig_key}: {paper["note"]}')
    lines += ['', "## Deployed filters (as loaded: the controller's parameter services after "
              'start-up and at the end of the run)', '',
              '| run | parameter files | active profile start -> end | joint '
              '| live Q denominator at start | at end |', '|---|---|---|---|---|---|']
    for name, e in exps.items():
        dep = e.get('deployed') or {}
        start, end = dep.get('start') or {}, dep.get('end') or {}
        files = ', '.join(f'`{p}`' for p in e.get('controller_params') or []) or '-'
        prof = f'{start.get("active_profile", "-")} -> {end.get("active_profile", "-")}'
        for j in (start.get('filters') or {'-': None}):
            lines.append(f'| {name} | {files} | {prof} | {j} '
                         f'| {_filter_text((start.get("filters") or {}).get(j))} '
                         f'| {_filter_text((end.get("filters") or {}).get(j))} |')
            files, prof = '"', '"'
    lines += ['', '## Runs', '',
              '| name | figure | profile | side | joint | metric | value [rad] '
              '| max abs / t_max | first stamps |', '|---|---|---|---|---|---|---|---|---|']
    for name, e in exps.items():
        ls = e.get('loop_start') or {}
        start_txt = ('0 s on every loop topic' if ls.get('complete')
                     else f'late: {ls.get("late")}' if ls else '-')
        if 'error' in e:
            lines.append(f'| {name} | {e.get("figure") or "-"} | {e.get("profile")} '
                         f'| {e.get("side") or "-"} | - | - | error: {e["error"]} | - | - |')
            continue
        for n, m in e['joints'].items():
            if e['metric'] == 'amplitude':
                val, extra = m['amplitude'], f'{m["max_abs"]:.4g}'
            elif e['metric'] == 'max_deviation':
                val, extra = m['max_deviation'], f't = {m["t_max"]:.3f} s'
            else:
                continue
            lines.append(f'| {name} | {e.get("figure") or "-"} | {e["profile"]} '
                         f'| {e.get("side") or "-"} | {n} | {e["metric"]} | {val:.4g} '
                         f'| {extra} | {start_txt} |')
    swaps = [e for e in exps.values() if 'swap' in e.get('metrics', {})]
    if swaps:
        lines += ['', '## Profile swap', '',
                  '| name | joint | t_switch [s] | max delta tau at switch [N m] '
                  '| typical / max before | max delta d_hat at switch [N m] '
                  '| typical / max before | amplitude before [rad] '
                  '| after [rad] |', '|---|---|---|---|---|---|---|---|---|']
        for e in swaps:
            for n, m in e['metrics']['swap'].items():
                lines.append(
                    f'| {e["name"]} | {n} | {m["t_switch"]:.4f} | {m["tau_jump"]:.4g} '
                    f'| {m["tau_typical"]:.3g} / {m["tau_typical_max"]:.3g} '
                    f'| {m["d_hat_jump"]:.4g} | {m["d_hat_typical"]:.3g} / '
                    f'{m["d_hat_typical_max"]:.3g} | {_fmt(m["amplitude_before"])} '
                    f'| {_fmt(m["amplitude_after"])} |')
    lines += ['', '## Linear-model bound (1 N m step)', '',
              'e(s) = -P_n (1 - Q) / (1 + P_n C) * 1/s with P_n = 1/(J_n s^2 + B_n s), '
              'C = Kp + Kd s, Q from eqs. (25)/(26) (optimal) and 1 - s^3/(s + wc)^3 '
              '(binomial). The PD-alone static deflection 1/Kp bounds the deviation; a paper '
              'maximum above it cannot come from these gains. Gains and model from: '
              f'{results.get("linear_bound_source", "-")}.', '',
              '| joint | J_n | B_n | Kp | Kd | wc | 1/Kp [rad] | linear peak binomial [rad] '
              '| linear peak optimal [rad] | simulated binomial / optimal [rad] '
              '| paper binomial / optimal [rad] | paper above 1/Kp |',
              '|---|---|---|---|---|---|---|---|---|---|---|---|']
    fig11 = {}
    for r in results['comparison']:
        if r['figure'] == 'fig11':
            fig11.setdefault(r['joint'], []).append(r)
    for i, (n, b) in enumerate(lb.items()):
        sim = '; '.join(f'{r["group"]}: {_fmt(r["binomial"])} / {_fmt(r["optimal"])}'
                        for r in fig11.get(n, [])) or '-'
        pap = PAPER['fig11']
        pap_s, above = '-', '-'
        if i < len(pap['binomial']):
            pap_s = f'{pap["binomial"][i]:.4g} / {pap["optimal"][i]:.4g}'
            pd = b.get('pd_static')
            above = ('-' if pd is None else ', '.join(
                f'{prof}: {"yes" if pap[prof][i] > pd else "no"} '
                f'({pap[prof][i] / pd:.3g} x)' for prof in PROFILES))
        lines.append(
            f'| {n} | {b["J_n"]:.4g} | {b["B_n"]:.4g} | {b["kp"]:.4g} | {b["kd"]:.4g} '
            f'| {b["binomial_cutoff"]:.4g} | {_fmt(b.get("pd_static"))} '
            f'| {_fmt(b.get("binomial", {}).get("peak"))} '
            f'| {_fmt(b.get("optimal", {}).get("peak"))} | {sim} | {pap_s} | {above} |')
    pred = {k: v for k, v in (results.get('prediction') or {}).items() if v and 'error' not in v}
    if pred:
        lines += ['', '## Linear prediction of the loop as deployed', '',
                  "Independent check of each run's first metric: the two-mass joint of eq. (19) "
                  'at the link inertia of the held posture (q = 0), P on the link angle, D and '
                  'observer on the motor velocity, the live filter of the run '
                  '(`dob_controller.loop_analysis.disturbance_response`). At the link side the '
                  'observer sees the disturbance only through the shaft, so the error is set by '
                  'the shaft compliance and the PD loop, and the Q-filter shape hardly matters; '
                  'at the motor side the observer sees it directly and the low-frequency 1 - Q '
                  'decides.', '',
                  '| run | side | joint | profile | metric | linear prediction [rad] '
                  '| simulated [rad] | simulated / predicted |',
                  '|---|---|---|---|---|---|---|---|']
        for name, per_joint in pred.items():
            e = exps[name]
            for n, v in per_joint.items():
                sim = (e.get('joints', {}).get(n) or {}).get(e['metric'])
                ratio = sim / v['predicted'] if sim is not None and v['predicted'] > 0 else None
                lines.append(f'| {name} | {e.get("side")} | {n} | {e.get("profile")} '
                             f'| {e["metric"]} | {_fmt(v["predicted"])} | {_fmt(sim)} '
                             f'| {_fmt(ratio, ".3f")} |')
    if figures:
        lines += ['', '## Figures', '']
        lines += [f'![{os.path.basename(p)}]({os.path.basename(p)})' for p in figures]
    return '\n'.join(lines) + '\n'


def write_report(results, out_dir):
    """Write ``report.md``, ``results.json`` and the PNG figures.

    Parameters
    ----------
    results : dict
        Output of :func:`analyse`.
    out_dir : str
        Report directory (created if needed).

    Returns
    -------
    list of str
        Paths written: report.md, results.json, then ``<figure>_errors.png`` per figure label
        (``runs_errors.png`` for runs without one) and ``<run>_swap.png`` per swap run.
    """
    os.makedirs(out_dir, exist_ok=True)
    series = results.get('_series', {})
    by_figure = {}
    for e in results['experiments'].values():
        if e['name'] in series and 'error' not in e and e.get('metric') in ('amplitude',
                                                                            'max_deviation'):
            by_figure.setdefault(e.get('figure'), []).append(e)
    figures = []
    for figure, exps in sorted(by_figure.items(), key=lambda kv: str(kv[0])):
        figures.append(_plot_grid(results, figure, exps, os.path.join(
            out_dir, f'{figure or "runs"}_errors.png')))
    for e in results['experiments'].values():
        if e['name'] in series and 'error' not in e and 'swap' in e.get('metrics', {}):
            figures.append(_plot_swap(results, e, os.path.join(out_dir,
                                                               f'{e["name"]}_swap.png')))
    md = os.path.join(out_dir, 'report.md')
    with open(md, 'w') as f:
        f.write(_report_md(results, figures))
    js = os.path.join(out_dir, 'results.json')
    with open(js, 'w') as f:
        json.dump(_jsonable(results), f, indent=2)
    return [md, js] + figures
