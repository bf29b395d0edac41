# dob_tools/identify/report.py - the report of scripts/run_data_driven_design.sh (Markdown + PNG)
"""Report of the data-driven design: FRFs, perturbations, weights, filters, certificates, runs.

``python -m dob_tools.identify.report --identified DIR [--design DIR] [--analysis FILE]
--out DIR``: reads what ``identify_joints`` wrote (``identification.json``, ``frfs.npz``),
the designer's ``design_record.json`` of the data-driven spec when there is one, and the
``results.json`` of ``analyse_experiments`` for the Fig. 10/11 runs; writes
``data_driven_report.md`` with

- ``bode.png``: measured torque -> link angle responses of every condition with the eq. (20)
  linearisation of the condition overlaid (the arm config of the runs' simulator: link inertia
  ``J_ii(q0, payload)``, Table C-I shaft and friction - no gravity, no coupling);
- ``delta.png``: ``|Delta|`` of every condition (measured lines), the fitted ``W_U`` and the
  paper's ``W_U`` (21)/(22);
- ``filters.png``: ``|Q|`` and ``|1 - Q|`` of the data-driven and the paper's filters;
- the tables: the fits, the W_U over-bound, the data bound of (11), the designer's verdict, the
  data certificates, the Fig. 10/11 metrics beside the paper's filters and the slow-mode runs
  (metric ``growth``: the deployed filter beside the paper's optimal pair at 20 kg, q2 = 0).
"""

import io
import json
import os
import sys

from dob_common import paper
from dob_common.files import check_output_dir, InputFileError, read_regular
from dob_common.plant.joint import flexible_joint_tf, loop_tf
from dob_common.spinning import ArgumentParser
import numpy as np

from dob_tools.design._lti import freqresp
from dob_tools.identify import study as S
from dob_tools.identify.frf import FRF
from dob_tools.identify.report_runs import chosen_row, fig_table, growth_section, search_section

__all__ = ['main', 'load_identification', 'PAPER_WU']

#: Largest JSON file read (identification.json, a sidecar, design_record.json, results.json)
#: and largest ``frfs.npz`` [bytes]; larger ones are refused before they are read.
MAX_JSON_BYTES, MAX_NPZ_BYTES = 64 * 1024 * 1024, 256 * 1024 * 1024

#: The paper's uncertainty weights, eqs. (21)/(22), per joint (dob_common.paper.W_U).
PAPER_WU = [paper.W_U[j] for j in paper.JOINTS]
#: The paper's filters per joint: optimal ((25)/(26)) and binomial (dob_common.paper).
PAPER_FILTERS = {
    'optimal': [paper.Q_OPT[j] for j in paper.JOINTS],
    'binomial': [paper.binomial_filter(paper.STRUCTURE['n'], paper.STRUCTURE['k'],
                                       paper.STRUCTURE['q'], paper.BINOMIAL_CUTOFF[j])
                 for j in paper.JOINTS]}


def _json(path):
    """Return the JSON document of the regular file ``path`` (bounded; errors name the file)."""
    try:
        return json.loads(read_regular(path, MAX_JSON_BYTES))
    except json.JSONDecodeError as err:
        raise ValueError(f'{path}: not JSON: {err}') from None


def load_identification(folder):
    """Return ``(record, idents)`` from ``identification.json`` and ``frfs.npz`` of ``folder``.

    ``idents`` has the structure of :func:`.pipeline.identify_condition` as far as the
    certificates need it (``fit`` and ``siso``).
    """
    record = _json(os.path.join(folder, 'identification.json'))
    path = os.path.join(folder, 'frfs.npz')
    try:
        arrays = np.load(io.BytesIO(read_regular(path, MAX_NPZ_BYTES, text=False)))
    except (OSError, ValueError, EOFError) as err:
        if isinstance(err, InputFileError):
            raise
        raise ValueError(f'{path}: not an npz archive of identify_joints: {err}') from None
    idents = []
    n = len(record['joints'])
    for c, fit in enumerate(record['fits']):
        siso = []
        for i in range(n):
            d = {}
            for key in ('motor_velocity', 'link_angle'):
                pre = f'c{c}_j{i}_{key}'
                coh = arrays[pre + '_coherence']
                d[key] = FRF(arrays[pre + '_w'], arrays[pre + '_G'], coh, coh, key)
            siso.append(d)
        idents.append({'fit': fit, 'siso': siso})
    return record, idents


