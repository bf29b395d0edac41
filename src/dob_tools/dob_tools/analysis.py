# dob_tools/analysis.py - metrics, paper comparison and report of the DOB experiments (ROS-free).
"""Analyse the recorded experiments of Yun & Su (2014), Sec. IV.C, Figs. 9-11, plus a profile swap.

Each experiment is a rosbag2-style MCAP bag directory ``<out>/<name>/`` with the topic
``/dob_controller/controller_state`` (``dob_msgs/msg/ControllerState``) and a JSON sidecar
``<out>/<name>.json`` written by the runner. The bags are decoded with the schema they embed
(:func:`mcap_ros2.reader.read_ros2_messages`), so no ROS installation is needed.

Metrics are plain functions over numpy arrays: :func:`steady_state_amplitude` (Figs. 9 and 10),
:func:`step_max_deviation` (Fig. 11) and :func:`swap_analysis` (the profile swap run).
:func:`analyse` applies them to every sidecar found, forms the binomial / optimal ratios and
compares them with the paper; :func:`linear_step_bound` gives an independent bound from the
linear nominal loop; :func:`write_report` writes ``report.md``, ``results.json`` and the figures.
"""

import glob
import json
import math
import os

import numpy as np

__all__ = [
    'CONTROLLER_STATE_TOPIC', 'PAPER', 'TABLE_B1', 'analyse', 'find_mcap', 'format_table',
    'linear_step_bound', 'load_controller_state', 'load_sidecars', 'step_max_deviation',
    'steady_state_amplitude', 'swap_analysis', 'write_report',
]

CONTROLLER_STATE_TOPIC = '/dob_controller/controller_state'

#: Frequencies of the paper's excitations [rad/s]: Fig. 9 reference, Fig. 10 disturbance.
REFERENCE_FREQ = 0.4
DISTURBANCE_FREQ = 0.5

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


def load_sidecars(out_dir):
    """Return the runner's sidecars of ``out_dir`` (JSON files with ``name`` and ``figure``).

    Parameters
    ----------
    out_dir : str
        Directory holding ``<name>.json`` and ``<name>/``.

    Returns
    -------
    list of dict
        Sidecars sorted by file name; other JSON files (``results.json``) are skipped.
    """
    cars = []
    for path in sorted(glob.glob(os.path.join(out_dir, '*.json'))):
        try:
            with open(path) as f:
                car = json.load(f)
        except (OSError, ValueError):
            continue
        if isinstance(car, dict) and 'name' in car and 'figure' in car:
            cars.append(car)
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


def _controller_params(path):
    """Per-joint gains, nominal model and binomial cutoffs from a controller parameter YAML.

    Parameters
    ----------
    path : str or None
        ``ros__parameters`` file of the controller (the sidecar's ``controller_params``).

    Returns
    -------
    dict
        ``kp``, ``kd``, ``J_n``, ``B_n``, ``binomial_cutoffs``: joint name -> value; empty
        when the file is absent or unreadable.
    """
    import yaml

    if not path or not os.path.isfile(path):
        return {}
    try:
        with open(path) as f:
            doc = yaml.safe_load(f) or {}
    except (OSError, yaml.YAMLError):
        return {}
    params = {}
    for node in doc.values():
        if isinstance(node, dict) and isinstance(node.get('ros__parameters'), dict):
            params.update(node['ros__parameters'])
    out = {}
    names = {'kp': 'kp', 'kd': 'kd', 'nominal_inertia': 'J_n', 'nominal_damping': 'B_n'}
    for joint in params.get('joints', []):
        for src, dst in names.items():
            if f'{joint}.{src}' in params:
                out.setdefault(dst, {})[joint] = float(params[f'{joint}.{src}'])
        for prof in params.get('profiles', []):
            num = params.get(f'profile.{prof}.{joint}.q_num')
            den_p = params.get(f'profile.{prof}.{joint}.q_den')
            if num and den_p:
                out.setdefault('filters', {}).setdefault(prof, {})[joint] = (
                    [float(v) for v in num], [float(v) for v in den_p])
        den = params.get(f'profile.binomial.{joint}.q_den')
        if den and len(den) == 4:
            out.setdefault('binomial_cutoffs', {})[joint] = float(den[1]) / float(den[0]) / 3
    return out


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


