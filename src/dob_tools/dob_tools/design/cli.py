# dob_tools/design/cli.py - `design_qfilter`: offline Q-filter designer command line
"""Command line of the Q-filter designer (Yun & Su 2014, Secs. III-IV): spec -> params YAML."""

import json
import os
import re
import sys
import warnings

from dob_common.files import check_output_dir, check_regular, MAX_YAML_BYTES, write_atomic
from dob_common.qfilter import filter_structure, validate_qfilter
from dob_common.spinning import ArgumentParser
import numpy as np
from scipy.signal import BadCoefficients

from dob_tools.design.certificate import format_certificate, velocity_label
from dob_tools.design.param_yaml import DEFAULT_NODE, write_params_yaml
from dob_tools.design.pipeline import design_spec, DesignRefused
from dob_tools.design.spec import load_spec

__all__ = ['main', 'run']


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, float):
        return None
    raise TypeError(f'not JSON serialisable: {type(o)}')


def _clean(o):
    """Replace non-finite floats by strings ('inf', 'nan') for strict JSON."""
    if isinstance(o, dict):
        return {k: _clean(v) for k, v in o.items() if not k.startswith('_')}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, (float, np.floating)):
        return float(o) if np.isfinite(o) else str(float(o))
    if isinstance(o, np.ndarray):
        return _clean(o.tolist())
    return o


def certificate_text(records):
    """Return the full text certificate of all joints."""
    lines = ['Q-filter design certificate (Yun & Su, IEEE TCST 2014, eqs. (4)-(13), (15)-(16))',
             'CERTIFIED = nominal stability, (5), (11), (12), (13) and the closed loop AS '
             'DEPLOYED (dob_controller signals) stable for every family member;',
             "  (4) is a model check (model checks FAIL); the paper's link-velocity loop of (3) "
             "is informative ('info') and counts for nothing"]
    for r in records:
        lines.append(f"joint {r['joint']}: structure (n,k,q) = "
                     f"({r['structure']['n']},{r['structure']['k']},{r['structure']['q']}), "
                     'deployed controller: P on link angle, '
                     f"{velocity_label(r['pd_velocity'], r['dob_velocity'])}")
        if r.get('gamma'):
            g = r['gamma']
            m2 = f"{g['method2']:.6g}" if g['method2'] else f"n/a ({g['method2_note']})"
            rd = f"{100 * g['rel_diff']:.2g} %" if g['rel_diff'] is not None else 'n/a'
            lines.append(f"  gamma of (15): method 1 (SLSQP + ab13dd) {g['method1']:.6g}, "
                         f'method 2 (equaliser) {m2}, difference {rd}')
        for note in r['notes']:
            lines.append(f'  note: {note}')
        for key, f in r['filters'].items():
            lines.append(format_certificate(r['joint'], f'{key}: {f["label"]}',
                                            f['certificate']))
            lines.append(f"      Q = {np.array2string(np.array(f['num']), precision=6)} / "
                         f"{np.array2string(np.array(f['den']), precision=6)}")
        for key, lf in r.get('low_frequency_sensitivity', {}).items():
            lines.append(f"  low-frequency |S_DOB|: {lf['versus']} / {key} = {lf['ratio']:.4g}"
                         f" ({lf['ratio_db']:.2f} dB), |S| ~ gain w^{lf['order']}")
        if r['error']:
            lines.append(f"  ERROR: {r['error']}")
    return '\n'.join(lines)


