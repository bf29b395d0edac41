# dob_tools/analysis/predictions.py - independent linear predictions of the recorded runs.
"""Linear predictions of the experiments, built from what each run actually used.

- :func:`controller_settings`: gains, nominal model, live and profile filters of a run, read
  from its live parameter dump through the controller's own parameter table
  (:func:`dob_controller.params.expand_schema`: names, defaults).
- :func:`run_arm`: the arm the run simulated (the simulator's ``arm_config`` and ``payload``
  from the sidecar, loaded with :func:`flexible_arm_sim.params.load_arm_params`), and the
  link inertias at the held posture (:func:`dob_common.plant.model.inertia`).
- :func:`run_prediction`: the two-mass joint of eq. (19) with that arm's joint, the run's
  gains and live filter (:func:`dob_tools.loop_analysis.disturbance_response`).
- :func:`linear_step_bound` / :func:`linear_bounds`: the rigid nominal loop with the run's
  gains and the paper's filters (25)/(26) and binomial filters (the paper comparison).
"""

import math

from dob_common import paper
from dob_controller import params as ctl_params
import numpy as np

__all__ = ['controller_settings', 'run_arm', 'run_prediction', 'linear_step_bound',
           'linear_bounds']


def controller_settings(live):
    """Return per-joint gains, nominal model and filters from a controller parameter dump.

    Parameters
    ----------
    live : dict
        ``{name: value}`` as read from the controller's parameter services (a sidecar's
        ``live_parameters.start``); names and defaults come from
        :func:`dob_controller.params.expand_schema`.

    Returns
    -------
    dict
        ``joints``; ``kp``, ``kd``, ``J_n``, ``B_n``: ``{joint: float}``; ``filter``:
        ``{joint: (num, den)}`` live; ``filters``: ``{profile: {joint: (num, den)}}``;
        ``binomial_cutoffs``: ``{joint: wc}`` of the ``binomial`` profile
        (:func:`dob_common.paper.binomial_cutoff`, any order); ``reference``:
        ``{joint: {type, offset, ...}}`` (the table's defaults where the dump lacks one).
        Gains and nominal model only where the dump has them. Empty dict for an empty dump.
    """
    if not live or not live.get('joints'):
        return {}
    joints = [str(j) for j in live['joints']]
    profiles = [str(p) for p in live.get('profiles') or []]
    specs = ctl_params.expand_schema(joints, profiles)
    values = {s.name: live[s.name] for s in specs if live.get(s.name) is not None}
    out = {'joints': joints}
    for key, name in (('kp', 'kp'), ('kd', 'kd'), ('J_n', 'nominal_inertia'),
                      ('B_n', 'nominal_damping')):
        out[key] = {j: float(values[f'{j}.{name}']) for j in joints
                    if values.get(f'{j}.{name}') is not None}
    values = {**ctl_params.defaults(specs), **values}   # the controller's defaults for the rest

    def pair(stem):
        num, den = values.get(f'{stem}.q_num'), values.get(f'{stem}.q_den')
        return ([float(v) for v in num], [float(v) for v in den]) if num and den else None

    out['filter'] = {j: pair(j) for j in joints if pair(j)}
    out['filters'] = {}
    for prof in profiles:
        per_joint = {j: pair(f'profile.{prof}.{j}') for j in joints
                     if pair(f'profile.{prof}.{j}')}
        if per_joint:
            out['filters'][prof] = per_joint
    out['binomial_cutoffs'] = {j: paper.binomial_cutoff(f[1])
                               for j, f in out['filters'].get('binomial', {}).items()}
    out['reference'] = {j: {k: values.get(f'{j}.reference.{k}')
                            for k in ('type', 'offset', 'amplitude', 'frequency')}
                        for j in joints}
    return out


def run_arm(sim_params, posture):
    """Return the arm the run simulated and its link inertias at ``posture``.

    Parameters
    ----------
    sim_params : dict
        The simulator's parameters (:func:`dob_tools.analysis.sidecars.simulator_parameters`):
        ``arm_config`` (empty or absent: the simulator's default, the paper arm of the
        installed ``flexible_arm_sim``) and ``payload`` (absent or < 0: the arm file's).
    posture : sequence of float
        Link angles [rad] of the held posture, one per joint of the arm.

    Returns
    -------
    dict
        ``source`` (arm file), ``payload`` [kg], ``names`` (joint names of the arm file),
        ``joints`` (``dob_common.plant.model.JointParams`` per joint), ``J`` (diagonal of
        ``J(q)`` at the posture) [kg m^2].

    Raises
    ------
    ValueError
        If the arm file cannot be read or is invalid (the reason names the file).
    """
    from dob_common.plant import model
    from flexible_arm_sim.params import default_config_path, load_arm_params

    path = str(sim_params.get('arm_config') or '') or str(default_config_path())
    arm = load_arm_params(path)
    payload = sim_params.get('payload')
    if isinstance(payload, (int, float)) and not isinstance(payload, bool) and payload >= 0:
        arm = model.with_payload(arm, float(payload))
    J = np.diag(model.inertia(arm, np.asarray(posture, dtype=float)))
    return {'source': path, 'payload': float(arm.payload), 'names': list(arm.joint_names),
            'joints': list(arm.joints), 'J': [float(v) for v in J]}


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


