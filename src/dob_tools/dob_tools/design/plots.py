# dob_tools/design/plots.py - Bode-magnitude figures of the design (Agg backend)
"""Figures like Yun & Su 2014, Figs. 3-8 (one PNG per figure, one panel per joint)."""

import os

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from dob_tools.design._lti import freqresp  # noqa: E402

__all__ = ['plot_all']


def _db(x):
    return 20.0 * np.log10(np.maximum(np.abs(x), 1e-300))


def _axes(n_joints, title):
    fig, axes = plt.subplots(1, n_joints, figsize=(6.4 * n_joints, 4.8), squeeze=False)
    fig.suptitle(title, fontsize=13)
    return fig, axes[0]


def _finish(fig, axes, path):
    for ax in axes:
        ax.set_xscale('log')
        ax.set_xlabel('frequency $\\omega$ [rad/s]')
        ax.set_ylabel('magnitude [dB]')
        ax.grid(True, which='both', alpha=0.3)
        ax.legend(fontsize=8, loc='best')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _tf(f):
    return np.asarray(f['num']), np.asarray(f['den'])


def plot_all(records, out_dir):
    """Write fig3_delta.png .. fig7_sensitivity.png to ``out_dir``; return the paths."""
    recs = [r for r in records if '_plot' in r]
    n = len(recs)
    paths = []
    # Fig. 3: Delta family and |W_U|
    fig, axes = _axes(n, 'Fig. 3: model perturbation $|\\Delta(j\\omega)|$ of eq. (20) '
                         'and the bound $|W_U|$ of (4)')
    for ax, r in zip(axes, recs):
        p = r['_plot']
        w = p['w']
        for i, d in enumerate(p['delta']):
            ax.plot(w, _db(d), color='0.6', lw=0.6,
                    label='$|\\Delta|$, family' if i == 0 else None)
        ax.plot(w, _db(p['dmax']), 'k', lw=1.2, label='max $|\\Delta|$')
        ax.plot(w, _db(freqresp(*p['wu'], w)), 'r', lw=2, label='$|W_U|$')
        ax.set_title(f"{r['joint']}: {r['family_size']} plant members")
        ax.set_ylim(-60, 50)
    paths.append(_finish(fig, axes, os.path.join(out_dir, 'fig3_delta.png')))
    # Fig. 4 / 8: |T0|, |T| vs |W_U^-1|
    fig, axes = _axes(n, 'Figs. 4 and 8: $|T_0|$ (PD only) and $|T|$ of (3) with DOB '
                         'vs $|W_U^{-1}|$, conditions (11) and (5)')
    for ax, r in zip(axes, recs):
        p = r['_plot']
        w = p['w']
        lw = freqresp(*p['loop'], w)
        ax.plot(w, _db(1.0 / freqresp(*p['wu'], w)), 'k', lw=2.5, label='$|W_U^{-1}|$')
        ax.plot(w, _db(lw / (1 + lw)), color='0.5', ls='--', lw=1.5,
                label='$|T_0|$ (no DOB)')
        for key, f in r['filters'].items():
            if key == 'binomial_spec':
                continue
            qw = freqresp(*_tf(f), w)
            ax.plot(w, _db((lw + qw) / (1 + lw)), lw=1, label=f'$|T|$, {key}')
        ax.set_title(r['joint'])
        ax.set_ylim(-80, 40)
    paths.append(_finish(fig, axes, os.path.join(out_dir, 'fig4_8_robust_stability.png')))
    # Fig. 5: |W_Q^-1| vs E
    fig, axes = _axes(n, 'Fig. 5: condition (12), $|W_Q^{-1}(j\\omega)| < E(\\omega)$ of (10)')
    for ax, r in zip(axes, recs):
        p = r['_plot']
        w = p['w']
        e = p['e_vals']
        ax.plot(w, np.where(e > 0, _db(e), np.nan), 'k', lw=2, label='$E(\\omega)$')
        if 'W_Q_spec' in r:
            ax.plot(w, _db(1.0 / freqresp(*_tf(r['W_Q_spec']), w)), 'b--',
                    label='$|W_Q^{-1}|$, spec')
            wq = r['filters']['optimal']['wq_used']
            ax.plot(w, _db(1.0 / freqresp(*_tf(wq), w)), 'g', label='$|W_Q^{-1}|$, certified')
            ax.axvline(r['eq12_spec']['w'], color='0.5', ls=':', label='tightest (spec)')
        ax.set_title(r['joint'])
        ax.set_ylim(-60, 60)
    paths.append(_finish(fig, axes, os.path.join(out_dir, 'fig5_wq_vs_E.png')))
    # Fig. 6: |Q| and 1/|W_Q|
    fig, axes = _axes(n, 'Fig. 6: Q-filters $|Q|$ and the bound $|W_Q^{-1}|$ of (13)')
    for ax, r in zip(axes, recs):
        w = r['_plot']['w']
        if 'W_Q_spec' in r:
            ax.plot(w, _db(1.0 / freqresp(*_tf(r['W_Q_spec']), w)), 'k--',
                    label='$|W_Q^{-1}|$, spec')
        for key, f in r['filters'].items():
            ax.plot(w, _db(freqresp(*_tf(f), w)), lw=1.2, label=f'$|Q|$, {key}')
        ax.set_title(r['joint'])
        ax.set_ylim(-80, 20)
    paths.append(_finish(fig, axes, os.path.join(out_dir, 'fig6_q_filters.png')))
    # Fig. 7: |S_DOB|
    fig, axes = _axes(n, 'Fig. 7: DOB sensitivity $|S_{DOB}| = |1 - Q|$, binomial vs optimal')
    for ax, r in zip(axes, recs):
        w = r['_plot']['w']
        for key, f in r['filters'].items():
            ax.plot(w, _db(1.0 - freqresp(*_tf(f), w)), lw=1.2, label=f'$|S_{{DOB}}|$, {key}')
        lf = r.get('low_frequency_sensitivity', {}).get('optimal')
        if lf:
            ax.set_title(f"{r['joint']}: low-frequency ratio binomial/optimal "
                         f"{lf['ratio']:.2f} ({lf['ratio_db']:.1f} dB)")
        else:
            ax.set_title(r['joint'])
        ax.set_ylim(-120, 20)
        ax.set_xlim(w[0], 1e2)
    paths.append(_finish(fig, axes, os.path.join(out_dir, 'fig7_sensitivity.png')))
    return paths
