# dob_tools/certify/search.py - the certified Q-filters that reject a disturbance best
r"""Design against the certificate: Q-filters shaped for rejection, and ``J_n``, certified.

The filters of every joint are searched together, with the nominal inertia ``J_n`` as a design
variable, subject to the certificate on every condition of the workspace and to the noise
budget of each joint, eq. (23) :math:`\max_\omega |W_Q Q| \le 1` (the spec's ``W_Q``;
default the paper's, ``config/design/paper_design.yaml``).

The family. A start filter of the class ``(n, 1, n - 1)`` (the paper's ``(3, 1, 2)``: the
binomial ``1 - s^3/(s + w_c)^3`` or eqs. (25)-(26)) is :math:`Q = 1 - s^n/D(s)`, ``D`` monic
of degree ``n``, so any Hurwitz ``D`` gives a filter of the class. Rejection is the sensitivity
of the observer loop at the disturbance frequency (default 0.5 rad/s, Fig. 10),
:math:`|1 - Q(j\omega_d)| = \omega_d^n / |D(j\omega_d)|`: the fraction of a disturbance the
observer leaves. Per joint, :func:`shaped_filter` finds the ``D`` of largest
:math:`|D(j\omega_d)|` within the budget (SLSQP on the logarithms of its coefficients,
:math:`|W_Q Q| \le 1` on the spec's grid): at high frequency :math:`Q \to d_{n-1}/s` fixes
:math:`d_{n-1}` (the binomial of the paper sits on the budget), and the rest of the budget
goes to a lightly damped pole pair that raises :math:`d_0`, the low-frequency gain of ``D``.
A candidate at ``level`` t in [0, 1] has the coefficients of ``D`` interpolated between the
start's (t = 0) and the shaped filter's (t = 1) on every joint, and ``J_n`` scaled by
``scale`` (gains and ``B_n`` unchanged). It is certified on the model
(:func:`.model_form.certify_model`: no unstable closed-loop pole and disk margin
``alpha >= min_alpha`` at every condition) when it is within the budget.

A candidate's ratio is, per joint, the start's :math:`|1 - Q|` over the candidate's; its score
is the smallest joint ratio. Per ``scale`` the levels are tried in increasing order and the
row stops at the first that fails (the table says which points were not evaluated). The chosen
candidate is the certified one of the best score, then of the smallest ``J_n`` (the observer's
torque noise, :math:`J_n |Q(j\omega)|\,\omega` times the velocity noise, grows with it), then
of the largest margin. With ``data_dir`` (``identify_joints`` output folders) a
model-certified candidate is also checked on the data (:func:`.data_form.certify_data`: the
measured lines, and between them the fitted models with their misfit allowance) and chosen
only when no condition of the data fails.

Usage: ``certify_search PARAMS [PARAMS ...] [--profile binomial]
[--model WS.yaml] [--levels 0,0.25,...] [--scales 1,1.5,...] [--data IDENT_DIR ...]
[--spec SPEC.yaml] [--out OUT.yaml] [--json OUT.json]``; the chosen candidate is written as
the profile ``certified``; exit 0 a certified candidate was found (and written), 1 none,
2 bad input.
"""

import argparse
import dataclasses
import json
import sys

from dob_common.files import write_atomic
from dob_common.spinning import ArgumentParser
import numpy as np

from dob_tools.certify.inputs import (CertifyInputError, check_outputs, default_workspace_path,
                                      load_candidate, load_workspace, shipped_config)
from dob_tools.certify.model_form import certify_model, DEFAULT_MIN_ALPHA

__all__ = ['rejection', 'noise_gain', 'load_budget', 'filter_class', 'shaped_filter',
           'candidate', 'search', 'main', 'PROFILE']

