# dob_tools/identify/pipeline.py - record -> identify -> spec -> design -> certify on data
r"""The data-driven design chain on recordings, any number of joints (no rclpy).

1. :func:`simulate_experiments`: per condition (posture, payload) one run per joint, the joint
   excited by an odd-harmonic multisine added to its motor torque while PD + DOB hold the arm
   (the harness of :mod:`.harness`; on a robot: the bags of the same runs).
2. :func:`identify_condition`: per condition the open-loop matrices (:func:`.frf.
   estimate_mimo_frf`) and the linearised eq. (19) fitted to them (:func:`.fit.fit_arm_model`),
   and per joint the response with the other joints in their loops (:func:`.frf.
   estimate_joint_frfs`) - the plant the joint's decentralised DOB faces.
3. :func:`build_design`: nominal ``J_n, B_n`` from the fitted low-frequency inertias and
   dampings, the measured :math:`\Delta` of every condition, its envelope (measured lines and,
   between them, the fitted models in the loops), a fitted ``W_U`` with its worst over-bound,
   E(w) of (10) and a ``W_Q`` suggestion, and the design spec in the designer's format.
4. :func:`certify_on_data`: :math:`|\Delta_{meas} T| < 1` with :math:`T = (L + Q)/(1 + L)` of
   eq. (3) at every measured line of every condition - valid on that grid and those
   conditions only.
"""

from dob_common.plant.joint import loop_tf
import numpy as np

from dob_tools.design._lti import freqresp
from dob_tools.identify import fit as F
from dob_tools.identify import model_fit
from dob_tools.identify.frf import estimate_joint_frfs, estimate_mimo_frf
from dob_tools.identify.harness import controller_params, run_closed_loop
from dob_tools.identify.truth import closed_loop_truth

__all__ = ['FittedPlant', 'simulate_experiments', 'identify_condition', 'identify_conditions',
           'build_design',
           'certify_on_data', 'DEFAULT_EXCITATION']

#: Multisine of the experiments: period a whole number of ms, odd harmonics of 0.5 rad/s.
DEFAULT_EXCITATION = {'type': 'multisine', 'amplitude': 100.0, 'band_lo': 0.5,
                      'band_hi': 150.0, 'period': 12.566, 'phases': 'schroeder', 'seed': 0,
                      'harmonics': 'odd', 'start_time': 0.0, 'duration': 1.0e5}


class FittedPlant:
    """The fitted linear model of :func:`.fit.fit_arm_model` behind the plant interface."""

    def __init__(self, p, names):
        J, Kg = np.asarray(p['J']), np.asarray(p['K_g'])
        n = J.shape[0]
        K = np.diag(p['K_f'])
        Ji = np.linalg.inv(J)
        Z, eye = np.zeros((n, n)), np.eye(n)
        jm = np.diag(1.0 / np.asarray(p['J_M']))
        self.A = np.block([[Z, eye, Z, Z],
                           [-Ji @ (K + Kg), -Ji @ np.diag(p['B']), Ji @ K, Z],
                           [Z, Z, Z, eye],
                           [jm @ K, Z, -jm @ K, -jm @ np.diag(p['B_M'])]])
        self.B = np.vstack([Z, Z, Z, jm])
        self.n_joints = n
        self.names = tuple(names)

    def equilibrium(self, q0):
        """Return zero torque and state (the model is about the equilibrium)."""
        return np.zeros(self.n_joints), np.zeros(4 * self.n_joints)

    def dynamics(self, x, tau):
        """Return ``A x + B tau``."""
        return self.A @ x + self.B @ np.asarray(tau, dtype=float)


