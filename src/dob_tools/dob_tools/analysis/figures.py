# dob_tools/analysis/figures.py - the PNG figures of the report (matplotlib, Agg).
"""Error plots per figure label, the swap plot and the slow-mode plot, in the paper's styles.

Binomial runs are dotted and optimal runs solid, as in Figs. 9-11 of Yun & Su (2014).
matplotlib is imported inside the functions (Agg backend), so the rest of the analysis does
not need it.
"""

__all__ = ['SIDES', 'plot_grid', 'plot_growth', 'plot_swap']

#: Disturbance sides, in column order.
SIDES = ('link', 'motor')


def _pyplot():
    """Return ``matplotlib.pyplot`` on the Agg backend (no display needed)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _finish(plt, fig, axes, title, path):
    """Label the time axes, title, save ``path`` (110 dpi) and close the figure."""
    for ax in axes[-1]:
        ax.set_xlabel('time [s]')
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _style(profile):
    """Line style of the paper: binomial dotted, optimal solid."""
    return {'binomial': ':', 'optimal': '-'}.get(profile, '--')


def plot_grid(results, figure, exps, path):
    """Error plots of the runs of one figure label: rows = joints, columns = sides."""
    plt = _pyplot()
    series = results['_series']
    joints = results['joints']
    sides = sorted({str(e.get('side')) for e in exps},
                   key=lambda s: (s not in SIDES, SIDES.index(s) if s in SIDES else 0, s))
    fig, axes = plt.subplots(len(joints), len(sides), squeeze=False, sharex=True,
                             figsize=(5.5 * len(sides), 3.0 * len(joints)))
    for c, side in enumerate(sides):
        for r, name in enumerate(joints):
            ax = axes[r][c]
            for exp in exps:
                data = series[exp['name']]
                if str(exp.get('side')) != side or name not in data['error']:
                    continue
                ax.plot(data['t'], data['error'][name], _style(exp.get('filter')),
                        label=exp['name'], lw=1.2)
            steps = {ts for e in exps for ts in e.get('step_times', [])}
            for ts in steps:
                ax.axvline(ts, color='grey', lw=0.8)
            ax.set_title(f'{name}' + ('' if side == 'None' else f', {side} side'))
            ax.set_ylabel('error [rad]')
            ax.grid(True)
            ax.legend(fontsize='small')
    return _finish(plt, fig, axes, f'{figure or "runs without a figure"}: errors', path)


def plot_swap(results, exp, path):
    """Error and d_hat around the swap, one column per joint, a vertical line at the switch."""
    plt = _pyplot()
    data = results['_series'][exp['name']]
    joints = data['joints']
    fig, axes = plt.subplots(2, len(joints), squeeze=False, sharex=True,
                             figsize=(5.5 * len(joints), 6.0))
    t = data['t']
    to = (exp.get('swap') or {}).get('to')
    for c, name in enumerate(joints):
        m = exp['metrics'].get('swap', {}).get(name, {})
        ts = m.get('t_switch', (exp.get('swap') or {}).get('at') or 0.0)
        half = 10.0
        sel = (t >= ts - half) & (t <= ts + half)
        for r, (key, label) in enumerate((('error', 'error [rad]'),
                                          ('d_hat', 'd_hat [N m]'))):
            ax = axes[r][c]
            ax.plot(t[sel], data[key][name][sel], lw=1.2, label=key)
            if key == 'd_hat':
                ax.plot(t[sel], data['tau'][name][sel], lw=0.8, alpha=0.6, label='tau')
            ax.axvline(ts, color='red', lw=0.9, label=f'swap to {to} at {ts:.3f} s')
            ax.set_ylabel(label)
            ax.set_title(f'{name}: {key}')
            ax.grid(True)
            ax.legend(fontsize='small')
    return _finish(plt, fig, axes, f'Profile swap ({exp["name"]})', path)


def plot_growth(results, exps, path):
    """Error traces of the growth runs side by side: columns = runs, rows = joints.

    One y scale per joint row, so a growing and a decaying run read against each other; the
    first and last windows of the envelope (metric ``growth``) are shaded.
    """
    plt = _pyplot()
    series = results['_series']
    joints = results['joints']
    fig, axes = plt.subplots(len(joints), len(exps), squeeze=False, sharex=True, sharey='row',
                             figsize=(5.5 * len(exps), 3.0 * len(joints)))
    for c, exp in enumerate(exps):
        data = series[exp['name']]
        for r, name in enumerate(joints):
            ax = axes[r][c]
            m = exp['metrics'].get('growth', {}).get(name)
            if name in data['error']:
                ax.plot(data['t'], data['error'][name], lw=0.8)
            if m:
                ax.axvspan(m['t_start'], m['t_start'] + m['window'], color='grey', alpha=0.15)
                ax.axvspan(m['t_end'] - m['window'], m['t_end'], color='grey', alpha=0.15)
                verdict = 'grows' if m['grows'] else 'decays'
                ax.set_title(f'{exp["name"]}, {name}: {verdict}, rate {m["rate"]:+.3g} 1/s, '
                             f'late/early {m["ratio"]:.3g}', fontsize='small')
            ax.set_ylabel('error [rad]')
            ax.grid(True)
    return _finish(plt, fig, axes, 'Slow mode: link-angle error after the kick', path)
