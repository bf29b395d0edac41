# dob_tools/identify/cli.py - `identify_joints`: bags -> FRFs -> fitted models -> design spec
"""Command line of the data-driven design (issue 14): identification bags -> design spec.

``identify_joints BAG... --controller-params PARAMS.yaml [--out DIR]``: every bag is one run
with exactly one joint excited (``<joint>.excitation.*``, an odd- or all-harmonic multisine of
``--period``); consecutive bags exciting each joint once form one condition (posture,
payload). Writes ``DIR/identified_design.yaml`` (the input of ``design_qfilter``) and
``DIR/identification.json`` (fits, W_U bounds, notes); prints one line per joint and the time.
"""

import argparse
import json
import os
import sys
import time

import numpy as np
import yaml

from dob_tools.identify import pipeline as PL
from dob_tools.identify.bags import excited_joint, read_recording

__all__ = ['main', 'controller_from_params', 'group_conditions']


def controller_from_params(path):
    """Return ``(names, controller dict)`` from a ``dob_controller`` parameter YAML."""
    with open(path, 'r', encoding='utf-8') as fh:
        raw = yaml.safe_load(fh)
    if not isinstance(raw, dict) or not raw:
        raise ValueError(f'{path}: expected a ROS parameter file (<node>: ros__parameters:)')
    node = next(iter(raw.values()))
    p = node.get('ros__parameters') if isinstance(node, dict) else None
    if not isinstance(p, dict) or 'joints' not in p:
        raise ValueError(f'{path}: no ros__parameters with joints')
    names = list(p['joints'])
    active = p.get('active_profile') or ''
    ctrl = {'kp': [], 'kd': [], 'j_n': [], 'b_n': [], 'filters': [],
            'dob_enabled': bool(p.get('dob_enabled', True))}
    for j in names:
        for key, name in (('kp', 'kp'), ('kd', 'kd'), ('j_n', 'nominal_inertia'),
                          ('b_n', 'nominal_damping')):
            v = p.get(f'{j}.{name}')
            if v is None:
                raise ValueError(f'{path}: key {j}.{name} missing')
            ctrl[key].append(float(v))
        stem = f'profile.{active}.{j}' if active else j
        num, den = p.get(f'{stem}.q_num'), p.get(f'{stem}.q_den')
        if num is None or den is None:
            raise ValueError(f'{path}: key {stem}.q_num/q_den missing')
        ctrl['filters'].append((list(num), list(den)))
    return names, ctrl


def group_conditions(recs):
    """Group runs into conditions: consecutive runs exciting every joint once, any order."""
    groups, current = [], {}
    for rec in recs:
        j = excited_joint(rec)
        if j in current:
            raise ValueError(f"{rec.meta.get('bag')}: joint {rec.names[j]} excited twice in "
                             'one condition before every joint was')
        current[j] = rec
        if len(current) == len(rec.names):
            groups.append([current[i] for i in range(len(rec.names))])
            current = {}
    if current:
        names = recs[0].names
        missing = [names[i] for i in range(len(names)) if i not in current]
        raise ValueError(f'the last condition lacks runs for joints {missing}')
    return groups


def run(bags, params_path, out_dir, period, wu_order=4, wu_margin=0.1, structure=(3, 1, 2),
        quiet=False):
    """Identify from ``bags``; return ``(design, paths, seconds)``."""
    t0 = time.perf_counter()
    names, ctrl = controller_from_params(params_path)
    recs = []
    for b in bags:
        rec = read_recording(b)
        if list(rec.names) != names:
            raise ValueError(f'{b}: joints {list(rec.names)} differ from {names} of '
                             f'{params_path}')
        j = excited_joint(rec)
        rec.meta['excitation'] = {rec.names[j]: {'type': 'multisine', 'period': period}}
        recs.append(rec)
    groups = group_conditions(recs)
    dt = recs[0].dt
    idents = PL.identify_conditions(groups, dt)
    design = PL.build_design(idents, ctrl, dt, wu_order=wu_order, wu_margin=wu_margin,
                             structure=structure,
                             source=f'identify_joints from {len(bags)} bags, '
                                    f'{len(groups)} conditions')
    os.makedirs(out_dir, exist_ok=True)
    paths = {'spec': os.path.join(out_dir, 'identified_design.yaml'),
             'record': os.path.join(out_dir, 'identification.json')}
    with open(paths['spec'], 'w', encoding='utf-8') as fh:
        fh.write('# Design spec identified from data by identify_joints (dob_tools.identify)\n')
        yaml.safe_dump(design['spec'], fh, sort_keys=False)
    record = {'conditions': [[r.meta.get('bag') for r in g] for g in groups],
              'fits': [d['fit'] for d in idents],
              'joints': [{'name': r['name'], 'J_n': r['J_n'], 'B_n': r['B_n'],
                          'W_U': [np.asarray(r['W_U'][0]).tolist(),
                                  np.asarray(r['W_U'][1]).tolist()],
                          'bound_measured': r['bound'], 'bound_models': r['bound_dense'],
                          'eq11_ok': r['eq11_ok'], 'notes': r['notes']}
                         for r in design['joints']]}
    with open(paths['record'], 'w', encoding='utf-8') as fh:
        json.dump(record, fh, indent=1)
    seconds = time.perf_counter() - t0
    if not quiet:
        for r in design['joints']:
            print(f"{r['name']}: J_n = {r['J_n']:.4g}, B_n = {r['B_n']:.4g}, W_U over-bound "
                  f"{r['bound']['ratio']:.4f} at {r['bound']['w']:.4g} rad/s"
                  + ('' if r['eq11_ok'] else ' - (11) fails: the designer will refuse'))
        print('wrote: ' + ', '.join(paths.values()))
    return design, paths, seconds


def main(argv=None):
    """Entry point of ``identify_joints``; returns the exit status (1: bad input)."""
    ap = argparse.ArgumentParser(prog='identify_joints',
                                 description='Identify flexible joints from excitation bags and '
                                             'write a Q-filter design spec (issue 14).')
    ap.add_argument('bags', nargs='+', help='bag directories, one excited joint each')
    ap.add_argument('--controller-params', required=True,
                    help='the dob_controller parameter YAML the runs used')
    ap.add_argument('--out', default='identified', help='output folder')
    ap.add_argument('--period', type=float, default=PL.DEFAULT_EXCITATION['period'],
                    help='multisine period of the runs [s]')
    ap.add_argument('--wu-order', type=int, default=4)
    ap.add_argument('--wu-margin', type=float, default=0.1)
    ap.add_argument('--quiet', action='store_true')
    args = ap.parse_args(argv)
    if not (np.isfinite(args.period) and args.period > 0) or args.wu_order < 1 or \
            not (np.isfinite(args.wu_margin) and args.wu_margin >= 0):
        print('identify_joints: error: --period must be > 0, --wu-order >= 1, '
              '--wu-margin >= 0', file=sys.stderr)
        return 1
    try:
        _, _, seconds = run(args.bags, args.controller_params, args.out, args.period,
                            args.wu_order, args.wu_margin, quiet=args.quiet)
    except (ValueError, OSError, KeyError) as exc:
        print(f'identify_joints: error: {exc}', file=sys.stderr)
        return 1
    if not args.quiet:
        print(f'time from bags to spec: {seconds:.2f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
