# dob_tools/identify/report_runs.py - the runs' sections of the data-driven report
"""Sections of ``data_driven_report.md`` on what was deployed and run.

The certified search (the table of ``certify_search --json``), Figs. 10/11
of the certified profile beside the paper's filters, and the slow mode at 20 kg, q2 = 0
(metric ``growth``). Each function returns Markdown lines.
"""

import os

__all__ = ['chosen_row', 'search_section', 'fig_table', 'growth_section']


def chosen_row(found):
    """Return the chosen row of a search JSON (``certify.search``), or ``None``."""
    return found['rows'][found['chosen']] if found and found['chosen'] is not None else None


def search_section(found, chosen):
    """Rows of the certified search: every candidate, and the one deployed."""
    if not found:
        return []
    L = ['## The certified search', '',
         f"From `{found['profile']}` with the identified nominal model: ``D`` of each joint's "
         '1 - s^n/D from the start (level 0) to the best rejection within the noise budget '
         f"max |W_Q Q| <= 1 of `{found['noise_budget']}` (level 1), J_n scaled; certified on "
         f"the model over `{found['workspace']}`, checked on the data"
         + (f" of {', '.join(f'`{d}`' for d in found['data'])}" if found.get('data') else '')
         + f". Rejection abs(1 - Q(j{found['frequency']:g})).", '',
         '| level | J_n scale | min alpha (model) | ratio to the start | max abs(W_Q Q) | '
         'verdict |', '|---|---|---|---|---|---|']
    for r in found['rows']:
        verdict = ('certified' + {None: '', True: ', data pass', False: ', data REFUSE'}[
            r.get('data_ok')] if r['certified'] else 'fails' if r['evaluated'] else '-')
        alpha = f"{r['min_alpha']:.3f}" if r['min_alpha'] is not None else '-'
        L.append(f"| {r['level']:g} | {r['scale']:g} | {alpha} | {r['score']:.2f} | "
                 f"{max(r['noise']):.3f} | {verdict} |")
    L += ['', (f"Deployed: level {chosen['level']:g}, J_n = "
               f"{', '.join(f'{j:.1f}' for j in chosen['J_n'])}, rejection "
               f"{chosen['score']:.2f} x the start's." if chosen
               else '**No candidate is certified: nothing deployed.**'), '']
    return L


def fig_table(res):
    """Rows ``| figure | side | filter | joint | paper | certified | certified/paper |``."""
    exps = res.get('experiments', {})
    rows = ['| figure | side | paper filter | joint | metric | paper [rad] | certified [rad] '
            '| ratio certified/paper |', '|---|---|---|---|---|---|---|---|']
    for name, e in sorted(exps.items()):
        if '_paper_' not in name or e.get('metric') not in ('amplitude', 'max_deviation'):
            continue
        twin = exps.get(name.split('_paper_')[0] + '_data_certified')
        for joint, m in sorted((e.get('joints') or {}).items()):
            key = e.get('metric')
            v = m.get(key) if key in m else m.get('max_abs')
            w = None
            if twin:
                tm = (twin.get('joints') or {}).get(joint, {})
                w = tm.get(key) if key in tm else tm.get('max_abs')
            tail = f'{w:.4g} | {w / v:.3f} |' if (w is not None and v) else 'n/a | n/a |'
            rows.append(f"| {e.get('figure')} | {e.get('side')} | {e.get('filter')} | {joint} "
                        f'| {key} | {v:.4g} | ' + tail)
    return rows


def growth_section(res, analysis_dir, out):
    """Return the rows of the slow-mode runs (metric ``growth``): envelopes, rates, figure."""
    runs = [e for _, e in sorted(res.get('experiments', {}).items())
            if 'growth' in (e.get('metrics') or {}) or e.get('metric') == 'growth']
    if not runs:
        return []
    L = ["## The slow mode at 20 kg, q2 = 0: the deployed filter beside the paper's optimal "
         'pair', '', 'A short kick, then the posture held for the rest of the run; envelope = '
         'half peak-to-peak of the link-angle error over the first and the last window, rate = '
         'the fitted slope of its log (> 0 grows).', '',
         '| run | profile | joint | early [rad] | late [rad] | late / early | rate [1/s] '
         '| verdict |', '|---|---|---|---|---|---|---|---|']
    for e in runs:
        if 'error' in e:
            L.append(f"| {e['name']} | {e.get('profile')} | - | error: {e['error']} "
                     '| | | | |')
            continue
        for joint, m in sorted(e['metrics']['growth'].items()):
            rate = m.get('rate')
            L.append(f"| {e['name']} | {e.get('profile')} | {joint} | {m['early']:.4g} "
                     f"| {m['late']:.4g} | {m['ratio']:.3g} | "
                     + ('-' if rate is None else f'{rate:+.3g}')
                     + f" | {'grows' if m['grows'] else 'decays'} |")
    png = os.path.join(analysis_dir, 'growth.png')
    if os.path.isfile(png):
        L += ['', f'![growth]({os.path.relpath(png, out)})']
    return L + ['']
