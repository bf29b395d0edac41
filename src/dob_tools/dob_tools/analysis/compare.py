# dob_tools/analysis/compare.py - pair the binomial and optimal runs and compare with the paper.
"""Comparison of the recorded runs with Yun & Su (2014), Figs. 9-11.

Runs name their pairing in the experiment file (``compare: {group, filter}``); each group
gives one row per joint with the binomial and the optimal value of the group's metric, the
paper's values (:data:`dob_common.paper.FIGURES`) and flags where they differ by more than
:data:`TOLERANCE` or the pattern differs. A group with two runs of the same filter is refused
(its rows carry no values and say why) instead of letting one run silently replace the other.
"""

from dob_common.paper import FIGURES as PAPER

__all__ = ['PAPER', 'PROFILES', 'TOLERANCE', 'compare']

#: Relative difference from the paper above which a measured value is flagged.
TOLERANCE = 0.2

#: The two filters a comparison group pairs.
PROFILES = ('binomial', 'optimal')


def _rel(measured, paper):
    """Relative difference ``measured/paper - 1``."""
    return measured / paper - 1.0


def _refused_rows(group, runs):
    """Rows of a group whose filter has more than one run: no values, the reason as flag."""
    dup = {prof: [e['name'] for e in exps] for prof, exps in runs.items() if len(exps) > 1}
    why = ('refused: ' + '; '.join(f'{len(names)} {prof} runs ({", ".join(sorted(names))})'
                                   for prof, names in sorted(dup.items()))
           + ' in one compare group (give each pair its own group)')
    first = next(iter(runs.values()))[0]
    names = []
    for exps in runs.values():
        for exp in exps:
            names += [n for n in exp['joints'] if n not in names]
    rows = []
    for n in names or ['-']:
        row = {'group': group, 'figure': first.get('figure'), 'side': first.get('side'),
               'joint': n, 'metric': first.get('metric')}
        for prof in PROFILES:
            row[f'{prof}_run'] = None
            row[prof] = None
            row[f'paper_{prof}'] = None
        row.update({'ratio': None, 'paper_ratio': None, 'flags': [why]})
        rows.append(row)
    return rows, why


def compare(experiments):
    """Binomial / optimal rows per comparison group and joint, with paper values and flags.

    Parameters
    ----------
    experiments : dict
        Run name -> result of one run (``group``, ``filter``, ``figure``, ``side``,
        ``metric``, ``joints``: its first metric per joint, or ``error``).

    Returns
    -------
    rows : list of dict
        Sorted by group: ``group, figure, side, joint, metric``, ``binomial``, ``optimal``
        (values or None), ``binomial_run``, ``optimal_run``, ``paper_binomial``,
        ``paper_optimal``, ``ratio``, ``paper_ratio``, ``flags``.
    refused : list of str
        One line per group refused because two runs share its group and filter.
    """
    rows, refused = [], []
    groups = {}
    for exp in experiments.values():
        if exp.get('group') and exp.get('filter') in PROFILES:
            groups.setdefault(exp['group'], {}).setdefault(exp['filter'], []).append(exp)
    for group, runs in sorted(groups.items()):
        if any(len(exps) > 1 for exps in runs.values()):
            group_rows, why = _refused_rows(group, runs)
            rows += group_rows
            refused.append(f'compare group {group!r}: {why}')
            continue
        pair = {prof: exps[0] for prof, exps in runs.items()}
        first = next(iter(pair.values()))
        figure, side, metric = first.get('figure'), first.get('side'), first.get('metric')
        paper = PAPER.get(figure, {})
        names = []
        for exp in pair.values():
            names += [n for n in exp['joints'] if n not in names]
        for i, n in enumerate(names):
            row = {'group': group, 'figure': figure, 'side': side, 'joint': n,
                   'metric': metric}
            for prof in PROFILES:
                exp = pair.get(prof)
                row[f'{prof}_run'] = exp['name'] if exp else None
                val = (exp['joints'].get(n, {}).get(metric)
                       if exp and 'error' not in exp and exp.get('metric') == metric else None)
                row[prof] = val
                row[f'paper_{prof}'] = (paper[prof][i] if prof in paper and i < len(paper[prof])
                                        else None)
            b, o = row['binomial'], row['optimal']
            row['ratio'] = b / o if b is not None and o is not None and o > 0 else None
            pr = paper.get('ratio')
            row['paper_ratio'] = pr[i] if pr and i < len(pr) else None
            flags = []
            for prof in PROFILES:
                m, p = row[prof], row[f'paper_{prof}']
                if m is not None and p is not None and abs(_rel(m, p)) > TOLERANCE:
                    flags.append(f'{prof} {_rel(m, p):+.0%} vs paper')
            if row['ratio'] is not None:
                if row['ratio'] < 1.0:
                    flags.append('pattern: optimal not smaller than binomial')
                if (row['paper_ratio'] is not None
                        and abs(_rel(row['ratio'], row['paper_ratio'])) > TOLERANCE):
                    flags.append(f'ratio {_rel(row["ratio"], row["paper_ratio"]):+.0%} vs paper')
            elif b is None or o is None:
                flags.append('missing ' + ' and '.join(p for p in PROFILES if row[p] is None))
            row['flags'] = flags
            rows.append(row)
    return rows, refused