def deployed_predictions(joints, filters, posture_q2=0.0):
    """Linear predictions of Figs. 10-11 for the loop the controller runs.

    Two-mass joint of eq. (19) at the link inertia of the posture (the experiments hold
    ``q = 0``), PD with D on the motor velocity, observer on the motor velocity
    (:func:`dob_controller.loop_analysis.disturbance_response`): the amplitude of the error for
    a 1 N m sinusoid at 0.5 rad/s and the peak error after a 1 N m step, at the link side and
    at the motor side, per profile.

    Parameters
    ----------
    joints : list of str
        Joint names, in the order of the paper's joints (Tables B-I, C-I).
    filters : dict
        ``{profile: {joint: (num, den)}}``.
    posture_q2 : float
        Elbow angle of the posture [rad].

    Returns
    -------
    dict
        ``{joint: {side: {profile: {'fig10': amplitude, 'fig11': peak}}}}`` [rad].

    """
    import control
    from dob_controller.loop_analysis import disturbance_response, PAPER_JOINTS
    from dob_controller.qfilter import QFilter

    out = {}
    t = np.linspace(0.0, 10.0, 10001)
    for i, name in enumerate(joints[:len(PAPER_JOINTS)]):
        jm = PAPER_JOINTS[i]
        J = float(jm.link_inertia(posture_q2, 0.0))
        for side in ('link', 'motor'):
            for prof, per_joint in filters.items():
                if name not in per_joint:
                    continue
                q = QFilter(*per_joint[name])
                G = disturbance_response(jm, J, q, side)
                amp = float(abs(control.evalfr(G, 0.5j)))
                peak = float(np.max(np.abs(control.step_response(G, t).outputs)))
                out.setdefault(name, {}).setdefault(side, {})[prof] = {
                    'fig10': amp, 'fig11': peak, 'J': J}
    return out


# ---------------------------------------------------------------------------------------------
# Analysis

def _period(sidecar, figure):
    """Excitation period [s] of an experiment."""
    if figure == 'fig10' or sidecar.get('disturbance') == 'sine':
        return 2 * math.pi / float(sidecar.get('disturbance_freq', DISTURBANCE_FREQ))
    return 2 * math.pi / float(sidecar.get('reference_freq', REFERENCE_FREQ))


def _analyse_one(sidecar, data):
    """Metrics per joint of one experiment."""
    figure = sidecar.get('figure')
    exp = {k: sidecar.get(k) for k in ('name', 'figure', 'profile', 'side', 'disturbance',
                                       'step_time', 'duration', 'rate_hz', 'swap_at',
                                       'swap_to')}
    exp['binomial_cutoffs'] = sidecar.get('binomial_cutoffs')
    exp['joints'] = {}
    exp['samples'] = int(data['t'].size)
    profiles = sorted(set(data['active_profile']))
    exp['active_profiles'] = profiles
    if figure in ('fig9', 'fig10'):
        exp['metric'] = 'amplitude'
        exp['period'] = _period(sidecar, figure)
        for n in data['joints']:
            exp['joints'][n] = steady_state_amplitude(data['t'], data['error'][n], exp['period'])
    elif figure == 'fig11':
        exp['metric'] = 'max_deviation'
        t_step = float(sidecar.get('step_time', 20.0))
        for n in data['joints']:
            exp['joints'][n] = step_max_deviation(data['t'], data['error'][n], t_step)
    elif figure == 'swap':
        exp['metric'] = 'swap'
        exp['period'] = _period(sidecar, figure)
        swap_at = sidecar.get('swap_at')
        swap_at = float(swap_at) if swap_at is not None else 0.5 * float(data['t'][-1])
        for n in data['joints']:
            exp['joints'][n] = swap_analysis(data['t'], data['error'][n], data['tau'][n],
                                             data['d_hat'][n], swap_at, exp['period'],
                                             profiles=data['active_profile'])
    else:
        exp['metric'] = None
    return exp


def _rel(measured, paper):
    """Relative difference ``measured/paper - 1``."""
    return measured / paper - 1.0


