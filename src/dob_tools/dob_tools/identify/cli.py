# dob_tools/identify/cli.py - `identify_joints`: bags -> FRFs -> fitted models -> design spec
"""Command line of the data-driven design: identification bags -> design spec.

``identify_joints BAG... [--out DIR]``: every bag is one run of ``run_experiments`` with
exactly one joint excited; the sidecar ``BAG.json`` beside it says which joint, the multisine
period, the posture, the payload and the controller that held the arm (:mod:`.runs`). The runs
of one payload and posture form a condition, whatever the order of the arguments. Writes
``DIR/identified_design.yaml`` (the input of ``design_qfilter``), ``DIR/identification.json``
(conditions, fits, W_U bounds, notes, the study) and ``DIR/frfs.npz``; prints one line per
joint and the time.
"""

import json
import os
import sys
import time

from dob_common.files import check_output_dir, write_atomic
from dob_common.spinning import ArgumentParser
import numpy as np
import yaml

from dob_tools.identify import pipeline as PL
from dob_tools.identify.bags import excited_joint, read_recording
from dob_tools.identify.runs import group_conditions, load_run

__all__ = ['main', 'run']


def _save_frfs(path, idents, groups):
    """Write the measured responses per condition and joint (``numpy.savez``) for the report."""
    arrays = {}
    for c, d in enumerate(idents):
        for i, sis in enumerate(d['siso']):
            for key in ('motor_velocity', 'link_angle'):
                f = sis[key]
                arrays[f'c{c}_j{i}_{key}_w'] = f.w
                arrays[f'c{c}_j{i}_{key}_G'] = f.G
                arrays[f'c{c}_j{i}_{key}_coherence'] = f.coherence
        # the open-loop matrices and the posture: what `certify --data` reads
        m = d['mimo']
        arrays[f'c{c}_mimo_w'] = m.w
        arrays[f'c{c}_mimo_motor_velocity'] = m.motor_velocity
        arrays[f'c{c}_mimo_link_angle'] = m.link_angle
        arrays[f'c{c}_posture'] = np.mean([np.mean(r.position, axis=0) for r in groups[c]],
                                          axis=0)
    np.savez_compressed(path, **arrays)


def _study(idents, ctrl, design, dt, payloads):
    """Return the :mod:`.study` record: data bounds of (11), nominal sweep, deployed loop."""
    from dob_tools.identify import study as S
    out = {'joints': []}
    for i, rec in enumerate(design['joints']):
        kp, kd = float(ctrl['kp'][i]), float(ctrl['kd'][i])
        jt = [f['J_total'] for f in rec['fits']]
        row = {'name': rec['name'], 'J_n': rec['J_n'], 'B_n': rec['B_n'], 'kp': kp, 'kd': kd,
               'bound_11': S.paper_bound(idents, i, rec['J_n'], rec['B_n'], kp, kd),
               'nominal_sweep': [{'J_n': j, **b} for j, b in S.nominal_sweep(
                   idents, i, kp, kd, rec['B_n'], [min(jt), rec['J_n'], float(np.median(jt)),
                                                   max(jt)])],
               'deployed_pd_only': S.deployed_certificate(idents, i, rec['J_n'], rec['B_n'],
                                                          kp, kd),
               'gain_scales': [{'scale': a, 'bound_11': b, 'deployed_pd_only': m}
                               for a, b, m in S.gain_scale_sweep(
                                   idents, i, rec['J_n'], rec['B_n'], kp, kd,
                                   (1.0, 0.5, 0.3, 0.2, 0.15, 0.1, 0.05))]}
        row['payload_subsets'] = [{'payloads': list(k), **v} for k, v in S.subset_bounds(
            idents, i, rec['J_n'], rec['B_n'], kp, kd, payloads).items()]
        out['joints'].append(row)
    return out


