# dob_tools/certify/plots.py - the certificate's figure (Agg backend)
"""One PNG: ``alpha`` of every condition, and the MIMO Nyquist curve of the worst one."""

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ['condition_label', 'plot_certificate']


def condition_label(row):
    """Return e.g. ``'20 kg, q1=0, q2=0'`` for a condition row."""
    qs = ', '.join(f'{k}={row[k]:.3g}' for k in sorted(row) if k[:1] == 'q' and k[1:].isdigit())
    return f"{row['payload']:g} kg, {qs}"


def _compress(d):
    """Map ``d`` to radius ``log10(1 + |d|)`` at its own angle (keeps the origin and the sense)."""
    return np.log10(1.0 + np.abs(d)) * np.exp(1j * np.angle(d))


def plot_certificate(result, worst, w, det, path, title=''):
    """Write the figure of a certificate ``result`` to ``path``.

    Parameters
    ----------
    result : dict
        ``certify`` result (``conditions``, ``min_alpha``).
    worst : int
        Index of the worst condition.
    w, det : ndarray
        Frequencies [rad/s] and ``det(I + L_i)`` of the worst condition on them.
    path : str
        PNG file.
    title : str
        Figure title.

    """
    rows = result['conditions']
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13.0, 5.2))
    fig.suptitle(title or 'certificate', fontsize=12)
    x = np.arange(len(rows))
    alpha = np.array([r['alpha'] for r in rows])
    colours = ['tab:green' if r['verdict'] == 'pass' else 'tab:red' for r in rows]
    ax1.bar(x, np.minimum(alpha, 2.0), color=colours)
    ax1.axhline(result['min_alpha'], color='k', ls='--', lw=1,
                label=f"min alpha = {result['min_alpha']:g}")
    for i, r in enumerate(rows):
        if r['unstable_poles']:
            ax1.annotate(f"{r['unstable_poles']} unst.", (i, 0.02), ha='center', fontsize=7,
                         rotation=90, color='tab:red')
    ax1.set_xticks(x)
    ax1.set_xticklabels([condition_label(r) for r in rows], rotation=90, fontsize=7)
    ax1.set_ylabel('multiloop input disk margin alpha (clipped at 2)')
    ax1.legend(fontsize=8)
    ax1.grid(True, axis='y', alpha=0.3)
    z = _compress(np.concatenate([det, np.conj(det[::-1])]))
    ax2.plot(z.real, z.imag, lw=1, color='tab:blue')
    ax2.plot([0.0], [0.0], 'r+', ms=12, label='origin (critical point)')
    ax2.set_aspect('equal', adjustable='datalim')
    ax2.set_xlabel('Re (radius log10(1 + |det|))')
    ax2.set_ylabel('Im')
    r = rows[worst]
    ax2.set_title(f'det(I + L_i(e^jwT)), worst: {condition_label(r)}\n'
                  f"{'unknown' if r['unstable_poles'] is None else r['unstable_poles']} "
                  f"unstable poles, alpha = {r['alpha']:.3g}",
                  fontsize=9)
    ax2.legend(fontsize=8)
    ax2.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