def run(spec_path, out_dir, strict=False, plots=True, quiet=False, trust_weights=False,
        node=DEFAULT_NODE, certify=None, arm=None):
    """Run the designer; return ``(records, paths)``. Raises on refusal / bad spec.

    ``certify``: a workspace file ('' for the default) - the model certificate of
    :mod:`dob_tools.certify` decides strict mode instead of the paper's conditions.
    """
    spec = load_spec(spec_path)
    check_output_dir(out_dir)
    if certify is not None:         # the certificate's files, refused before any design work
        from dob_tools.certify.inputs import load_workspace
        from flexible_arm_sim.params import load_arm_params
        load_arm_params(arm)
        if certify:
            check_regular(certify, MAX_YAML_BYTES)
            load_workspace(certify, len(spec['joints']))
    records, reasons = design_spec(spec, strict=strict and certify is None,
                                   trust_weights=trust_weights, verbose=not quiet)
    errors = [r['error'] for r in records if r['error']]
    if errors:
        raise DesignRefused('; '.join(errors))
    model_cert = None
    if certify is not None:
        from dob_tools.certify.cli import format_table, json_record
        from dob_tools.certify.designer import certify_records, worst_line
        model_cert = certify_records(records, certify or None, arm)
        failed = [f'{prof}: worst condition {worst_line(res)}'
                  for prof, res in model_cert.items() if not res['certified']]
        if not quiet:
            for prof, res in model_cert.items():
                print(f"model certificate of {prof} ({res['workspace']}): "
                      f"{'CERTIFIED' if res['certified'] else 'NOT CERTIFIED'}")
                print(format_table(res))
        if strict and failed:
            raise DesignRefused('strict mode: the model certificate refuses ' + '; '.join(failed))
        reasons = failed
        model_cert = {prof: json_record(res) for prof, res in model_cert.items()}
    os.makedirs(out_dir, exist_ok=True)
    profiles = {'binomial': {}, 'optimal': {}}
    descr = {'binomial': [], 'optimal': []}
    for r in records:
        for prof in profiles:
            f = r['filters'][prof]
            problems = validate_qfilter(f['num'], f['den'])
            if problems:
                raise DesignRefused(f"{r['joint']} {prof}: {'; '.join(problems)}")
            profiles[prof][r['joint']] = {'num': f['num'], 'den': f['den']}
            tag = '' if f['certificate']['certified'] else ' UNCERTIFIED'
            if not f['certificate']['model_valid']:
                tag += ' (W_U does not bound the plant family)'
            n, k, q = filter_structure(f['num'], f['den'])
            extra = f"  wc={f['wc']:.6g} rad/s" if prof == 'binomial' else \
                f"  gamma={f['gamma']:.6g}"
            descr[prof].append(f"{r['joint']}{extra[1:]}{tag}")
    for prof in profiles:
        s = records[0]['structure']
        kind = 'binomial' if prof == 'binomial' else 'H-inf optimal, eq. (15)'
        profiles[prof]['description'] = (f"{kind} (n={s['n']},k={s['k']},q={s['q']}), "
                                         + '; '.join(descr[prof]))
    joints = [{'name': r['joint'], 'kp': r['kp'], 'kd': r['kd'], 'J_n': r['J_n'],
               'B_n': r['B_n']} for r in records]
    paths = {'params': os.path.join(out_dir, 'dob_params.yaml'),
             'record': os.path.join(out_dir, 'design_record.json'),
             'certificate': os.path.join(out_dir, 'certificate.txt')}
    write_params_yaml(paths['params'], joints, profiles, active='optimal', node=node)
    write_atomic(paths['record'], json.dumps(
        _clean({'spec': spec, 'joints': records, 'refusal_reasons': reasons,
                'model_certificate': model_cert}), indent=1, default=_json_default))
    text = certificate_text(records)
    write_atomic(paths['certificate'], text + '\n')
    if not quiet:
        print(text)
        if reasons:
            print('WARNING (non-strict): ' + '; '.join(reasons))
    if plots:
        from dob_tools.design.plots import plot_all
        paths['plots'] = plot_all(records, out_dir)
    return records, paths


def main(argv=None):
    """Entry point of ``design_qfilter``; returns the exit status (2: refused, 1: bad spec)."""
    parser = ArgumentParser(
        prog='design_qfilter',
        description='Design and certify DOB Q-filters (Yun & Su, IEEE TCST 2014).')
    parser.add_argument('spec', help='design spec YAML (see dob_tools/design/spec.py)')
    parser.add_argument('--out-dir', default='qfilter_design', help='output folder')
    parser.add_argument('--strict', action='store_true',
                        help='refuse to write any filter that is not certified')
    parser.add_argument('--trust-weights', action='store_true',
                        help='in strict mode, do not block on the model check (4); the deployed '
                             'family closed loop always counts')
    parser.add_argument('--no-plots', action='store_true', help='skip the PNG figures')
    parser.add_argument('--quiet', action='store_true', help='no progress / certificate')
    parser.add_argument('--node', default=DEFAULT_NODE,
                        help='node key of the parameter YAML (default /**: any node; '
                             '/dob_controller: what a plain `ros2 param load '
                             '/dob_controller FILE` reads without --use-wildcard)')
    parser.add_argument('--certify', nargs='?', const='', metavar='WORKSPACE.yaml',
                        help='certify the profiles with the model certificate of `certify` '
                             '(whole arm, eq. (19) over the workspace; default the paper arm '
                             'workspace): it, not the paper conditions, decides --strict')
    parser.add_argument('--arm', metavar='ARM.yaml', help='arm of --certify (default the paper '
                        'arm)')
    args = parser.parse_args(argv)
    if args.node != '/**' and not re.fullmatch(r'(/[A-Za-z_][A-Za-z0-9_]*)+', args.node):
        print(f'design_qfilter: error: --node {args.node!r}: expected /** or a fully qualified '
              'node name such as /dob_controller', file=sys.stderr)
        return 2
    # ill-conditioned trial filters of the optimiser are expected; the results are checked
    warnings.simplefilter('ignore', BadCoefficients)
    try:
        _, paths = run(args.spec, args.out_dir, strict=args.strict, plots=not args.no_plots,
                       quiet=args.quiet, trust_weights=args.trust_weights, node=args.node,
                       certify=args.certify, arm=args.arm)
    except ValueError as exc:
        print(f'design_qfilter: error: {exc}', file=sys.stderr)
        return 1
    except OSError as exc:
        print(f'design_qfilter: error: {exc.filename or args.out_dir}: '
              f'{exc.strerror or exc}', file=sys.stderr)
        return 1
    except DesignRefused as exc:
        print(f'design_qfilter: refused: {exc}', file=sys.stderr)
        return 2
    if not args.quiet:
        print('wrote: ' + ', '.join(str(v) for v in paths.values()))
    return 0


if __name__ == '__main__':
    sys.exit(main())
