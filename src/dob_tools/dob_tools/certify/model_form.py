# dob_tools/certify/model_form.py - the model certificate over a workspace grid
r"""Certificate of a candidate on the model: every condition of a workspace grid.

Per condition (payload, posture): eq. (19) linearised there (:func:`.loop.plant_jacobian`),
the discrete closed loop as it runs (:func:`.loop.closed_loop`), the number of closed-loop
eigenvalues outside the unit circle and the multiloop input disk margin ``alpha``
(:func:`.disk.disk_margin`; ``0`` when the loop is unstable). A condition passes with no
unstable pole and ``alpha >= min_alpha``; the candidate is certified when every one passes.
The frequency response is evaluated on the model, so the supremum is searched between the grid
lines too: a model verdict is never ``'lines-only'``.
"""

import numpy as np

from dob_tools.certify.disk import disk_margin
from dob_tools.certify.loop import (closed_loop, input_sensitivity, plant_jacobian,
                                    return_difference_det, unstable_count)

__all__ = ['DEFAULT_MIN_ALPHA', 'frequency_grid', 'certify_condition', 'certify_model',
           'worst_index', 'nyquist_curve']

#: Default acceptance: ``alpha >= 0.15`` (gain margin [0.86, 1.16], phase margin 8.6 deg in
#: every input channel at once) and no unstable closed-loop pole.
DEFAULT_MIN_ALPHA = 0.15


def frequency_grid(dt, n_points=600, w_min=1e-2):
    """Return the log grid from ``w_min`` to just below the Nyquist frequency ``pi/dt``."""
    return np.geomspace(w_min, 0.999 * np.pi / dt, n_points)


def certify_condition(ctrl, arm, payload, q, min_alpha=DEFAULT_MIN_ALPHA, w=None):
    """Return the result of one condition (a dict, JSON keys of ``certify``).

    ``_loop`` holds the :class:`.loop.ClosedLoop` (for the plot; not written to JSON).
    """
    A, B = plant_jacobian(arm, q, payload)
    loop = closed_loop(ctrl, A, B)
    n_unstable = unstable_count(loop)
    w = frequency_grid(ctrl.dt) if w is None else w
    if n_unstable:
        alpha, w_alpha = 0.0, float('nan')
    else:
        dm = disk_margin(lambda wv: input_sensitivity(loop, wv), w)
        alpha, w_alpha = dm['alpha'], dm['frequency']
    eig = loop.eigenvalues()
    out = {'payload': float(payload), 'unstable_poles': n_unstable, 'alpha': float(alpha),
           'alpha_frequency': float(w_alpha),
           'max_abs_eigenvalue': float(np.max(np.abs(eig))),
           'verdict': 'pass' if n_unstable == 0 and alpha >= min_alpha else 'fail',
           '_loop': loop}
    for i, v in enumerate(q):
        out[f'q{i + 1}'] = float(v)
    return out


def certify_model(ctrl, arm, conditions, min_alpha=DEFAULT_MIN_ALPHA, w=None):
    """Return ``{'certified', 'form', 'conditions'}`` over ``conditions``.

    Parameters
    ----------
    ctrl : dob_tools.certify.loop.Controller
        The candidate.
    arm : dob_common.plant.model.ArmParams
        The arm (its joint count must be the candidate's).
    conditions : list of dict
        ``{'payload': kg, 'q': (rad, ...)}`` (:func:`.inputs.load_workspace`).
    min_alpha : float
        Smallest accepted disk margin.
    w : ndarray, optional
        Frequency grid [rad/s]; default :func:`frequency_grid`.

    """
    rows = [certify_condition(ctrl, arm, c['payload'], c['q'], min_alpha, w)
            for c in conditions]
    return {'certified': all(r['verdict'] == 'pass' for r in rows), 'form': 'model',
            'min_alpha': float(min_alpha), 'conditions': rows}


def worst_index(rows):
    """Return the index of the worst condition.

    Most unstable poles (an unknown count as none), then the fastest growth (largest ``|z|``)
    among unstable ones, then the smallest ``alpha``.
    """
    def key(i):
        r = rows[i]
        u = r['unstable_poles'] or 0            # None: unknown (the lines cannot decide)
        return (-u, -r.get('max_abs_eigenvalue', 0.0) if u else 0.0, r['alpha'])
    return min(range(len(rows)), key=key)


def nyquist_curve(row, w):
    """Return ``det(I + L_i)`` of a condition's loop on ``w`` (the MIMO Nyquist curve)."""
    return return_difference_det(input_sensitivity(row['_loop'], w))