def linear_bounds(joints, settings):
    """Linear-model bounds per joint for the binomial and optimal filters of the paper.

    Gains and nominal model: the run's (``settings`` of :func:`controller_settings`), else
    Table B-I / C-I (:mod:`dob_common.paper`); the optimal filter: eqs. (25)/(26) (joints
    in :data:`dob_common.paper.JOINTS` order); the binomial: the class ``(n, 1, n - 1)``
    filter ``1 - s^n/(s + wc)^n`` of the run's binomial profile (order and cutoff), else
    the paper's (n = 3, wc = a_2/3).
    """
    defaults = {'J_n': [paper.TABLE_C1[j]['J_n'] for j in paper.JOINTS],
                'B_n': [paper.NOMINAL_DAMPING[j] for j in paper.JOINTS],
                'kp': [paper.TABLE_B1[j]['kp'] for j in paper.JOINTS],
                'kd': [paper.TABLE_B1[j]['kd'] for j in paper.JOINTS],
                'binomial_cutoffs': [paper.BINOMIAL_CUTOFF[j] for j in paper.JOINTS]}
    binomials = (settings.get('filters') or {}).get('binomial') or {}

    def value(key, name, i):
        val = (settings.get(key) or {}).get(name)
        if val is not None:
            return float(val)
        return float(defaults[key][i]) if i < len(defaults[key]) else math.nan

    out = {}
    for i, name in enumerate(joints):
        row = {'J_n': value('J_n', name, i), 'B_n': value('B_n', name, i),
               'kp': value('kp', name, i), 'kd': value('kd', name, i),
               'binomial_cutoff': value('binomial_cutoffs', name, i)}
        if not all(math.isfinite(v) for v in row.values()):
            out[name] = row
            continue
        n = len(binomials[name][1]) - 1 if name in binomials else paper.STRUCTURE['n']
        num_b, den_b = paper.binomial_filter(n, 1, n - 1, row['binomial_cutoff'])
        row['binomial'] = linear_step_bound(row['J_n'], row['B_n'], row['kp'], row['kd'],
                                            num_b, den_b)
        if i < len(paper.JOINTS):
            num, den = paper.Q_OPT[paper.JOINTS[i]]
            row['optimal'] = linear_step_bound(row['J_n'], row['B_n'], row['kp'], row['kd'],
                                               num, den)
        row['pd_static'] = 1.0 / row['kp']
        out[name] = row
    return out


def run_prediction(sidecar, sim_params=None):
    """Linear prediction of a run's first metric for the arm and filters it actually used.

    Two-mass joint of eq. (19) with the run's arm (:func:`run_arm`: shaft, rotor and friction
    of the arm file the simulator loaded, link inertia ``J_ii(q)`` at the held posture), the
    run's gains and nominal model, D and observer on the motor velocity
    (:func:`dob_tools.loop_analysis.disturbance_response`) and the live filter of the run
    at start (``live_parameters.start``). Only for runs whose first metric is ``amplitude``
    (one sinusoidal term per joint: ``A |G(j w)|``) or ``max_deviation`` (one step term per
    joint: ``A max |g_step(t)|``), without a swap, holding a posture (``hold`` references).

    Parameters
    ----------
    sidecar : dict
        One sidecar of :func:`dob_tools.analysis.sidecars.load_sidecars`.
    sim_params : dict, optional
        The simulator's parameters; default: from the sidecar
        (:func:`dob_tools.analysis.sidecars.simulator_parameters`).

    Returns
    -------
    dict
        ``{joint: {'predicted': value [rad], 'J': link inertia [kg m^2], 'arm': arm file}}``;
        empty if not applicable.
    """
    import control
    from dob_tools.loop_analysis import disturbance_response, JointModel
    from dob_common.qfilter import QFilter
    from dob_tools.analysis.sidecars import simulator_parameters

    run = sidecar['run']
    dist = run.get('disturbance')
    metrics = run.get('metrics') or []
    if not dist or not metrics or run.get('swap') or metrics[0]['type'] not in (
            'amplitude', 'max_deviation'):
        return {}
    kind = 'sinusoid' if metrics[0]['type'] == 'amplitude' else 'step'
    sim_joints = (sidecar.get('joints') or {}).get('simulator') or []
    ctl = controller_settings((sidecar.get('live_parameters') or {}).get('start') or {})
    if not ctl or any(r.get('type') != 'hold' for r in ctl['reference'].values()):
        return {}
    sim_params = simulator_parameters(sidecar) if sim_params is None else sim_params
    names = sim_joints or ctl['joints']
    posture = [float(ctl['reference'].get(n, {}).get('offset') or 0.0) for n in names]
    arm = run_arm(sim_params, posture)
    arm_names = sim_joints or arm['names'] or ctl['joints']
    out = {}
    t = np.linspace(0.0, 10.0, 10001)
    for name in ctl['joints']:
        if name not in arm_names or arm_names.index(name) >= len(arm['joints']):
            continue
        i = arm_names.index(name)
        terms = [term for term in dist['terms']
                 if term['joint'] == '*' or term['joint'] == name
                 or (isinstance(term['joint'], int) and term['joint'] < len(sim_joints)
                     and sim_joints[term['joint']] == name)]
        filt = ctl['filter'].get(name)
        if len(terms) != 1 or terms[0]['type'] != kind or not filt or not all(
                name in ctl[k] for k in ('kp', 'kd', 'J_n', 'B_n')):
            continue
        jp = arm['joints'][i]
        J = arm['J'][i]
        jm = JointModel(name, K_f=jp.K_f, B=jp.B, B_M=jp.B_M, J_M=jp.J_M, J_n=ctl['J_n'][name],
                        kp=ctl['kp'][name], kd=ctl['kd'][name], j_base=J)
        G = disturbance_response(jm, J, QFilter(*filt), dist['side'],
                                 b_n=ctl['B_n'][name])
        amp = abs(float(terms[0]['amplitude']))
        if kind == 'sinusoid':
            value = amp * float(abs(control.evalfr(G, 1j * float(terms[0]['frequency']))))
        else:
            value = amp * float(np.max(np.abs(control.step_response(G, t).outputs)))
        out[name] = {'predicted': value, 'J': J, 'arm': arm['source']}
    return out