def _compare(experiments):
    """Binomial / optimal rows per figure, joint and side, with paper values and flags."""
    rows = []
    groups = {}
    for exp in experiments:
        if exp.get('figure') in PAPER and exp.get('profile') in PROFILES and 'error' not in exp:
            key = (exp['figure'], exp.get('side'))
            groups.setdefault(key, {})[exp['profile']] = exp
    for (figure, side), pair in sorted(groups.items(), key=lambda kv: (kv[0][0],
                                                                       str(kv[0][1]))):
        paper = PAPER[figure]
        metric = paper['metric']
        names = []
        for exp in pair.values():
            names += [n for n in exp['joints'] if n not in names]
        for i, n in enumerate(names):
            row = {'figure': figure, 'side': side, 'joint': n, 'metric': metric}
            for prof in PROFILES:
                exp = pair.get(prof)
                val = exp['joints'].get(n, {}).get(metric) if exp else None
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


def analyse(out_dir):
    """Analyse every experiment of ``out_dir`` and compare it with the paper.

    Parameters
    ----------
    out_dir : str
        Directory of the runner's sidecars ``<name>.json`` and bags ``<name>/``.

    Returns
    -------
    dict
        ``experiments``: per sidecar its fields and ``joints`` -> metric dict (or ``error``);
        ``comparison``: rows per figure / side / joint with ``binomial``, ``optimal``,
        ``ratio``, paper values and ``flags``; ``linear_bound``: per joint the PD static
        deflection and the linear nominal peaks for a 1 N m step; ``binomial_cutoffs`` used;
        ``_series``: the loaded arrays per experiment name (for the plots; not written to JSON).
    """
    experiments, series = [], {}
    joints, cutoffs, bound_car = [], {}, None
    for car in load_sidecars(out_dir):
        bag = os.path.join(out_dir, car['name'])
        try:
            data = load_controller_state(bag)
        except Exception as exc:  # noqa: B902 - a torn or unfinished bag is reported, not fatal
            experiments.append({'name': car['name'], 'figure': car.get('figure'),
                                'profile': car.get('profile'), 'side': car.get('side'),
                                'error': f'{type(exc).__name__}: {exc}', 'joints': {}})
            continue
        try:
            exp = _analyse_one(car, data)
        except ValueError as exc:
            exp = {'name': car['name'], 'figure': car.get('figure'),
                   'profile': car.get('profile'), 'side': car.get('side'), 'error': str(exc),
                   'joints': {}}
        experiments.append(exp)
        series[car['name']] = data
        joints += [n for n in data['joints'] if n not in joints]
        if isinstance(car.get('binomial_cutoffs'), dict):
            cutoffs.update(car['binomial_cutoffs'])
        if bound_car is None or car.get('figure') == 'fig11':
            bound_car = car
    bound_car = dict(bound_car or {})
    params = _controller_params(bound_car.get('controller_params'))
    source = ('sidecar / ' + bound_car['controller_params'] if params
              else 'sidecar / Table B-I defaults')
    cutoffs = cutoffs or params.get('binomial_cutoffs') or {}
    params.update({k: v for k, v in bound_car.items() if k in ('kp', 'Kp', 'kd', 'Kd', 'J_n',
                                                               'B_n', 'inertia', 'damping')})
    params['binomial_cutoffs'] = cutoffs or None
    return {'out_dir': os.path.abspath(out_dir), 'experiments': experiments,
            'comparison': _compare(experiments), 'joints': joints,
            'binomial_cutoffs': cutoffs or None,
            'linear_bound': _bounds(joints or ['joint1', 'joint2'], params),
            'deployed_prediction': deployed_predictions(joints or ['joint1', 'joint2'],
                                                        params.get('filters') or {}),
            'linear_bound_source': source,
            'tolerance': TOLERANCE, 'paper': PAPER, '_series': series}


# ---------------------------------------------------------------------------------------------
# Report

