# dob_tools/certify/cli.py - `certify`: MIMO Nyquist and disk-margin certificate of a candidate
"""Command line of the certificate: a controller parameter file -> verdict, table, JSON, PNG.

``certify PARAMS.yaml [--profile NAME] (--model [WORKSPACE.yaml] | --data IDENT_DIR
[IDENT_DIR ...]) [--json OUT.json] [--plot OUT.png] [--min-alpha A] [--arm ARM.yaml]
[--delay-samples D]``

Exit status: 0 every condition passes, 1 a condition fails (the last line names the worst),
2 bad input (one line, nothing written).
"""

import json
import math
import os
import sys

from dob_common.spinning import ArgumentParser

from dob_tools.certify.inputs import (CertifyInputError, check_outputs, default_workspace_path,
                                      load_candidate, load_workspace)
from dob_tools.certify.model_form import (certify_model, DEFAULT_MIN_ALPHA, frequency_grid,
                                          nyquist_curve, worst_index)

__all__ = ['main', 'format_table', 'json_record']

PROG = 'certify'


def _parser():
    p = ArgumentParser(prog=PROG, description=(
        'Certify a PD + DOB candidate (a dob_controller parameter file) for the whole arm: '
        'closed-loop unstable poles and the multiloop input disk margin (Seiler, Packard & '
        'Gahinet 2020) at every condition of a workspace, on eq. (19) linearised with '
        'gravity stiffness, coupling, the sample delay and the Tustin observer.'))
    p.add_argument('params', help='controller parameter file (as dob_controller loads it)')
    p.add_argument('--profile', help='profile of the file to certify (default: its '
                   "active_profile; the live filters when that is '')")
    form = p.add_mutually_exclusive_group(required=True)
    form.add_argument('--model', nargs='?', const='', metavar='WORKSPACE.yaml',
                      help='certify on the model over a workspace (default: the paper arm '
                           'workspace config/certify/paper_workspace.yaml)')
    form.add_argument('--data', nargs='+', metavar='IDENT_DIR', help='certify on the measured '
                      'open-loop matrices of identify_joints output folders (the conditions of '
                      'each in turn), bounded between the lines by their fitted models '
                      '(without them: lines-only, never certified)')
    p.add_argument('--json', metavar='OUT.json', help='write the result as JSON')
    p.add_argument('--plot', metavar='OUT.png', help='write alpha per condition and the '
                   'Nyquist determinant of the worst condition')
    p.add_argument('--min-alpha', type=float, default=DEFAULT_MIN_ALPHA,
                   help=f'smallest accepted disk margin (default {DEFAULT_MIN_ALPHA})')
    p.add_argument('--arm', metavar='ARM.yaml', help='arm parameters (default the paper arm, '
                   'flexible_arm_sim/config/paper_arm.yaml)')
    p.add_argument('--delay-samples', type=int, default=1,
                   help='measurement delay of the loop [samples] (model form; default 1)')
    p.add_argument('--node', default='dob_controller',
                   help='node whose sections of PARAMS apply (default dob_controller; /** '
                        'always applies)')
    return p


def _angle_keys(row):
    return sorted((k for k in row if k[:1] == 'q' and k[1:].isdigit()), key=lambda k: int(k[1:]))


def format_table(result):
    """Return the per-condition table of a result as text."""
    rows = result['conditions']
    keys = _angle_keys(rows[0]) if rows else []
    head = (f"{'payload [kg]':>12}" + ''.join(f'{k + " [rad]":>11}' for k in keys)
            + f"{'unstable':>10}{'alpha':>9}{'at w [rad/s]':>14}  verdict")
    lines = [head, '-' * len(head)]
    for r in rows:
        w = r['alpha_frequency']
        lines.append(f"{r['payload']:>12g}" + ''.join(f'{r[k]:>11.4g}' for k in keys)
                     + f"{_count(r['unstable_poles']):>10}{r['alpha']:>9.3f}"
                     + (f'{w:>14.3f}' if math.isfinite(w) else f"{'-':>14}")
                     + f"  {r['verdict']}")
    return '\n'.join(lines)


def _count(v):
    """Return a pole count as text (``unknown``: the lines cannot decide it)."""
    return 'unknown' if v is None else str(int(v))


def _finite(v):
    return v if not isinstance(v, float) or math.isfinite(v) else None


def json_record(result, extra=None):
    """Return the JSON-ready record of a result (non-finite numbers as null)."""
    def clean(v):
        return {k: clean(x) for k, x in v.items()} if isinstance(v, dict) else _finite(v)

    out = {'certified': bool(result['certified']), 'form': result['form'],
           'min_alpha': result['min_alpha'],
           'conditions': [{k: clean(v) for k, v in r.items() if not k.startswith('_')}
                          for r in result['conditions']]}
    out.update(extra or {})
    return out


def _describe(row):
    qs = ', '.join(f'{k} = {row[k]:.4g} rad' for k in _angle_keys(row))
    return f"payload {row['payload']:g} kg, {qs}"


