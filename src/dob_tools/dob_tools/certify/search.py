# dob_tools/certify/search.py - the certified binomial filter that rejects a disturbance best
r"""Design against the certificate: a grid search over the binomial family and ``J_n``.

Starting from a candidate whose filters are binomial (``Q = 1 - s^n/(s + w_c)^n`` for the
class ``(3, 1, 2)``, :func:`dob_common.paper.binomial_filter`), each grid point scales
every joint's cutoff by ``factor`` and its nominal inertia ``J_n`` by ``scale`` (gains and
``B_n`` unchanged), and is certified on the model (:func:`.model_form.certify_model`: no
unstable closed-loop pole and disk margin ``alpha >= min_alpha`` at every condition).

Rejection is measured by the sensitivity of the observer loop, :math:`|1 - Q(j\omega_d)|`
per joint at the disturbance frequency (default 0.5 rad/s, Fig. 10): the fraction of a
disturbance the observer leaves. The ratio of a candidate is, per joint, the start's value
over the candidate's; a candidate's score is its smallest joint ratio. The chosen one is the
certified candidate with the best score (then the largest margin).

With ``data_dir`` (an ``identify_joints`` output folder) a model-certified candidate is also
checked on the data (:func:`.data_form.certify_data`: the measured lines, and between them
the fitted models with their misfit allowance) and chosen only when no condition of the data
fails.

With a noise budget (``--spec``: the design spec whose ``W_Q`` of each joint states it, eq.
(23) :math:`\|W_Q Q\|_\infty \le 1`) a candidate whose :math:`\max_\omega |W_Q Q|` of any
joint exceeds 1 (by more than :data:`NOISE_TOLERANCE`: the paper's filters meet (23) with
equality) is not certified and never chosen; the table reports the largest value per candidate.

Per ``scale`` the factors are tried in increasing order and the row stops at the first that
fails the certificate or the budget (a wider filter was never certified where a narrower one
failed on the paper's arm; the table says which points were not evaluated).

Usage: ``python -m dob_tools.certify.search PARAMS [PARAMS ...] [--profile binomial]
[--model WS.yaml] [--factors 1,1.2,...] [--scales 1,1.5,...] [--data IDENT_DIR]
[--spec SPEC.yaml] [--out OUT.yaml] [--json OUT.json]``;
exit 0 a certified candidate was found (and written), 1 none, 2 bad input.
"""

import argparse
import dataclasses
import json
import sys

from dob_common.paper import binomial_cutoff, binomial_filter
from dob_common.spinning import ArgumentParser
import numpy as np

from dob_tools.certify.inputs import (CertifyInputError, default_workspace_path, load_candidate,
                                      load_workspace)
from dob_tools.certify.model_form import certify_model, DEFAULT_MIN_ALPHA

__all__ = ['rejection', 'noise_gain', 'load_budget', 'binomial_class', 'candidate', 'search',
           'main']

DEFAULT_FACTORS = (1.0, 1.2, 1.4, 1.6, 1.8, 2.0, 2.25, 2.5)
DEFAULT_SCALES = (1.0, 1.5, 2.0, 3.0)
DISTURBANCE_FREQUENCY = 0.5   # [rad/s], Fig. 10
#: Excess of max |W_Q Q| over 1 still inside the noise budget.
NOISE_TOLERANCE = 1e-3


def rejection(num, den, w=DISTURBANCE_FREQUENCY):
    """Return :math:`|1 - Q(j w)| = |den - num| / |den|` at ``j w`` (highest power first)."""
    s = 1j * float(w)
    n = np.asarray(num, dtype=float)
    d = np.asarray(den, dtype=float)
    diff = np.polysub(d, n)
    return float(abs(np.polyval(diff, s)) / abs(np.polyval(d, s)))