def _fmt(x, spec='.4g'):
    """Format a number for the tables ('-' for missing)."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return '-'
    return format(x, spec)


def format_table(results):
    """Markdown table of the paper comparison.

    Parameters
    ----------
    results : dict
        Output of :func:`analyse`.

    Returns
    -------
    str
        One row per figure / disturbance side / joint.
    """
    lines = ['| figure | side | joint | metric | binomial [rad] | paper | optimal [rad] | paper '
             '| ratio b/o | paper ratio | flags |',
             '|---|---|---|---|---|---|---|---|---|---|---|']
    for r in results['comparison']:
        lines.append(
            f'| {r["figure"]} | {r["side"] or "-"} | {r["joint"]} | {r["metric"]} '
            f'| {_fmt(r["binomial"])} | {_fmt(r["paper_binomial"])} | {_fmt(r["optimal"])} '
            f'| {_fmt(r["paper_optimal"])} | {_fmt(r["ratio"], ".3g")} '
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


def _by(results, figure):
    """Experiments of a figure that loaded, with their series."""
    series = results.get('_series', {})
    return [(e, series[e['name']]) for e in results['experiments']
            if e.get('figure') == figure and e['name'] in series]


def _style(profile):
    """Line style of the paper: binomial dotted, optimal solid."""
    return {'binomial': ':', 'optimal': '-'}.get(profile, '--')


def _plot_grid(results, figure, path, title):
    """Error plots of one figure: rows = joints, columns = disturbance sides."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    exps = _by(results, figure)
    if not exps:
        return None
    joints = results['joints']
    sides = [s for s in SIDES if any(e.get('side') == s for e, _ in exps)]
    sides += sorted({str(e.get('side')) for e, _ in exps if e.get('side') not in SIDES})
    if figure == 'fig9':
        sides = [None]
    fig, axes = plt.subplots(len(joints), len(sides), squeeze=False, sharex=True,
                             figsize=(5.5 * len(sides), 3.0 * len(joints)))
    for c, side in enumerate(sides):
        for r, name in enumerate(joints):
            ax = axes[r][c]
            for exp, data in exps:
                if side is not None and str(exp.get('side')) != str(side):
                    continue
                if name in data['error']:
                    ax.plot(data['t'], data['error'][name], _style(exp.get('profile')),
                            label=f'{exp.get("profile")} ({exp["name"]})', lw=1.2)
            if figure == 'fig11' and exps[0][0].get('step_time') is not None:
                ax.axvline(exps[0][0]['step_time'], color='grey', lw=0.8)
            where = '' if side is None else f', {side} side'
            ax.set_title(f'{name}{where}')
            ax.set_ylabel('error [rad]')
            ax.grid(True)
            ax.legend(fontsize='small')
        axes[-1][c].set_xlabel('time [s]')
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _plot_swap(results, path):
    """Error and d_hat around the swap, one column per joint, a vertical line at the switch."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    exps = _by(results, 'swap')
    if not exps:
        return None
    exp, data = exps[0]
    joints = data['joints']
    fig, axes = plt.subplots(2, len(joints), squeeze=False, sharex=True,
                             figsize=(5.5 * len(joints), 6.0))
    t = data['t']
    for c, name in enumerate(joints):
        m = exp['joints'].get(name, {})
        ts = m.get('t_switch', exp.get('swap_at') or 0.0)
        half = exp.get('period') or 10.0
        sel = (t >= ts - half) & (t <= ts + half)
        for r, (key, label) in enumerate((('error', 'error [rad]'),
                                          ('d_hat', 'd_hat [N m]'))):
            ax = axes[r][c]
            ax.plot(t[sel], data[key][name][sel], lw=1.2, label=key)
            if key == 'd_hat':
                ax.plot(t[sel], data['tau'][name][sel], lw=0.8, alpha=0.6, label='tau')
            ax.axvline(ts, color='red', lw=0.9,
                       label=f'swap to {exp.get("swap_to")} at {ts:.3f} s')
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


def _report_md(results, figures):
    """Text of report.md."""
    cut = results.get('binomial_cutoffs')
    lb = results['linear_bound']
    lines = ['# DOB experiments vs. Yun & Su (2014), Sec. IV.C', '',
             f'Bags: `{results["out_dir"]}`. Flags: measured value differs from the paper by '
             f'more than {results["tolerance"]:.0%}, or the pattern differs (ratio < 1).', '',
             'Binomial cutoffs used [rad/s]: '
             + (', '.join(f'{k} = {v:.4g}' for k, v in cut.items()) if cut else
                'not in the sidecars; Table defaults '
                + ', '.join(f'{v["binomial_cutoff"]:.4g}' for v in lb.values())), '',
             '## Paper vs measured', '',
             'Fig. 9 / 10: steady-state amplitude (half peak-to-peak over the last period, '
             'periods 2*pi/0.4 s and 2*pi/0.5 s). Fig. 11: max |e(t) - e(t_step^-)| after the '
             'step.', '', format_table(results), '']
    for fig_key, paper in PAPER.items():
        lines.append(f'- {fig_key}: {paper["note"]}')
    lines += ['', '## Experiments', '',
              '| name | figure | profile | side | disturbance | joint | metric | value [rad] '
              '| max abs / t_max |', '|---|---|---|---|---|---|---|---|---|']
    for e in results['experiments']:
        if 'error' in e:
            lines.append(f'| {e["name"]} | {e.get("figure")} | {e.get("profile")} '
                         f'| {e.get("side") or "-"} | - | - | - | error: {e["error"]} | - |')
            continue
        for n, m in e['joints'].items():
            if e['metric'] == 'amplitude':
                val, extra = m['amplitude'], f'{m["max_abs"]:.4g}'
            elif e['metric'] == 'max_deviation':
                val, extra = m['max_deviation'], f't = {m["t_max"]:.3f} s'
            else:
                continue
            lines.append(f'| {e["name"]} | {e["figure"]} | {e["profile"]} '
                         f'| {e.get("side") or "-"} | {e.get("disturbance")} | {n} '
                         f'| {e["metric"]} | {val:.4g} | {extra} |')
    swaps = [e for e in results['experiments'] if e.get('metric') == 'swap']
    if swaps:
        lines += ['', '## Profile swap', '',
                  '| name | joint | t_switch [s] | max delta tau at switch [N m] '
                  '| typical / max before | max delta d_hat at switch [N m] '
                  '| typical / max before | amplitude before [rad] '
                  '| after [rad] |', '|---|---|---|---|---|---|---|---|---|']
        for e in swaps:
            for n, m in e['joints'].items():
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
        sim = '; '.join(f'{r["side"] or "-"}: {_fmt(r["binomial"])} / {_fmt(r["optimal"])}'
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
    pred = results.get('deployed_prediction') or {}
    if pred:
        measured = {}
        for e in results['experiments']:
            if e.get('figure') in ('fig10', 'fig11') and 'error' not in e:
                for n, m in e['joints'].items():
                    key = 'amplitude' if e['figure'] == 'fig10' else 'max_deviation'
                    measured[(e['figure'], e.get('side'), e.get('profile'), n)] = m.get(key)
        lines += ['', '## Linear prediction of the loop as deployed', '',
                  'Independent check of the simulated values: the two-mass joint of eq. (19) '
                  'at the link inertia of the held posture (q = 0), P on the link angle, D and '
                  'observer on the motor velocity, the same filters '
                  '(`dob_controller.loop_analysis.disturbance_response`). Fig. 10: error '
                  'amplitude for 1 N m at 0.5 rad/s; Fig. 11: peak error after a 1 N m step. '
                  'At the link side the observer sees the disturbance only through the shaft, '
                  'so the error is set by the shaft compliance and the PD loop, and the Q-filter '
                  'shape hardly matters; at the motor side the observer sees it directly and the '
                  'low-frequency 1 - Q decides.', '',
                  '| figure | side | joint | profile | linear prediction [rad] '
                  '| simulated [rad] | simulated / predicted |', '|---|---|---|---|---|---|---|']
        for fig in ('fig10', 'fig11'):
            for side in ('link', 'motor'):
                for n, by_side in pred.items():
                    for prof, v in by_side.get(side, {}).items():
                        sim = measured.get((fig, side, prof, n))
                        ratio = (sim / v[fig]) if sim is not None and v[fig] > 0 else None
                        lines.append(f'| {fig} | {side} | {n} | {prof} | {_fmt(v[fig])} '
                                     f'| {_fmt(sim)} | {_fmt(ratio, ".3f")} |')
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
        Paths written: report.md, results.json, then fig9_errors.png, fig10_errors.png,
        fig11_errors.png, swap.png for those figures that have data.
    """
    os.makedirs(out_dir, exist_ok=True)
    figures = [p for p in (
        _plot_grid(results, 'fig9', os.path.join(out_dir, 'fig9_errors.png'),
                   'Fig. 9: error responses to sinusoidal references'),
        _plot_grid(results, 'fig10', os.path.join(out_dir, 'fig10_errors.png'),
                   'Fig. 10: error responses to sinusoidal disturbance'),
        _plot_grid(results, 'fig11', os.path.join(out_dir, 'fig11_errors.png'),
                   'Fig. 11: error responses to step disturbances'),
        _plot_swap(results, os.path.join(out_dir, 'swap.png'))) if p]
    md = os.path.join(out_dir, 'report.md')
    with open(md, 'w') as f:
        f.write(_report_md(results, figures))
    js = os.path.join(out_dir, 'results.json')
    with open(js, 'w') as f:
        json.dump(_jsonable(results), f, indent=2)
    return [md, js] + figures
