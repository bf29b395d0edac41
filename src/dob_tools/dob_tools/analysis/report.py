# dob_tools/analysis/report.py - report.md, results.json and the comparison table.
"""Write the analysis: ``report.md`` (tables), ``results.json`` (every number) and the figures.

:func:`format_table` is the paper-vs-measured table that ``analyse_experiments`` also prints.
"""

import json
import math
import os

import numpy as np

from dob_tools.analysis.certificates import certificates_markdown
from dob_tools.analysis.compare import PAPER, PROFILES
from dob_tools.analysis.figures import plot_grid, plot_growth, plot_swap

__all__ = ['format_table', 'write_report']


def _fmt(x, spec='.4g'):
    """Format a number for the tables ('-' for missing)."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return '-'
    return format(x, spec)


def format_table(results):
    """Markdown table of the binomial / optimal comparison groups against the paper.

    Parameters
    ----------
    results : dict
        Output of :func:`analyse`.

    Returns
    -------
    str
        One row per comparison group and joint.
    """
    lines = ['| group | figure | side | joint | metric | binomial [rad] | paper | optimal [rad] '
             '| paper | ratio b/o | paper ratio | flags |',
             '|---|---|---|---|---|---|---|---|---|---|---|---|']
    for r in results['comparison']:
        lines.append(
            f'| {r["group"]} | {r["figure"] or "-"} | {r["side"] or "-"} | {r["joint"]} '
            f'| {r["metric"]} | {_fmt(r["binomial"])} | {_fmt(r["paper_binomial"])} '
            f'| {_fmt(r["optimal"])} | {_fmt(r["paper_optimal"])} | {_fmt(r["ratio"], ".3g")} '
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


def _filter_text(f):
    den = f.get('den') if f else None
    return '-' if not den else '[' + ', '.join(f'{float(v):.6g}' for v in den) + ']'


def _report_md(results, figures):
    """Text of report.md."""
    cut = results.get('binomial_cutoffs')
    lb = results['linear_bound']
    exps = results['experiments']
    lines = ['# DOB experiments vs. Yun & Su (2014), Sec. IV.C', '',
             f'Bags: `{results["out_dir"]}`. Flags: measured value differs from the paper by '
             f'more than {results["tolerance"]:.0%}, or the pattern differs (ratio < 1).', '',
             'Binomial cutoffs (live, profile binomial) [rad/s]: '
             + (', '.join(f'{k} = {v:.4g}' for k, v in cut.items()) if cut else
                'not in the live parameters; Table defaults '
                + ', '.join(f'{v["binomial_cutoff"]:.4g}' for v in lb.values())), '',
             '## Paper vs measured', '',
             'Each run names its metric in its entry of the experiment file: amplitude = '
             'half peak-to-peak over the last period(s) of the excitation; max_deviation = '
             'max |e(t) - e(t_step^-)| after the step. Rows pair the binomial and optimal run of '
             'one comparison group.', '', format_table(results), '']
    for line in results.get('refused') or []:
        lines.append(f'- **{line}**')
    for fig_key, paper in PAPER.items():
        lines.append(f'- {fig_key}: {paper["note"]}')
    lines += ['', "## Deployed filters (as loaded: the controller's parameter services after "
              'start-up and at the end of the run)', '',
              '| run | parameter files | active profile start -> end | joint '
              '| live Q denominator at start | at end |', '|---|---|---|---|---|---|']
    for name, e in exps.items():
        dep = e.get('deployed') or {}
        start, end = dep.get('start') or {}, dep.get('end') or {}
        files = ', '.join(f'`{p}`' for p in e.get('controller_params') or []) or '-'
        prof = f'{start.get("active_profile", "-")} -> {end.get("active_profile", "-")}'
        for j in (start.get('filters') or {'-': None}):
            lines.append(f'| {name} | {files} | {prof} | {j} '
                         f'| {_filter_text((start.get("filters") or {}).get(j))} '
                         f'| {_filter_text((end.get("filters") or {}).get(j))} |')
            files, prof = '"', '"'
    lines += ['', '## Runs', '',
              '| name | figure | profile | side | joint | metric | value [rad] '
              '| max abs / t_max | first stamps |', '|---|---|---|---|---|---|---|---|---|']
    for name, e in exps.items():
        ls = e.get('loop_start') or {}
        start_txt = ('0 s on every loop topic' if ls.get('complete')
                     else f'late: {ls.get("late")}' if ls else '-')
        if 'error' in e:
            lines.append(f'| {name} | {e.get("figure") or "-"} | {e.get("profile")} '
                         f'| {e.get("side") or "-"} | - | - | error: {e["error"]} | - | - |')
            continue
        for n, m in e['joints'].items():
            if e['metric'] == 'amplitude':
                val, extra = m['amplitude'], f'{m["max_abs"]:.4g}'
            elif e['metric'] == 'max_deviation':
                val, extra = m['max_deviation'], f't = {m["t_max"]:.3f} s'
            else:
                continue
            lines.append(f'| {name} | {e.get("figure") or "-"} | {e["profile"]} '
                         f'| {e.get("side") or "-"} | {n} | {e["metric"]} | {val:.4g} '
                         f'| {extra} | {start_txt} |')
    swaps = [e for e in exps.values() if 'swap' in e.get('metrics', {})]
    if swaps:
        lines += ['', '## Profile swap', '',
                  '| name | joint | t_switch [s] | max delta tau at switch [N m] '
                  '| typical / max before | max delta d_hat at switch [N m] '
                  '| typical / max before | amplitude before [rad] '
                  '| after [rad] |', '|---|---|---|---|---|---|---|---|---|']
        for e in swaps:
            for n, m in e['metrics']['swap'].items():
                lines.append(
                    f'| {e["name"]} | {n} | {m["t_switch"]:.4f} | {m["tau_jump"]:.4g} '
                    f'| {m["tau_typical"]:.3g} / {m["tau_typical_max"]:.3g} '
                    f'| {m["d_hat_jump"]:.4g} | {m["d_hat_typical"]:.3g} / '
                    f'{m["d_hat_typical_max"]:.3g} | {_fmt(m["amplitude_before"])} '
                    f'| {_fmt(m["amplitude_after"])} |')
    growth = [e for e in exps.values() if 'growth' in e.get('metrics', {})]
    if growth:
        lines += ['', '## Slow mode: growth or decay after the kick', '',
                  'Envelope = half peak-to-peak of the link-angle error; early: the first '
                  'window after t_start, late: the last window of the run; rate: least-squares '
                  'slope of the log envelope of consecutive segments against time (> 0 grows).',
                  '', '| name | profile | joint | early [rad] | late [rad] | late / early '
                  '| rate [1/s] | time constant [s] | segments | verdict |',
                  '|---|---|---|---|---|---|---|---|---|---|']
        for e in growth:
            for n, m in e['metrics']['growth'].items():
                lines.append(
                    f'| {e["name"]} | {e["profile"]} | {n} | {_fmt(m["early"])} '
                    f'| {_fmt(m["late"])} | {_fmt(m["ratio"], ".3g")} | {_fmt(m["rate"], "+.3g")} '
                    f'| {_fmt(m["time_constant"], ".3g")} | {m["segments"]} '
                    f'| {"grows" if m["grows"] else "decays"} |')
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
        sim = '; '.join(f'{r["group"]}: {_fmt(r["binomial"])} / {_fmt(r["optimal"])}'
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
    pred = {k: v for k, v in (results.get('prediction') or {}).items() if v and 'error' not in v}
    if pred:
        lines += ['', '## Linear prediction of the loop as deployed', '',
                  "Independent check of each run's first metric: the two-mass joint of eq. (19) "
                  "with the shaft, rotor and friction of the arm file the run's simulator "
                  'loaded, at the link inertia J_ii(q) of the held posture, P on the link angle, '
                  "D and observer on the motor velocity, the run's gains, nominal model and "
                  'live filter (`dob_tools.loop_analysis.disturbance_response`). Arm: '
                  + ', '.join(f'`{a}`' for a in sorted({v['arm'] for per in pred.values()
                                                        for v in per.values()}))
                  + '. At the link side the '
                  'observer sees the disturbance only through the shaft, so the error is set by '
                  'the shaft compliance and the PD loop, and the Q-filter shape hardly matters; '
                  'at the motor side the observer sees it directly and the low-frequency 1 - Q '
                  'decides.', '',
                  '| run | side | joint | profile | metric | linear prediction [rad] '
                  '| simulated [rad] | simulated / predicted |',
                  '|---|---|---|---|---|---|---|---|']
        for name, per_joint in pred.items():
            e = exps[name]
            for n, v in per_joint.items():
                sim = (e.get('joints', {}).get(n) or {}).get(e['metric'])
                ratio = sim / v['predicted'] if sim is not None and v['predicted'] > 0 else None
                lines.append(f'| {name} | {e.get("side")} | {n} | {e.get("profile")} '
                             f'| {e["metric"]} | {_fmt(v["predicted"])} | {_fmt(sim)} '
                             f'| {_fmt(ratio, ".3f")} |')
    if results.get('certificates'):
        lines += [''] + certificates_markdown(results['certificates'])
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
        Paths written: report.md, results.json, then ``<figure>_errors.png`` per figure label
        (``runs_errors.png`` for runs without one), ``<run>_swap.png`` per swap run and
        ``growth.png`` (the runs with a growth metric side by side).
    """
    os.makedirs(out_dir, exist_ok=True)
    series = results.get('_series', {})
    by_figure = {}
    for e in results['experiments'].values():
        if e['name'] in series and 'error' not in e and e.get('metric') in ('amplitude',
                                                                            'max_deviation'):
            by_figure.setdefault(e.get('figure'), []).append(e)
    figures = []
    for figure, exps in sorted(by_figure.items(), key=lambda kv: str(kv[0])):
        figures.append(plot_grid(results, figure, exps, os.path.join(
            out_dir, f'{figure or "runs"}_errors.png')))
    for e in results['experiments'].values():
        if e['name'] in series and 'error' not in e and 'swap' in e.get('metrics', {}):
            figures.append(plot_swap(results, e, os.path.join(out_dir,
                                                              f'{e["name"]}_swap.png')))
    growth = [e for e in results['experiments'].values()
              if e['name'] in series and 'error' not in e and 'growth' in e.get('metrics', {})]
    if growth:
        figures.append(plot_growth(results, growth, os.path.join(out_dir, 'growth.png')))
    from dob_common.files import write_atomic
    md = os.path.join(out_dir, 'report.md')
    write_atomic(md, _report_md(results, figures))
    js = os.path.join(out_dir, 'results.json')
    write_atomic(js, json.dumps(_jsonable(results), indent=2))
    return [md, js] + figures