DEFAULT_LEVELS = (0.0, 0.25, 0.5, 0.75, 1.0)
DEFAULT_SCALES = (1.0, 1.5, 2.0, 3.0)
DISTURBANCE_FREQUENCY = 0.5   # [rad/s], Fig. 10
#: Excess of max |W_Q Q| over 1 still inside the noise budget.
NOISE_TOLERANCE = 1e-3
#: The profile the chosen candidate is written as.
PROFILE = 'certified'
#: The paper's design spec, whose W_Q (eq. (23)) is the default noise budget.
DEFAULT_SPEC = 'paper_design.yaml'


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
        msg = str(err)
        raise CertifyInputError(msg if str(path) in msg else f'{path}: {msg}') from None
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


def filter_class(num, den, rtol=1e-9):
    """Return ``n`` when ``num/den`` is ``1 - s^n/D`` (class ``(n, 1, n - 1)``), else ``None``.

    ``D = den/den[0]`` must be Hurwitz with positive coefficients.
    """
    den = np.asarray(den, dtype=float)
    num = np.asarray(num, dtype=float)
    n = len(den) - 1
    if n < 1 or len(num) != n or not den[0] > 0.0:
        return None
    d = den / den[0]
    if not np.all(d > 0.0) or not np.all(np.roots(d).real < 0.0):
        return None
    if not np.allclose(num / den[0], d[1:], rtol=rtol, atol=0.0):
        return None
    return n


def shaped_filter(den, wq, grid, w=DISTURBANCE_FREQUENCY):
    r"""Return ``(num, den)``: the filter ``1 - s^n/D`` of the largest :math:`|D(j w)|` in budget.

    Starts from ``D = den`` (monic, a filter of the class within the budget) and maximises
    :math:`\log|D(j w)|` over the logarithms of the coefficients of ``D`` (SLSQP), subject to
    :math:`|W_Q Q| \le 1 - 10^{-4}` on ``grid`` and the poles of ``D`` left of
    :math:`-10^{-3}`. The result is the start when the optimiser ends off the budget.
    """
    from scipy import optimize
    d0 = np.asarray(den, dtype=float) / float(den[0])
    n = len(d0) - 1
    s = 1j * np.asarray(grid, dtype=float)
    wqv = np.polyval(wq[0], s) / np.polyval(wq[1], s)
    sn = s ** n

    def coeffs(x):
        return np.concatenate(([1.0], np.exp(x)))

    def noise(x):
        dv = np.polyval(coeffs(x), s)
        return (1.0 - 1e-4) - np.abs(wqv * (dv - sn) / dv)

    def poles(x):
        return [-float(np.max(np.roots(coeffs(x)).real)) - 1e-3]

    res = optimize.minimize(lambda x: -np.log(abs(np.polyval(coeffs(x), 1j * w))),
                            np.log(d0[1:]), method='SLSQP',
                            constraints=[{'type': 'ineq', 'fun': noise},
                                         {'type': 'ineq', 'fun': poles}],
                            options={'maxiter': 300, 'ftol': 1e-12})
    d = coeffs(res.x)
    if not (np.all(noise(res.x) >= -NOISE_TOLERANCE) and poles(res.x)[0] >= 0.0
            and abs(np.polyval(d, 1j * w)) > abs(np.polyval(d0, 1j * w))):
        d = d0
    return tuple(d[1:].tolist()), tuple(d.tolist())


def candidate(base, starts, shaped, level, scale):
    """Return ``base`` with every ``D`` at ``level`` from start to shaped, ``J_n`` x ``scale``."""
    filters = []
    for d_start, d_shaped in zip(starts, shaped):
        d = (1.0 - level) * np.asarray(d_start) + level * np.asarray(d_shaped)
        filters.append((tuple(d[1:].tolist()), tuple(d.tolist())))
    return dataclasses.replace(base, filters=tuple(filters),
                               j_n=tuple(j * scale for j in base.j_n))