def simulate_experiments(plant_factory, conditions, controller, excitation=None, periods=4,
                         sensing=None, progress=None):
    """Run every identification experiment in the harness.

    Parameters
    ----------
    plant_factory : callable
        ``plant_factory(payload) -> plant`` (:mod:`.plants`).
    conditions : list of dict
        ``{'posture': [...], 'payload': float}``.
    controller : dict
        ``kp, kd, j_n, b_n`` (per joint) and ``filters`` (``(num, den)`` per joint): the
        controller holding the arm during the runs.
    excitation : dict, optional
        ``<joint>.excitation.*`` values (default :data:`DEFAULT_EXCITATION`).
    periods : int
        Multisine periods per run (the first is cut as transient).
    sensing : dict, optional
        Sensor model (``seed`` is offset per run).
    progress : callable, optional
        Called with a line per run.

    Returns
    -------
    list of (dict, list of Recording)
        The condition and its runs, run ``j`` exciting joint ``j``.

    """
    exc = dict(DEFAULT_EXCITATION, **(excitation or {}))
    out = []
    for ci, cond in enumerate(conditions):
        plant = plant_factory(cond['payload'])
        runs = []
        for j, name in enumerate(plant.names):
            e = {name: exc}
            params = controller_params(plant.names, cond['posture'], controller['kp'],
                                       controller['kd'], controller['j_n'], controller['b_n'],
                                       controller['filters'], excitation=e)
            sens = None if not sensing else dict(sensing, seed=int(sensing.get('seed', 0))
                                                 + 100 * ci + j)
            if progress:
                progress(f'[identify] run: condition {ci + 1}/{len(conditions)} '
                         f'{cond}, excite {name}')
            runs.append(run_closed_loop(plant, params, cond['posture'],
                                        periods * exc['period'], sensing=sens,
                                        meta={'excitation': e, 'payload': cond['payload']}))
        out.append((cond, runs))
    return out


def identify_condition(runs, dt):
    """Return the identification of one condition from its runs (one per joint).

    ``{'mimo': MimoFRF, 'fit': fit_arm_model(...), 'siso': [estimate_joint_frfs(...)]}``.
    """
    mimo = estimate_mimo_frf(runs)
    return {'mimo': mimo, 'fit': model_fit.fit_arm_model(mimo, dt),
            'siso': [estimate_joint_frfs(rec, j) for j, rec in enumerate(runs)]}


def identify_conditions(groups, dt, refit_ratio=30.0):
    """Return :func:`identify_condition` of every condition, poor fits refitted from others.

    A condition whose arm fit ends with a cost above ``refit_ratio`` times the median cost of
    all conditions is fitted again with the other conditions' results as further start points
    (the three best: the motor, shaft and friction parameters do not depend on posture or
    payload) and a wider bound on the unknowns; the better of the two is kept and the refit
    is noted in ``fit['refit']``. On the simulated paper arm the 10 kg, q2 = 0 condition
    ended in a local minimum without this (cost 122 against 0.01 - 1.8 for the others;
    J_M + J_11 = 1378 for a true 290 kg m^2: its single-joint start had lost the link inertia
    of joint 2).
    """
    idents = [identify_condition(g, dt) for g in groups]
    costs = np.array([d['fit']['cost'] for d in idents])
    med = float(np.median(costs))
    for c, d in enumerate(idents):
        if len(idents) > 1 and d['fit']['cost'] > refit_ratio * max(med, 1e-12):
            others = sorted((e['fit'] for k, e in enumerate(idents) if k != c),
                            key=lambda f: f['cost'])[:3]
            new = model_fit.fit_arm_model(d['mimo'], dt, starts=others, log_bound=18.0,
                                          own_starts=False)
            new['refit'] = {'cost_before': d['fit']['cost'], 'median_cost': med}
            if new['cost'] < d['fit']['cost']:
                d['fit'] = new
    return idents


def _model_in_loops(ident, controller, w, dt, names):
    """Return the fitted model's response with the other joints in their loops, dense ``w``."""
    p = ident['fit']
    delay = int(round(max(p['delay'] / dt - 0.5, 0.0)))   # ZOH adds half a sample
    return closed_loop_truth(FittedPlant(p, names), np.zeros(len(names)), controller, w, dt,
                             delay)