def _conditions(record):
    """Return per condition ``{'posture', 'payload', 'arm_config'}`` from the runs' sidecars."""
    out = []
    for c, bags in enumerate(record['conditions']):
        cond = {'posture': None, 'payload': (record.get('payloads') or [None] * 99)[c],
                'arm_config': None}
        side = f'{bags[0]}.json' if bags and bags[0] else None
        if side and os.path.exists(side):
            sim = (_json(side).get('run') or {}).get('simulator') or {}
            cond['posture'] = sim.get('initial_positions')
            cond['payload'] = sim.get('payload', cond['payload'])
            cond['arm_config'] = sim.get('arm_config')
        out.append(cond)
    return out


def _eq20(conds, names):
    """Return per condition and joint the eq. (20) ``(num, den)`` of the simulated arm, or None."""
    try:
        from dob_common.plant import model
        from flexible_arm_sim.params import load_arm_params
    except ImportError:          # pragma: no cover - the simulator package is part of the set
        return None
    out = []
    for cond in conds:
        if cond['posture'] is None or cond['payload'] is None:
            return None
        arm = load_arm_params(cond['arm_config']) if cond['arm_config'] else load_arm_params()
        if list(arm.joint_names or names) != list(names):
            return None
        arm = model.with_payload(arm, float(cond['payload']))
        J = np.diag(model.inertia(arm, np.asarray(cond['posture'], dtype=float)))
        out.append([flexible_joint_tf(jp.K_f, jp.B, jp.B_M, jp.J_M, float(J[i]))
                    for i, jp in enumerate(arm.joints)])
    return out


def _label(cond, c):
    if cond['posture'] is None:
        return f'condition {c}'
    return f"{cond['payload']:g} kg, q2 = {cond['posture'][-1]:.2f}"


def _save(fig, out, name):
    """Lay out, write ``out/name`` (PNG, 110 dpi) and close ``fig``; return the path."""
    import matplotlib.pyplot as plt     # imported by _plots, after choosing the Agg backend
    fig.tight_layout()
    path = os.path.join(out, name)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _plots(out, record, idents, conds, filters):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    names = [j['name'] for j in record['joints']]
    n = len(names)
    eq20 = _eq20(conds, names)
    paths = {}
    fig, ax = plt.subplots(2, n, figsize=(6 * n, 7), squeeze=False)
    for i in range(n):
        for c, d in enumerate(idents):
            f = d['siso'][i]['link_angle']
            line, = ax[0, i].loglog(f.w, np.abs(f.G), '.', ms=3, label=_label(conds[c], c))
            ax[1, i].semilogx(f.w, np.degrees(np.unwrap(np.angle(f.G))), '.', ms=3,
                              color=line.get_color())
            if eq20 is not None:
                wd = np.geomspace(f.w[0], f.w[-1], 2000)
                g = freqresp(*eq20[c][i], wd) * np.exp(-1j * wd * 1.5e-3)
                ax[0, i].loglog(wd, np.abs(g), '-', lw=0.8, color=line.get_color())
                ax[1, i].semilogx(wd, np.degrees(np.unwrap(np.angle(g))), '-', lw=0.8,
                                  color=line.get_color())
        ax[0, i].set_title(f'{names[i]}: torque -> link angle' + (
            ' (dots: measured, lines: eq. (20))' if eq20 is not None else ' (measured)'),
            fontsize=9)
        ax[0, i].set_ylabel('|q/tau| [rad/(N m)]')
        ax[1, i].set_ylabel('phase [deg]')
        ax[1, i].set_xlabel('w [rad/s]')
        ax[0, i].legend(fontsize=6)
    paths['bode'] = _save(fig, out, 'bode.png')

    fig, ax = plt.subplots(1, n, figsize=(6 * n, 4.5), squeeze=False)
    for i, jr in enumerate(record['joints']):
        w, d = S.measured_perturbations(idents, i, jr['J_n'], jr['B_n'])
        for c, (dq, _) in d.items():
            ax[0, i].loglog(w, np.abs(dq), '.', ms=3, label=_label(conds[c], c))
        wd = np.geomspace(1e-2, w[-1], 2000)
        ax[0, i].loglog(wd, np.abs(freqresp(*jr['W_U'], wd)), 'k-', lw=1.5,
                        label=f"fitted W_U (order {jr.get('wu_order', '?')})")
        if i < len(PAPER_WU):
            ax[0, i].loglog(wd, np.abs(freqresp(*PAPER_WU[i], wd)), 'r--', lw=1.2,
                            label="paper's W_U (21)/(22)")
        ax[0, i].set_title(f"{jr['name']}: |Delta| (J_n = {jr['J_n']:.1f}, "
                           f"B_n = {jr['B_n']:.1f}, gravity stiffness out)")
        ax[0, i].set_xlabel('w [rad/s]')
        ax[0, i].legend(fontsize=6)
    paths['delta'] = _save(fig, out, 'delta.png')

    fig, ax = plt.subplots(1, n, figsize=(6 * n, 4.5), squeeze=False)
    wd = np.geomspace(1e-2, 1e3, 1500)
    for i in range(n):
        for label, (num, den) in filters[i].items():
            q = freqresp(np.asarray(num), np.asarray(den), wd)
            line, = ax[0, i].loglog(wd, np.abs(q), label=f'|Q| {label}')
            ax[0, i].loglog(wd, np.abs(1 - q), '--', color=line.get_color(),
                            label=f'|1 - Q| {label}')
        ax[0, i].set_title(f'{names[i]}: Q-filters')
        ax[0, i].set_xlabel('w [rad/s]')
        ax[0, i].set_ylim(1e-6, 3)
        ax[0, i].legend(fontsize=6)
    paths['filters'] = _save(fig, out, 'filters.png')
    return paths