def _data_ok(ctrl, data_dir, min_alpha):
    """Return ``None`` (no data), else whether no condition of ``data_dir`` fails."""
    if data_dir is None:
        return None
    from dob_tools.certify.data_form import certify_data
    rows = certify_data(ctrl, data_dir, min_alpha)['conditions']
    return all(r['verdict'] != 'fail' for r in rows)


def _row(ctrl, level, scale, ref, w, budget):
    """Return the row of a candidate before its certificate (noise and rejection)."""
    noise = [noise_gain(*f, wq, budget[1]) for f, wq in zip(ctrl.filters, budget[0])]
    rej = [rejection(*f, w) for f in ctrl.filters]
    return {'level': level, 'scale': scale, 'evaluated': False, 'certified': False,
            'noise': noise, 'noise_ok': max(noise) <= 1.0 + NOISE_TOLERANCE,
            'min_alpha': None, 'unstable_conditions': 0,
            'J_n': list(ctrl.j_n), 'filters': [[list(f[0]), list(f[1])] for f in ctrl.filters],
            'rejection': rej, 'ratio': [a / b for a, b in zip(ref, rej)],
            'score': min(a / b for a, b in zip(ref, rej)), '_ctrl': ctrl, '_result': None}


def _add_certificate(row, result):
    """Enter a model certificate (:func:`.model_form.certify_model`) into ``row``."""
    rows = result['conditions']
    row.update(evaluated=True, certified=bool(result['certified']), _result=result,
               min_alpha=min(r['alpha'] for r in rows) if rows else None,
               unstable_conditions=sum(r['unstable_poles'] > 0 for r in rows))


def search(base, arm, conditions, budget, levels=DEFAULT_LEVELS, scales=DEFAULT_SCALES,
           min_alpha=DEFAULT_MIN_ALPHA, w=DISTURBANCE_FREQUENCY, data_dir=None):
    """Return ``(rows, best)``: every grid point (a dict) and the chosen one (or ``None``).

    ``budget``: :func:`load_budget`; a candidate over it is not certified (nor evaluated).

    Raises
    ------
    CertifyInputError
        A filter of ``base`` is not of the class ``(n, 1, n - 1)``, or the start is over the
        budget.

    """
    starts, shaped = [], []
    for joint, f, wq in zip(base.joints, base.filters, budget[0]):
        if f is None or filter_class(*f) is None:
            raise CertifyInputError(f'{joint}: the start filter is not 1 - s^n/D(s) (class '
                                    '(n, 1, n - 1), Hurwitz D); the search starts from one')
        start_noise = noise_gain(*f, wq, budget[1])
        if start_noise > 1.0 + NOISE_TOLERANCE:
            raise CertifyInputError(f'{joint}: the start filter is over the noise budget, max '
                                    f'|W_Q Q| = {start_noise:.3g} > 1')
        d = tuple((np.asarray(f[1], float) / f[1][0]).tolist())
        starts.append(d)
        shaped.append(shaped_filter(d, wq, budget[1], w)[1])
    ref = [rejection(*f, w) for f in base.filters]
    rows = []
    for scale in scales:
        failed = False
        for level in sorted(levels):
            ctrl = candidate(base, starts, shaped, level, scale)
            row = _row(ctrl, level, scale, ref, w, budget)
            if not failed and row['noise_ok']:
                _add_certificate(row, certify_model(ctrl, arm, conditions, min_alpha))
            rows.append(row)
            failed = failed or not row['certified']
            row['data_ok'] = (_data_ok(ctrl, data_dir, min_alpha) if row['certified']
                              else None)
    ok = [r for r in rows if r['certified'] and r['data_ok'] is not False]
    best = max(ok, key=lambda r: (round(r['score'], 9), -r['scale'], r['min_alpha'])) \
        if ok else None
    return rows, best


