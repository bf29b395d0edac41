# dob_tools/analysis/runs.py - analyse every run of an output directory (ROS-free).
"""Analyse the recorded experiments of Yun & Su (2014), Sec. IV.C, Figs. 9-11, plus a swap.

:func:`analyse` reads every sidecar of ``run_experiments`` (:mod:`.sidecars`) and its bag
(:func:`load_controller_state`, with :meth:`dob_tools.bag.reader.Bag.columns`), applies to
each run the metrics its own entry names (``metrics:``; never a figure-name rule,
:mod:`.metrics`), keys the results by run name (the sidecar's file name, so
two runs never share a key), refuses metrics over a gap in the recorded controller state,
pairs the binomial and optimal run of each ``compare`` group (:mod:`.compare`) and adds the
independent linear predictions of each run from the arm and controller it used
(:mod:`.predictions`).
"""

import math
import os

from dob_common import paper
import numpy as np

from dob_tools.analysis.compare import compare, PAPER, TOLERANCE
from dob_tools.analysis.metrics import (envelope_growth, sample_gaps, steady_state_amplitude,
                                        step_max_deviation, swap_analysis)
from dob_tools.analysis.predictions import controller_settings, linear_bounds, run_prediction
from dob_tools.analysis.sidecars import load_sidecars

__all__ = ['analyse', 'CONTROLLER_STATE_TOPIC', 'load_controller_state']

CONTROLLER_STATE_TOPIC = '/dob_controller/controller_state'
_FIELDS = {'error': 'error', 'reference': 'reference', 'position': 'position',
           'd_hat': 'disturbance_estimate', 'tau': 'total_torque', 'pd_torque': 'pd_torque'}


def load_controller_state(bag_dir, topic=CONTROLLER_STATE_TOPIC):
    """Read the controller state of one bag into numpy arrays.

    Parameters
    ----------
    bag_dir : str
        Bag directory (or ``.mcap`` file).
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
    dob_tools.bag.reader.BagError
        Not a bag, a damaged bag, no message on ``topic`` (one line).
    """
    from dob_tools.bag.columns import by_name
    from dob_tools.bag.reader import open_bag
    cols = open_bag(bag_dir).columns(topic, [
        'header.stamp.sec', 'header.stamp.nanosec', 'active_profile', 'dob_enabled',
        'joints.name'] + [f'joints.{f}' for f in _FIELDS.values()])
    stamps = cols['header.stamp.sec'] + 1e-9 * cols['header.stamp.nanosec']
    order = np.argsort(stamps, kind='stable')
    joints = [str(n) for n in cols['joints.name'][0] if n != '']
    out = {'t': stamps[order], 'joints': joints,
           'active_profile': [str(p) for p in cols['active_profile'][order]],
           'dob_enabled': cols['dob_enabled'][order]}
    for key, field in _FIELDS.items():
        values = by_name(cols['joints.name'], cols[f'joints.{field}'], joints)[0][order]
        out[key] = {n: values[:, i] for i, n in enumerate(joints)}
    return out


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
        elif m['type'] == 'growth':
            out[n] = envelope_growth(data['t'], data['error'][n], float(m['t_start']),
                                     float(m.get('window', 20.0)),
                                     float(m.get('segment', 2.0)))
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
    exp['gaps'] = sample_gaps(data['t'], run.get('rate_hz'))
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
        ``ratio``, paper values and ``flags``; ``refused``: one line per comparison group
        refused because two of its runs have the same filter; ``linear_bound``: per joint the
        PD static deflection and the linear nominal peaks for a 1 N m step; ``prediction``:
        run name -> joint -> linear prediction of its first metric; ``binomial_cutoffs`` used;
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
        bag = os.path.join(out_dir, name)
        try:
            data = load_controller_state(bag)
        except Exception as exc:  # noqa: B902 - a torn or unfinished bag is reported, not fatal
            exp = _base(car)
            text = ' '.join(str(exc).split())
            exp['error'] = text if bag in text else f'{bag}: {type(exc).__name__}: {text}'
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
    settings = controller_settings(bound_live or first_live or {})
    cutoffs = settings.get('binomial_cutoffs') or {}
    source = ('live parameters of the controller (run sidecar)' if settings
              else 'Table B-I defaults')
    comparison, refused = compare(experiments)
    return {'out_dir': os.path.abspath(out_dir), 'experiments': experiments,
            'comparison': comparison, 'refused': refused, 'joints': joints,
            'binomial_cutoffs': cutoffs or None,
            'linear_bound': linear_bounds(joints or list(paper.JOINTS), settings),
            'prediction': predictions, 'linear_bound_source': source,
            'tolerance': TOLERANCE, 'paper': PAPER, '_series': series}