def build_design(idents, controller, dt, wu_order=4, wu_margin=0.1, structure=(3, 1, 2),
                 gravity='remove', dense_points=1500, source=''):
    """Nominal model, Delta over all conditions, W_U, E, W_Q and the spec, per joint.

    Parameters
    ----------
    idents : list of dict
        :func:`identify_condition` of every condition.
    controller : dict
        The controller to design for: ``kp, kd`` per joint (and ``filters``, ``j_n``, ``b_n``
        of the experiments, for the fitted models in their loops).
    dt : float
        Control period [s].
    wu_order, wu_margin : int, float
        Order and margin of the fitted ``W_U``.
    structure : tuple
        ``(n, k, q)`` of the filters to design.
    gravity : {'remove', 'keep'}
        ``remove``: Delta of the response with the fitted gravity stiffness taken out (the
        DOB rejects gravity as a disturbance, see :mod:`.fit`); ``keep``: as measured.
    dense_points : int
        Points of the dense grid of the fitted models between the measured lines.
    source : str
        Provenance written into the spec.

    Returns
    -------
    dict
        ``spec`` (designer format) and per joint ``joints[i]``: ``J_n, B_n``, ``w`` (measured
        lines), ``delta`` (per condition, complex), ``delta_keep`` (gravity kept),
        ``w_dense``, ``delta_dense`` (fitted models), ``W_U``, ``bound`` (worst over-bound on
        the measured lines), ``E``, ``W_Q``, ``eq11_ok`` and notes.

    """
    names = idents[0]['mimo'].names
    n = len(names)
    out = {'joints': []}
    spec_joints = []
    for i in range(n):
        fits = [d['fit']['joints'][i] for d in idents]
        J_n, B_n = F.choose_nominal([f['J_total'] for f in fits], [f['B_total'] for f in fits])
        w = idents[0]['siso'][i]['link_angle'].w
        # dense grid of the fitted models, refined around every mode of every condition so
        # that no lightly damped peak falls between points
        modes = np.concatenate([np.abs(np.linalg.eigvals(
            FittedPlant(d['fit'], names).A).imag) for d in idents])
        modes = modes[(modes > w[0]) & (modes < w[-1])]
        w_dense = np.unique(np.r_[np.geomspace(w[0], w[-1], dense_points),
                                  np.outer(modes, 1.0 + np.linspace(-0.04, 0.04, 41)).ravel()])
        w_dense = w_dense[(w_dense >= w[0]) & (w_dense <= w[-1])]
        deltas, deltas_keep, dense = {}, {}, {}
        for c, d in enumerate(idents):
            g = d['siso'][i]['link_angle'].G
            kg = d['fit']['joints'][i]['k_g']
            deltas_keep[c] = F.delta(g, w, J_n, B_n)
            deltas[c] = F.delta(g, w, J_n, B_n, k_g=kg) if gravity == 'remove' else \
                deltas_keep[c]
            gm = _model_in_loops(d, controller, w_dense, dt, names)['link_angle'][i]
            dense[c] = F.delta(gm, w_dense, J_n, B_n, k_g=kg if gravity == 'remove' else None)
        measured = np.max([np.abs(v) for v in deltas.values()], axis=0)
        # below the lowest line there are no data: hold the envelope there (stated in the
        # notes) instead of letting the fit extrapolate a weight that explodes at DC
        w_low = np.geomspace(1e-2, w[0], 25)[:-1]
        env_w = np.r_[w_low, w, w_dense]
        # between lines: the fitted models (peaks) and the larger of the two neighbouring
        # measured lines (where Delta varies slowly and the models' small errors matter)
        right = np.clip(np.searchsorted(w, w_dense), 0, w.size - 1)
        left = np.clip(right - 1, 0, w.size - 1)
        between = np.maximum(measured[left], measured[right])
        env = np.r_[np.full(w_low.size, measured[0]), measured,
                    np.maximum(np.max([np.abs(v) for v in dense.values()], axis=0), between)]
        order = np.argsort(env_w)
        wu = F.fit_wu(env_w[order], env[order], order=wu_order, margin=wu_margin)
        bound = F.bound_report(wu, w, deltas)
        bound_dense = F.bound_report(wu, w_dense, dense)
        kp, kd = float(controller['kp'][i]), float(controller['kd'][i])
        rec = {'name': names[i], 'J_n': J_n, 'B_n': B_n, 'w': w, 'delta': deltas,
               'delta_keep': deltas_keep, 'w_dense': w_dense, 'delta_dense': dense,
               'W_U': wu, 'bound': bound, 'bound_dense': bound_dense, 'fits': fits,
               'notes': [f'W_U below the lowest measured line ({w[0]:.3g} rad/s) is fitted to '
                         'the envelope held at its value there (no data below)']}
        grid = np.geomspace(1e-2, 1e3, 3000)
        try:
            e_vals, wq, ratio = F.suggest_joint_wq(grid, wu, J_n, B_n, kp, kd)
            rec.update(E=e_vals, W_Q=wq, eq12_ratio=ratio, eq11_ok=True)
        except ValueError as exc:
            loop = loop_tf(J_n, B_n, kp, kd)
            from dob_tools.design.weights import e_function
            e_vals = e_function(grid, wu, loop)
            k = int(np.argmin(e_vals))
            rec.update(E=e_vals, W_Q=(np.array([1.0, 3.0]), np.array([8.2])), eq11_ok=False)
            rec['notes'].append(f'{exc}: min E = {e_vals[k]:.4g} at {grid[k]:.4g} rad/s; the '
                                "paper's W_Q (23) is written as a placeholder and the designer "
                                'will refuse the joint')
        rec['E_grid'] = grid
        out['joints'].append(rec)
        spec_joints.append({'name': names[i], 'J_n': J_n, 'B_n': B_n, 'kp': kp, 'kd': kd,
                            'fits': [{'J': f['J_link'], 'K_f': f['K_f'], 'B': f['B'],
                                      'B_M': f['B_M'], 'J_M': f['J_M']} for f in fits],
                            'W_U': wu, 'W_Q': rec['W_Q'], 'structure': structure})
    out['spec'] = F.spec_from_identification(spec_joints, source=source)
    return out