def format_rows(rows, joints):
    """Return the candidate table as text."""
    head = (f"{'level':>6}{'J_n scale':>10}{'min alpha':>10}{'unstable':>9}  "
            + ''.join(f'{"1-Q " + j:>14}' for j in joints) + f"{'ratio':>8}{'|W_Q Q|':>9}"
            + '  verdict')
    data = {None: '', True: ', the data do not refuse it', False: ', the data REFUSE it'}
    out = [head, '-' * len(head)]
    for r in rows:
        alpha = f"{r['min_alpha']:>10.3f}" if r['evaluated'] else f"{'-':>10}"
        unst = f"{r['unstable_conditions']:>9d}" if r['evaluated'] else f"{'-':>9}"
        verdict = ('certified' if r['certified'] else 'fails' if r['evaluated']
                   else 'over the noise budget' if not r['noise_ok']
                   else 'not evaluated (a lower level failed)')
        out.append(f"{r['level']:>6.3g}{r['scale']:>10.3g}{alpha}{unst}  "
                   + ''.join(f'{v:>14.4g}' for v in r['rejection'])
                   + f"{r['score']:>8.3f}{max(r['noise']):>9.3f}  {verdict}"
                   + data[r.get('data_ok')])
    return '\n'.join(out)


def _numbers(accept, what):
    """Return an argparse type: comma-separated finite numbers, each ``accept``-ed (``what``)."""
    def parse(text):
        try:
            vals = [float(v) for v in text.split(',') if v.strip()]
        except ValueError:
            raise argparse.ArgumentTypeError(f'expected comma-separated numbers, got {text!r}')
        if not vals or not all(np.isfinite(v) and accept(v) for v in vals):
            raise argparse.ArgumentTypeError(f'expected numbers {what}, got {text!r}')
        return vals
    return parse


def filters_text(ctrl):
    """Return the filters of ``ctrl`` as one line: ``joint: den`` with the poles' damping."""
    out = []
    for joint, (_, den) in zip(ctrl.joints, ctrl.filters):
        p = np.roots(den)
        zeta = min(float(-r.real / abs(r)) for r in p)
        out.append(f"{joint}: D = [{', '.join(f'{c:.5g}' for c in den)}] (least damping "
                   f'{zeta:.2f})')
    return '; '.join(out)


def write_candidate(path, row, description):
    """Write the chosen candidate as a parameter file with the one profile :data:`PROFILE`."""
    from dob_tools.design.param_yaml import write_params_yaml
    ctrl = row['_ctrl']
    joints = [{'name': j, 'kp': ctrl.kp[i], 'kd': ctrl.kd[i], 'J_n': ctrl.j_n[i],
               'B_n': ctrl.b_n[i]} for i, j in enumerate(ctrl.joints)]
    prof = {'description': description}
    prof.update({j: {'num': list(ctrl.filters[i][0]), 'den': list(ctrl.filters[i][1])}
                 for i, j in enumerate(ctrl.joints)})
    write_params_yaml(path, joints, {PROFILE: prof}, active=PROFILE)