def noise_gain(num, den, wq, w):
    r"""Return :math:`\max_\omega |W_Q(j\omega) Q(j\omega)|` over the grid ``w``."""
    s = 1j * np.asarray(w, dtype=float)
    return float(np.max(np.abs(np.polyval(wq[0], s) / np.polyval(wq[1], s)
                               * np.polyval(num, s) / np.polyval(den, s))))


def load_budget(path, joints):
    """Return ``(W_Q per joint, grid)`` of a design spec (the noise budget of eq. (23)).

    Raises
    ------
    CertifyInputError
        Unreadable or invalid spec, a joint missing, a ``W_Q`` left to ``derive``.

    """
    from dob_tools.design.spec import load_spec
    try:
        spec = load_spec(path)
    except (ValueError, OSError) as err:
        raise CertifyInputError(f'{path}: {err}') from None
    by_name = {j['name']: j for j in spec['joints']}
    out = []
    for name in joints:
        if name not in by_name:
            raise CertifyInputError(f'{path}: joints: {name} missing (a joint of the candidate)')
        wq = by_name[name]['weights']['W_Q']
        if not isinstance(wq, dict):
            raise CertifyInputError(f"{path}: {name}.weights.W_Q: '{wq}' states no budget "
                                    '(give num and den)')
        out.append((np.asarray(wq['num'], float), np.asarray(wq['den'], float)))
    g = spec['grid']
    return out, np.geomspace(g['lo'], g['hi'], g['points'])


def binomial_class(num, den, rtol=1e-6):
    """Return ``(n, k, q, wc)`` of a binomial filter, or ``None`` if it is not one."""
    n, p = len(den) - 1, len(num) - 1
    if n < 1 or not 0 <= p < n or not den[0]:
        return None
    wc = binomial_cutoff(den)
    if not wc > 0.0:
        return None
    bn, bd = binomial_filter(n, n - p, p, wc)
    scale = float(den[0])
    if np.allclose(np.asarray(num) / scale, bn, rtol=rtol, atol=0.0) and np.allclose(
            np.asarray(den) / scale, bd, rtol=rtol, atol=0.0):
        return n, n - p, p, wc
    return None


def candidate(base, classes, factor, scale):
    """Return ``base`` (a :class:`.loop.Controller`) with cutoffs x ``factor``, J_n x ``scale``."""
    filters = tuple(tuple(binomial_filter(n, k, q, wc * factor)) for n, k, q, wc in classes)
    return dataclasses.replace(base, filters=filters,
                               j_n=tuple(j * scale for j in base.j_n))


def _data_ok(ctrl, data_dir, min_alpha):
    """Return ``None`` (no data), else whether no condition of ``data_dir`` fails."""
    if data_dir is None:
        return None
    from dob_tools.certify.data_form import certify_data
    rows = certify_data(ctrl, data_dir, min_alpha)['conditions']
    return all(r['verdict'] != 'fail' for r in rows)


def _row(base, classes, factor, scale, result, w, budget=None):
    ctrl = candidate(base, classes, factor, scale)
    noise = None if budget is None else [noise_gain(*f, wq, budget[1])
                                         for f, wq in zip(ctrl.filters, budget[0])]
    rej = [rejection(*f, w) for f in ctrl.filters]
    ref = [rejection(*f, w) for f in base.filters]
    rows = result['conditions'] if result else []
    return {'factor': factor, 'scale': scale, 'evaluated': result is not None,
            'certified': bool(result and result['certified']), 'noise': noise,
            'noise_ok': None if noise is None else max(noise) <= 1.0 + NOISE_TOLERANCE,
            'min_alpha': min(r['alpha'] for r in rows) if rows else None,
            'unstable_conditions': sum(r['unstable_poles'] > 0 for r in rows),
            'cutoffs': [wc * factor for *_, wc in classes], 'J_n': list(ctrl.j_n),
            'rejection': rej, 'ratio': [a / b for a, b in zip(ref, rej)],
            'score': min(a / b for a, b in zip(ref, rej)), '_ctrl': ctrl, '_result': result}