def certify_on_data(design, filters):
    r"""Return :math:`\max |\Delta_{meas} T|` per joint over every measured line and condition.

    Parameters
    ----------
    design : dict
        :func:`build_design` (uses its ``delta`` and ``delta_keep``, ``J_n, B_n``).
    filters : dict
        ``{joint: {'num', 'den', 'kp', 'kd'}}``: the designed filter and the gains.

    Returns
    -------
    dict
        Per joint: ``peak`` and ``w``, ``condition`` of the worst line (gravity stiffness
        taken out as for W_U), ``peak_keep`` (as measured), ``holds``; and ``scope``: the
        statement that this holds on the measured grid and conditions only.

    """
    out = {'scope': 'holds on the measured frequency lines and the identified conditions '
                    'only (no statement between lines or for other postures/payloads)',
           'joints': {}}
    for rec in design['joints']:
        f = filters[rec['name']]
        w = rec['w']
        loop = loop_tf(rec['J_n'], rec['B_n'], f['kp'], f['kd'])
        L = freqresp(loop[0], loop[1], w)
        Q = freqresp(np.asarray(f['num']), np.asarray(f['den']), w)
        T = (L + Q) / (1.0 + L)
        res = {}
        for key, deltas in (('', rec['delta']), ('_keep', rec['delta_keep'])):
            worst = (-1.0, None, None)
            for c, d in deltas.items():
                v = np.abs(d * T)
                k = int(np.argmax(v))
                if v[k] > worst[0]:
                    worst = (float(v[k]), float(w[k]), c)
            res['peak' + key], res['w' + key], res['condition' + key] = worst
        res['holds'] = bool(res['peak'] < 1.0)
        res['holds_keep'] = bool(res['peak_keep'] < 1.0)
        out['joints'][rec['name']] = res
    return out