def run(bags, out_dir, wu_order=4, wu_margin=0.1, structure=(3, 1, 2), quiet=False,
        certify_scales=(), study=True):
    """Identify from ``bags`` (each with its sidecar); return ``(design, paths, seconds)``.

    ``seconds`` is the time from bags to spec (reading, FRFs, fits, W_U, E, W_Q, writing the
    spec and the record); the study and the search of ``certify_scales`` (PD gain scales at
    which the designer certifies, :func:`.study.find_certifying_scale`) come after it.
    """
    t0 = time.perf_counter()
    if not bags:
        raise ValueError('no bag given')
    check_output_dir(out_dir)
    runs = [load_run(b) for b in bags]
    conditions = group_conditions(runs)
    names, ctrl, period = runs[0]['names'], runs[0]['controller'], runs[0]['period']
    groups = []
    for _, cond in conditions:
        recs = []
        for r in cond:
            rec = read_recording(r['bag'])
            if list(rec.names) != names:
                raise ValueError(f'{r["bag"]}: recorded joints {list(rec.names)} differ from '
                                 f'{names} of {r["sidecar"]}')
            if excited_joint(rec) != r['excited']:
                raise ValueError(f'{r["bag"]}: the recorded excitation is on '
                                 f'{names[excited_joint(rec)]}, its sidecar excites '
                                 f'{names[r["excited"]]}')
            rec.meta['excitation'] = {names[r['excited']]: {'type': 'multisine',
                                                            'period': period}}
            recs.append(rec)
        groups.append(recs)
    payloads = [key[0] for key, _ in conditions]
    dt = groups[0][0].dt
    idents = PL.identify_conditions(groups, dt)

    def build(idn, controller):
        return PL.build_design(idn, controller, dt, wu_order=wu_order, wu_margin=wu_margin,
                               structure=structure,
                               source=f'identify_joints from {len(bags)} bags, '
                                      f'{len(groups)} conditions')

    design = build(idents, ctrl)
    os.makedirs(out_dir, exist_ok=True)
    paths = {'spec': os.path.join(out_dir, 'identified_design.yaml'),
             'record': os.path.join(out_dir, 'identification.json'),
             'frfs': os.path.join(out_dir, 'frfs.npz')}
    write_atomic(paths['spec'], '# Design spec identified from data by identify_joints '
                 '(dob_tools.identify)\n' + yaml.safe_dump(design['spec'], sort_keys=False))
    record = {'conditions': [[r.meta.get('bag') for r in g] for g in groups],
              'payloads': payloads, 'postures': [list(cond[0]['posture'])
                                                 for _, cond in conditions],
              'period': period, 'dt': dt, 'controller': ctrl,
              'fits': [d['fit'] for d in idents],
              'joints': [{'name': r['name'], 'J_n': r['J_n'], 'B_n': r['B_n'],
                          'W_U': [np.asarray(r['W_U'][0]).tolist(),
                                  np.asarray(r['W_U'][1]).tolist()],
                          'W_Q': [np.asarray(r['W_Q'][0]).tolist(),
                                  np.asarray(r['W_Q'][1]).tolist()],
                          'wu_order': wu_order, 'wu_margin': wu_margin,
                          'bound_measured': r['bound'], 'bound_models': r['bound_dense'],
                          'eq11_ok': r['eq11_ok'], 'notes': r['notes']}
                         for r in design['joints']]}
    _save_frfs(paths['frfs'], idents, groups)
    write_atomic(paths['record'], json.dumps(record, indent=1))
    seconds = time.perf_counter() - t0
    if study:
        from dob_tools.identify.study import find_certifying_scale
        record['study'] = _study(idents, ctrl, design, dt, payloads)
        if certify_scales:
            found = find_certifying_scale(idents, ctrl, dt, certify_scales, build, wu_margin)
            record['study']['certify_search'] = {'scale': found['scale'],
                                                 'tried': found['tried']}
            if found['scale'] is not None:
                paths['certified_spec'] = os.path.join(out_dir,
                                                       'identified_design_scaled.yaml')
                spec = dict(found['design']['spec'])
                spec['source'] = (spec.get('source', '') + f"; PD gains x {found['scale']:g} "
                                  '(no filter certifies at the gains of the runs)')
                write_atomic(paths['certified_spec'],
                             f"# Identified spec at the PD gains x {found['scale']:g} of the "
                             'runs: the largest tried scale at which design_qfilter '
                             'certifies (identify_joints --certify-scales)\n'
                             + yaml.safe_dump(spec, sort_keys=False))
        write_atomic(paths['record'], json.dumps(record, indent=1))
    if not quiet:
        for r in design['joints']:
            print(f"{r['name']}: J_n = {r['J_n']:.4g}, B_n = {r['B_n']:.4g}, W_U over-bound "
                  f"{r['bound']['ratio']:.4f} at {r['bound']['w']:.4g} rad/s"
                  + ('' if r['eq11_ok'] else ' - (11) fails: the designer will refuse'))
        for row in record.get('study', {}).get('joints', []):
            b = row['bound_11']
            print(f"{row['name']}: data bound of (11) max |Delta T0| = {b['peak']:.4g} at "
                  f"{b['w']:.4g} rad/s (condition {b['condition']})"
                  + (' >= 1: no W_U bounding the data satisfies (11) at these gains'
                     if b['peak'] >= 1.0 else ''))
        search = record.get('study', {}).get('certify_search')
        if search:
            print('certified at PD gains x '
                  + (f"{search['scale']:g}" if search['scale'] is not None else
                     f'none of {list(certify_scales)}'))
        print('wrote: ' + ', '.join(paths.values()))
    return design, paths, seconds


def main(argv=None):
    """Entry point of ``identify_joints``; returns the exit status (1: bad input)."""
    ap = ArgumentParser(prog='identify_joints',
                        description='Identify flexible joints from excitation bags and '
                        'write a Q-filter design spec.')
    ap.add_argument('bags', nargs='+', help='bag directories of run_experiments, one excited '
                                            'joint each (the sidecar BAG.json beside each)')
    ap.add_argument('--out', default='identified', help='output folder')
    ap.add_argument('--wu-order', type=int, default=4)
    ap.add_argument('--wu-margin', type=float, default=0.1)
    ap.add_argument('--certify-scales', default='',
                    help='PD gain scales to try, comma separated, when no filter certifies at '
                         'the gains of the runs (writes identified_design_scaled.yaml)')
    ap.add_argument('--quiet', action='store_true')
    args = ap.parse_args(argv)
    try:
        scales = [float(v) for v in args.certify_scales.split(',') if v.strip()]
    except ValueError:
        print('identify_joints: error: --certify-scales takes comma-separated numbers',
              file=sys.stderr)
        return 1
    if any(not (np.isfinite(a) and 0 < a <= 1) for a in scales):
        print('identify_joints: error: --certify-scales must lie in (0, 1]', file=sys.stderr)
        return 1
    if args.wu_order < 1 or not (np.isfinite(args.wu_margin) and args.wu_margin >= 0):
        print('identify_joints: error: --wu-order must be >= 1, --wu-margin >= 0',
              file=sys.stderr)
        return 1
    try:
        _, _, seconds = run(args.bags, args.out, args.wu_order, args.wu_margin,
                            quiet=args.quiet, certify_scales=scales)
    except (ValueError, OSError, KeyError) as exc:
        print(f'identify_joints: error: {exc}', file=sys.stderr)
        return 1
    if not args.quiet:
        print(f'time from bags to spec: {seconds:.2f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