def search(base, arm, conditions, factors=DEFAULT_FACTORS, scales=DEFAULT_SCALES,
           min_alpha=DEFAULT_MIN_ALPHA, w=DISTURBANCE_FREQUENCY, data_dir=None, budget=None):
    """Return ``(rows, best)``: every grid point (a dict) and the chosen one (or ``None``).

    ``budget``: :func:`load_budget` (``None``: no noise budget); a candidate over it is not
    certified (nor evaluated).

    Raises
    ------
    CertifyInputError
        A filter of ``base`` is not binomial.

    """
    classes = []
    for joint, f in zip(base.joints, base.filters):
        cls = None if f is None else binomial_class(*f)
        if cls is None:
            raise CertifyInputError(f'{joint}: the filter is not binomial (1 - s^n/(s + wc)^n '
                                    'family); the search starts from a binomial profile')
        classes.append(cls)
    rows = []
    for scale in scales:
        failed = False
        for factor in sorted(factors):
            row = _row(base, classes, factor, scale, None, w, budget)
            if not failed and row['noise_ok'] is not False:
                row = _row(base, classes, factor, scale, certify_model(
                    row['_ctrl'], arm, conditions, min_alpha), w, budget)
            rows.append(row)
            failed = failed or not row['certified']
            rows[-1]['data_ok'] = (_data_ok(rows[-1]['_ctrl'], data_dir, min_alpha)
                                   if rows[-1]['certified'] else None)
    ok = [r for r in rows if r['certified'] and r['data_ok'] is not False]
    best = max(ok, key=lambda r: (r['score'], r['min_alpha'])) if ok else None
    return rows, best


def format_rows(rows, joints):
    """Return the candidate table as text."""
    head = (f"{'factor':>7}{'J_n scale':>10}{'min alpha':>10}{'unstable':>9}  "
            + ''.join(f'{"1-Q " + j:>14}' for j in joints) + f"{'ratio':>8}{'|W_Q Q|':>9}"
            + '  verdict')
    data = {None: '', True: ', the data do not refuse it', False: ', the data REFUSE it'}
    out = [head, '-' * len(head)]
    for r in rows:
        alpha = f"{r['min_alpha']:>10.3f}" if r['evaluated'] else f"{'-':>10}"
        unst = f"{r['unstable_conditions']:>9d}" if r['evaluated'] else f"{'-':>9}"
        verdict = ('certified' if r['certified'] else 'fails' if r['evaluated']
                   else 'over the noise budget' if r['noise_ok'] is False
                   else 'not evaluated (a narrower filter failed)')
        noise = f"{max(r['noise']):>9.3f}" if r['noise'] else f"{'-':>9}"
        out.append(f"{r['factor']:>7.3g}{r['scale']:>10.3g}{alpha}{unst}  "
                   + ''.join(f'{v:>14.4g}' for v in r['rejection'])
                   + f"{r['score']:>8.3f}{noise}  {verdict}{data[r.get('data_ok')]}")
    return '\n'.join(out)