def _design_filters(design_dir):
    """Return ``(records, {joint: {label: (num, den, certificate)}})`` of the designer's record."""
    if not design_dir:
        return None, {}
    path = os.path.join(design_dir, 'design_record.json')
    if not os.path.exists(path):
        return None, {}
    rec = _json(path)
    joints = rec['joints'] if isinstance(rec, dict) and 'joints' in rec else rec
    out = {}
    for r in joints:
        out[r['joint']] = {k: (r['filters'][k]['num'], r['filters'][k]['den'],
                               r['filters'][k]['certificate'])
                           for k in ('optimal', 'binomial') if k in r.get('filters', {})}
    return joints, out


def _data_certificates(record, idents, gains, filters):
    """Rows: per joint and filter, the paper-loop and deployed-loop data certificates."""
    rows = []
    for i, jr in enumerate(record['joints']):
        kp, kd, J_n, B_n = gains[i]
        w, d = S.measured_perturbations(idents, i, J_n, B_n)
        L = freqresp(*loop_tf(J_n, B_n, kp, kd), w)
        for label, (num, den) in filters[i].items():
            q = freqresp(np.asarray(num), np.asarray(den), w)
            t = (L + q) / (1 + L)
            paper = max((float(np.max(np.abs(dq * t))), c) for c, (dq, _) in d.items())
            dep = S.deployed_certificate(idents, i, J_n, B_n, kp, kd, num, den)
            rows.append((jr['name'], label, kp, kd, paper, dep))
    return rows


def _fmt_tf(num, den):
    return (f"[{', '.join(f'{v:.6g}' for v in num)}] / [{', '.join(f'{v:.6g}' for v in den)}]")


def _is_search_record(doc):
    """Whether ``doc`` holds what the report reads of a ``certify_search --json`` record."""
    row_keys = ('level', 'scale', 'min_alpha', 'score', 'noise', 'certified', 'evaluated')
    if not (isinstance(doc, dict) and all(k in doc for k in (
            'profile', 'noise_budget', 'workspace', 'frequency', 'rows', 'chosen'))
            and isinstance(doc['rows'], list)
            and all(isinstance(r, dict) and all(k in r for k in row_keys) for r in doc['rows'])):
        return False
    data = doc.get('data')
    if data is not None and not (isinstance(data, list) and all(isinstance(d, str) for d in data)):
        return False
    chosen = doc['chosen']
    return chosen is None or (type(chosen) is int and 0 <= chosen < len(doc['rows']))