def main(argv=None):
    """Entry point: search, print the table, write the chosen candidate; return the status."""
    p = ArgumentParser(prog='certify_search', description=__doc__.splitlines()[0])
    p.add_argument('params', nargs='+', help='controller parameter file(s) whose profile is '
                   'the start (several: layered as --params-file, later files win)')
    p.add_argument('--profile', default='binomial', help='start profile (default binomial)')
    p.add_argument('--model', default='', metavar='WORKSPACE.yaml',
                   help='workspace (default the paper arm workspace)')
    p.add_argument('--arm', metavar='ARM.yaml', help='arm (default the paper arm)')
    p.add_argument('--levels', type=_numbers(lambda v: 0.0 <= v <= 1.0, 'in [0, 1]'),
                   default=list(DEFAULT_LEVELS),
                   help='levels from the start filter (0) to the shaped one (1)')
    p.add_argument('--scales', type=_numbers(lambda v: v > 0.0, '> 0'),
                   default=list(DEFAULT_SCALES),
                   help='J_n scales')
    p.add_argument('--min-alpha', type=float, default=DEFAULT_MIN_ALPHA)
    p.add_argument('--frequency', type=float, default=DISTURBANCE_FREQUENCY,
                   help='disturbance frequency of the rejection measure [rad/s]')
    p.add_argument('--data', nargs='+', metavar='IDENT_DIR', help='choose only candidates no '
                   'measured line of these identify_joints folders fails (certify --data)')
    p.add_argument('--spec', metavar='SPEC.yaml', help='design spec whose W_Q per joint is '
                   "the noise budget, max |W_Q Q| <= 1 (eq. (23); default the paper's)")
    p.add_argument('--out', metavar='OUT.yaml', help='write the chosen candidate here')
    p.add_argument('--json', metavar='OUT.json', help='write the table as JSON')
    args = p.parse_args(argv)
    try:
        if not (np.isfinite(args.min_alpha) and args.min_alpha >= 0.0):
            raise CertifyInputError(f'--min-alpha: must be a finite number >= 0, got '
                                    f'{args.min_alpha}')
        check_outputs(args.out, args.json)
        from flexible_arm_sim.params import load_arm_params
        base, label = load_candidate(args.params, args.profile)
        if not 0.0 < args.frequency < np.pi / base.dt:      # NaN fails the comparison too
            raise CertifyInputError(f'--frequency: must lie in (0, {np.pi / base.dt:.6g}) '
                                    f'rad/s (below the Nyquist frequency of the loop), got '
                                    f'{args.frequency}')
        try:
            arm = load_arm_params(args.arm)
        except ValueError as err:
            raise CertifyInputError(str(err)) from None
        ws = args.model or str(default_workspace_path())
        conditions, _ = load_workspace(ws, base.n_joints)
        spec = args.spec or str(shipped_config('design', DEFAULT_SPEC, '--spec SPEC.yaml'))
        budget = load_budget(spec, base.joints)
        rows, best = search(base, arm, conditions, budget, args.levels, args.scales,
                            args.min_alpha, args.frequency, args.data)
    except CertifyInputError as err:
        print(f'certify_search: error: {err}', file=sys.stderr)
        return 2
    print(f'certify_search: from {label} of {" + ".join(args.params)}, workspace {ws}; '
          f'rejection |1 - Q(j{args.frequency:g})| per joint, ratio = smallest joint ratio to '
          f'the start; noise budget max |W_Q Q| <= 1 with the W_Q of {spec}')
    print(format_rows(rows, base.joints))
    desc = None if best is None else (
        f"certified search from {label}: level {best['level']:g}, J_n x {best['scale']:g} "
        f"(min alpha {best['min_alpha']:.3f}, rejection at {args.frequency:g} rad/s "
        f"{best['score']:.2f} x better, max |W_Q Q| {max(best['noise']):.3f})")
    try:
        if args.json:
            write_atomic(args.json, json.dumps(
                {'params': args.params, 'profile': args.profile, 'workspace': ws,
                 'noise_budget': spec, 'data': args.data, 'frequency': args.frequency,
                 'joints': list(base.joints),
                 'chosen': None if best is None else rows.index(best),
                 'rows': [{k: v for k, v in r.items() if not k.startswith('_')} for r in rows]},
                indent=1))
        if args.out and best is not None:
            write_candidate(args.out, best, desc)
    except OSError as err:
        print(f'certify_search: error: cannot write {err.filename}: {err.strerror}',
              file=sys.stderr)
        return 2
    if best is None:
        print('certify_search: no candidate of the grid is certified within the noise budget'
              + (' and not refused by the data' if args.data else ''))
        return 1
    print(f'filters: {filters_text(best["_ctrl"])}')
    print(f'chosen: {desc}' + (f'; wrote {args.out} (profile {PROFILE})' if args.out else ''))
    return 0


if __name__ == '__main__':
    sys.exit(main())