def _floats(text):
    try:
        vals = [float(v) for v in text.split(',') if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected comma-separated numbers, got {text!r}')
    if not vals or not all(np.isfinite(v) and v > 0 for v in vals):
        raise argparse.ArgumentTypeError(f'expected numbers > 0, got {text!r}')
    return vals


def write_candidate(path, row, description):
    """Write the chosen candidate as a parameter file with the one profile ``binomial``."""
    from dob_tools.design.param_yaml import write_params_yaml
    ctrl = row['_ctrl']
    joints = [{'name': j, 'kp': ctrl.kp[i], 'kd': ctrl.kd[i], 'J_n': ctrl.j_n[i],
               'B_n': ctrl.b_n[i]} for i, j in enumerate(ctrl.joints)]
    prof = {'description': description}
    prof.update({j: {'num': list(ctrl.filters[i][0]), 'den': list(ctrl.filters[i][1])}
                 for i, j in enumerate(ctrl.joints)})
    write_params_yaml(path, joints, {'binomial': prof}, active='binomial')


def main(argv=None):
    """Entry point: search, print the table, write the chosen candidate; return the status."""
    p = ArgumentParser(prog='certify_search', description=__doc__.splitlines()[0])
    p.add_argument('params', nargs='+', help='controller parameter file(s) with a binomial '
                   'profile (several: layered as --params-file, later files win)')
    p.add_argument('--profile', default='binomial', help='start profile (default binomial)')
    p.add_argument('--model', default='', metavar='WORKSPACE.yaml',
                   help='workspace (default the paper arm workspace)')
    p.add_argument('--arm', metavar='ARM.yaml', help='arm (default the paper arm)')
    p.add_argument('--factors', type=_floats, default=list(DEFAULT_FACTORS))
    p.add_argument('--scales', type=_floats, default=list(DEFAULT_SCALES))
    p.add_argument('--min-alpha', type=float, default=DEFAULT_MIN_ALPHA)
    p.add_argument('--frequency', type=float, default=DISTURBANCE_FREQUENCY,
                   help='disturbance frequency of the rejection measure [rad/s]')
    p.add_argument('--data', metavar='IDENT_DIR', help='choose only candidates no measured '
                   'line of this identify_joints folder fails (certify --data)')
    p.add_argument('--spec', metavar='SPEC.yaml', help='design spec whose W_Q per joint is '
                   'the noise budget, max |W_Q Q| <= 1 (eq. (23); default: none)')
    p.add_argument('--out', metavar='OUT.yaml', help='write the chosen candidate here')
    p.add_argument('--json', metavar='OUT.json', help='write the table as JSON')
    args = p.parse_args(argv)
    try:
        from flexible_arm_sim.params import load_arm_params
        base, label = load_candidate(args.params, args.profile)
        try:
            arm = load_arm_params(args.arm)
        except ValueError as err:
            raise CertifyInputError(str(err)) from None
        ws = args.model or str(default_workspace_path())
        conditions, _ = load_workspace(ws, base.n_joints)
        budget = load_budget(args.spec, base.joints) if args.spec else None
        rows, best = search(base, arm, conditions, args.factors, args.scales, args.min_alpha,
                            args.frequency, args.data, budget)
    except CertifyInputError as err:
        print(f'certify_search: error: {err}', file=sys.stderr)
        return 2
    print(f'certify_search: {label} of {" + ".join(args.params)}, workspace {ws}; rejection '
          f'|1 - Q(j{args.frequency:g})| per joint, ratio = smallest joint ratio to the start; '
          + (f'noise budget max |W_Q Q| <= 1 with the W_Q of {args.spec}' if args.spec
             else 'no noise budget (--spec)'))
    print(format_rows(rows, base.joints))
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as fh:
            json.dump({'params': args.params, 'profile': args.profile, 'workspace': ws,
                       'noise_budget': args.spec,
                       'frequency': args.frequency, 'joints': list(base.joints),
                       'rows': [{k: v for k, v in r.items() if not k.startswith('_')}
                                for r in rows]}, fh, indent=1)
    if best is None:
        print('certify_search: no candidate of the grid is certified'
              + (' within the noise budget' if args.spec else '')
              + (' and not refused by the data' if args.data else ''))
        return 1
    desc = (f"certified search: {label} cutoffs x {best['factor']:g}, J_n x {best['scale']:g}"
            f" (min alpha {best['min_alpha']:.3f}, rejection at {args.frequency:g} rad/s "
            f"{best['score']:.2f} x better"
            + (f", max |W_Q Q| {max(best['noise']):.3f}" if best['noise'] else '') + ')')
    if args.out:
        write_candidate(args.out, best, desc)
    print(f'chosen: {desc}' + (f'; wrote {args.out}' if args.out else ''))
    return 0


if __name__ == '__main__':
    sys.exit(main())