def write_report(identified, out, design_dir=None, analysis=None, search=None):
    """Write ``out/data_driven_report.md`` and its figures; return its path."""
    check_output_dir(out)
    found = _json(search) if search else None
    if found is not None and not _is_search_record(found):
        raise ValueError(f'{search}: not a certify_search --json record (profile, noise_budget, '
                         'workspace, frequency, rows, chosen: a row index or null; data: '
                         'folders or null)')
    chosen = chosen_row(found)
    record, idents = load_identification(identified)
    # every input is read before anything is written (absent: the analysis failed)
    res = _json(analysis) if analysis and os.path.exists(analysis) else None
    conds = _conditions(record)
    names = [j['name'] for j in record['joints']]
    ctrl = record['controller']
    _, dd = _design_filters(design_dir)
    filters = []
    for i, name in enumerate(names):
        f = {}
        if i < 2:
            f['paper optimal (25)/(26)'] = PAPER_FILTERS['optimal'][i]
            f['paper binomial'] = PAPER_FILTERS['binomial'][i]
        for k, v in dd.get(name, {}).items():
            f[f'data-driven {k}'] = v[:2]
        if chosen:
            f['certified (search)'] = chosen['filters'][i]
        filters.append(f)
    os.makedirs(out, exist_ok=True)
    figs = _plots(out, record, idents, conds, filters)
    L = ['# Data-driven Q-filter design: identification -> design -> certificate -> runs', '',
         f"Conditions: {len(idents)} (from {sum(len(b) for b in record['conditions'])} bags); "
         f"joints: {', '.join(names)}; PD gains of the runs: kp = {ctrl['kp']}, "
         f"kd = {ctrl['kd']}.", '',
         '## Identified models', '',
         '| condition | joint | J_M + J_ii [kg m^2] | B + B_M [N m s/rad] | k_g [N m/rad] | '
         'shaft mode (locked) [rad/s] | fit cost |', '|---|---|---|---|---|---|---|']
    for c, fit in enumerate(record['fits']):
        for i, j in enumerate(fit['joints']):
            L.append(f"| {_label(conds[c], c)} | {names[i]} | {j['J_total']:.2f} | "
                     f"{j['B_total']:.2f} | {j['k_g']:.1f} | {j['w_locked']:.3f} | "
                     f"{fit['cost']:.3g}{' (refit)' if fit.get('refit') else ''} |")
    L += ['', f"![Bode]({os.path.basename(figs['bode'])})", '',
          'Dots: measured (closed-loop-safe estimate with the excitation as reference, the '
          "other joints in their loops); lines: eq. (20) of the condition (the simulated arm's "
          'link inertia, Table C-I shaft and friction, 1.5 ms for the measurement delay and '
          'the zero-order hold). Eq. (20) has neither the gravity stiffness nor the coupling '
          'of the other link, hence the differences at low frequency and near the modes.', '',
          '## Perturbation and weights', '',
          '| joint | J_n | B_n | W_U (fitted) | over-bound min abs(W_U/Delta) (lines) | '
          '(models between lines) | data bound of (11): max abs(Delta T0) |',
          '|---|---|---|---|---|---|---|']
    study = record.get('study') or {}
    for i, jr in enumerate(record['joints']):
        b, bd = jr['bound_measured'], jr['bound_models']
        s11 = (study.get('joints') or [{}] * len(names))[i].get('bound_11') or {}
        L.append(f"| {jr['name']} | {jr['J_n']:.2f} | {jr['B_n']:.2f} | "
                 f"{_fmt_tf(*jr['W_U'])} | {b['ratio']:.4f} at {b['w']:.4g} rad/s | "
                 f"{bd['ratio']:.4f} at {bd['w']:.4g} rad/s | "
                 + (f"{s11['peak']:.3f} at {s11['w']:.4g} rad/s" if s11 else 'n/a') + ' |')
    L += ['', f"![Delta]({os.path.basename(figs['delta'])})", '',
          'Any W_U that bounds the measured Delta has ||W_U T0|| >= max |Delta T0| (the last '
          'column, which depends only on the data, the nominal model and the PD gains): where '
          'it is >= 1, condition (11) fails for every such W_U - of any order, with any '
          "margin - and neither the paper's design nor the designer can certify a filter."]
    for row in study.get('joints', []):
        sweep = ', '.join(f"J_n = {r['J_n']:.1f}: {r['peak']:.3f}" for r in row['nominal_sweep'])
        L.append(f"- {row['name']}: nominal sweep {sweep}.")
        if row.get('payload_subsets'):
            L.append('  Payload subsets: ' + ', '.join(
                f"{'/'.join(f'{p:g}' for p in r['payloads'])} kg: {r['peak']:.3f}"
                for r in row['payload_subsets']) + '.')
        L.append('  PD gains x alpha (data bound of (11) / deployed loop PD-only max |M|): '
                 + ', '.join(f"{r['scale']:g}: {r['bound_11']['peak']:.3f} / "
                             f"{r['deployed_pd_only']['peak']:.3f}" for r in row['gain_scales'])
                 + '.')
    search = study.get('certify_search')
    if search:
        L += ['', 'Search of a PD gain scale at which the designer certifies: '
              + (f"**certified at x {search['scale']:g}**" if search['scale'] is not None
                 else '**none of the tried scales certifies**') + '.', '']
        for tr in search['tried']:
            bounds = ', '.join(f'{b:.3f}' for b in tr['bounds'])
            L.append(f"- x {tr['scale']:g}: data bounds {bounds} - {tr['verdict']}")
    L += ['', '## Designed filters and certificates', '']
    if dd:
        L.append('Designer (at the gains of the runs):')
    for name, fl in dd.items():
        for k, (num, den, cert) in fl.items():
            bad = [kk for kk, c in cert['conditions'].items() if not c['holds']
                   and kk != 'family_closed_loop_paper']
            L.append(f'- {name} {k}: Q = {_fmt_tf(num, den)}: '
                     f"{'CERTIFIED' if cert['certified'] else 'NOT certified'}"
                     f"{'' if cert['model_valid'] else ' (model check (4) fails)'}"
                     + (f" - failing: {', '.join(bad)}" if bad else ''))
    L.append('')
    if not dd:
        L += ['The designer refused the spec identified at the gains of the runs (see '
              'design.log): condition (11) fails, as the data bound above proves it must.', '']
    gains = []
    for i, jr in enumerate(record['joints']):
        gains.append((float(ctrl['kp'][i]), float(ctrl['kd'][i]), jr['J_n'], jr['B_n']))
    rows = _data_certificates(record, idents, gains, filters)
    L += ['Data certificates on the measured lines of every condition (they hold on that grid '
          "and those conditions only). Paper's loop: max |Delta T| with T = (L + Q)/(1 + L) of "
          '(3); deployed loop (D and DOB on the motor velocity): max |M| of '
          ':mod:`dob_tools.identify.study`. < 1: certified on the data.', '',
          '| joint | filter | kp / kd | paper loop max abs(Delta T) | deployed loop max abs(M) |',
          '|---|---|---|---|---|']
    for name, label, kp, kd, literal, dep in rows:
        L.append(f'| {name} | {label} | {kp:g} / {kd:g} | {literal[0]:.3f} '
                 f"({'holds' if literal[0] < 1 else 'fails'}) | {dep['peak']:.3f} at "
                 f"{dep['w']:.4g} rad/s ({'holds' if dep['holds'] else 'fails'}) |")
    L += ['', f"![filters]({os.path.basename(figs['filters'])})", '']
    L += search_section(found, chosen)
    if res is not None:
        L += ["## Figs. 10/11 with the certified profile beside the paper's filters", '']
        L += fig_table(res)
        L += ['', 'Metrics: amplitude of the link-angle error at the disturbance frequency '
              '(Fig. 10), largest deviation after the step (Fig. 11), from '
              f'`{analysis}`; the disturbance responses are the figures of the analysis '
              'report beside it (report.md).', '']
        L += growth_section(res, os.path.dirname(os.path.abspath(analysis)), out)
    path = os.path.join(out, 'data_driven_report.md')
    with open(path, 'w', encoding='utf-8') as fh:
        fh.write('\n'.join(L) + '\n')
    return path


def main(argv=None):
    """Entry point; returns the exit status (1: missing or malformed input)."""
    ap = ArgumentParser(prog='python -m dob_tools.identify.report')
    ap.add_argument('--identified', required=True, help='output folder of identify_joints')
    ap.add_argument('--design', default=None, help='design_qfilter output of the spec')
    ap.add_argument('--analysis', default=None, help='results.json of analyse_experiments')
    ap.add_argument('--search', default=None,
                    help='JSON of certify_search (the deployed candidate)')
    ap.add_argument('--out', required=True)
    args = ap.parse_args(argv)
    try:
        path = write_report(args.identified, args.out, args.design, args.analysis,
                            args.search)
    except (OSError, KeyError, ValueError) as exc:
        print(f'report: error: {exc}', file=sys.stderr)
        return 1
    print(f'report: {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