def _check_options(args):
    if not (math.isfinite(args.min_alpha) and args.min_alpha >= 0.0):
        raise CertifyInputError(f'--min-alpha: must be a finite number >= 0, got '
                                f'{args.min_alpha}')
    if args.delay_samples < 0:
        raise CertifyInputError(f'--delay-samples: must be >= 0, got {args.delay_samples}')
    check_outputs(args.json, args.plot)


def _model(args, ctrl):
    """Return ``(result, source line)`` of the model form."""
    from flexible_arm_sim.params import load_arm_params
    try:
        arm = load_arm_params(args.arm)
    except ValueError as err:
        raise CertifyInputError(str(err)) from None
    names = tuple(arm.joint_names) or tuple(f'joint{i + 1}' for i in range(arm.n_joints))
    if names != ctrl.joints:
        raise CertifyInputError(f'{args.params}: joints: {list(ctrl.joints)} are not the joints '
                                f'of the arm {list(names)}')
    ws_path = args.model or str(default_workspace_path())
    conditions, ws_text = load_workspace(ws_path, ctrl.n_joints)
    result = certify_model(ctrl, arm, conditions, args.min_alpha)
    result['source'] = ws_path
    return result, (f'on the model: eq. (19) linearised at each condition, ZOH at '
                    f'{ctrl.dt * 1e3:g} ms, {ctrl.delay_samples}-sample delay, Tustin observer;'
                    f'\n  workspace {ws_path} ({len(conditions)} conditions'
                    f'{", " + ws_text if ws_text else ""})')


def _data(args, ctrl):
    """Return ``(result, source line)`` of the data form."""
    from dob_tools.certify.data_form import certify_data
    result = certify_data(ctrl, args.data, args.min_alpha)
    result['source'] = [str(d) for d in args.data]
    between = ('between the lines: the fitted models with an allowance for their misfit'
               if result['between_lines'] else 'no fitted models: nothing known between the '
               'lines (lines-only)')
    return result, (f'on the data of {", ".join(result["source"])}: measured open-loop '
                    'matrices, relative '
                    f'Nyquist det(I - (K_new - K_id) G) and disk margin on the measured lines '
                    f'({len(result["conditions"])} conditions);\n  {between}')


def _curve(result, row):
    """Return ``(w, det(I + L_i))`` or the relative determinant of a row, for the plot."""
    if result['form'] == 'data':
        return row['_w'], row['_det']
    w = frequency_grid(row['_loop'].dt, 2000)
    return w, nyquist_curve(row, w)


def run(args):
    """Run a parsed command line; return the exit status (raises CertifyInputError)."""
    _check_options(args)
    ctrl, label = load_candidate(args.params, args.profile, args.node, args.delay_samples)
    result, source = (_data if args.data is not None else _model)(args, ctrl)
    rows = result['conditions']
    print(f'{PROG}: {label} of {args.params} {source}')
    print(f'  pass = 0 unstable closed-loop poles and multiloop input disk margin alpha >= '
          f'{args.min_alpha:g}')
    print(format_table(result))
    worst = worst_index(rows)
    extra = {'params': str(args.params), 'candidate': label,
             ('workspace' if result['form'] == 'model' else 'ident_dir'): result['source'],
             'dt': ctrl.dt, 'delay_samples': ctrl.delay_samples if result['form'] == 'model'
             else None, 'joints': list(ctrl.joints), 'worst': worst}
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as fh:
            json.dump(json_record(result, extra), fh, indent=1)
    if args.plot:
        from dob_tools.certify.plots import plot_certificate
        plot_certificate(result, worst, *_curve(result, rows[worst]), args.plot,
                         f'{PROG} ({result["form"]}): {label} of {os.path.basename(args.params)}')
    r = rows[worst]
    summary = (f"{_describe(r)}: {_count(r['unstable_poles'])} unstable poles, alpha = "
               f"{r['alpha']:.3g}")
    n_fail = sum(row['verdict'] == 'fail' for row in rows)
    if result['certified']:
        print(f'CERTIFIED: every condition passes; smallest margin at {summary}')
        return 0
    if n_fail == 0:
        only = [row for row in rows if row['verdict'] == 'lines-only']
        why = only[0]['bound']['reason'] if only[0].get('bound') else 'no fitted model'
        print(f'NOT CERTIFIED (lines-only): {len(only)} of {len(rows)} conditions pass on the '
              f'measured lines only, nothing bounds them between the lines (first: '
              f'{_describe(only[0])}: {why}); smallest margin at {summary}')
        return 1
    print(f'NOT CERTIFIED ({n_fail} of {len(rows)} conditions fail): worst condition {summary}')
    return 1


def main(argv=None):
    """Entry point of ``certify``; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        return run(args)
    except CertifyInputError as err:
        print(f'{PROG}: error: {err}', file=sys.stderr)
        return 2
    except OSError as err:
        print(f'{PROG}: error: {err.filename}: {err.strerror or err}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
