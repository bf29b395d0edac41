# dob_tools/identify/study.py - does a certified filter exist for the measured family, and why not
r"""What the measured perturbations allow, before any weight is fitted.

Two robust-stability tests on the measured responses of every condition (gravity stiffness
taken out as for ``W_U``, :func:`.fit.delta`):

**Paper's loop** (eq. (3): ``C = K_p + K_d s`` on the link angle). Condition (11),
:math:`\|W_U T_0\|_\infty < 1` with :math:`T_0 = L/(1 + L)`, must hold for a ``W_Q`` to exist
((10)-(12)), and any ``W_U`` that bounds the data has :math:`|W_U| \ge |\Delta_c|` at every
measured line and condition, so

.. math:: \|W_U T_0\|_\infty \ge \max_{c,\omega} |\Delta_c(j\omega) T_0(j\omega)|
          =: \beta_{11}.

:math:`\beta_{11} \ge 1` proves that *no* weight bounding the data - of any order, with any
margin - lets the paper's design (and the designer) certify a filter: it depends only on the
data, the nominal model and the PD gains. At the shaft mode, where :math:`|P_n C| \ll 1`,
:math:`\Delta T_0 \approx (P - P_n) C`: the measured plant's own loop gain at its resonance,
nearly independent of ``J_n`` (shown by :func:`nominal_sweep`).

**Deployed loop** (``dob_controller``: P on the link angle, D and the observer on the motor
velocity, :math:`\tau (1 - Q) = -K_p q - (K_d + Q (J_n s + B_n)) \dot q_M`). Its return
difference at the torque is
:math:`F = 1 - Q + K_p P_q + (K_d + Q (J_n s + B_n)) P_v` (``P_q``: torque -> link angle,
``P_v``: torque -> motor velocity, both measured); with the nominal model it is ``1 + L``,
and :math:`F = (1 + L)(1 + M)` with

.. math:: M = \frac{K_p P_n \Delta_q + (K_d s P_n + Q)\,\Delta_v}{1 + L}, \quad
          \Delta_q = \frac{P_q}{P_n} - 1, \quad \Delta_v = \frac{P_v}{s P_n} - 1.

If the nominal loop is stable and :math:`|M| < 1` at every frequency, ``F/(1 + L)`` cannot
encircle the origin and the measured loop is stable (the plants have the same poles on the
closed right half plane once gravity is taken out: the rigid-body pole at 0). With a rigid
shaft (:math:`\Delta_q = \Delta_v`) ``M`` is :math:`\Delta T` of (5). Evaluated on the
measured lines only, it is a data certificate of the loop as deployed, on that grid and those
conditions only.
"""

from dob_common.plant.joint import loop_tf
import numpy as np

from dob_tools.design._lti import freqresp

__all__ = ['measured_perturbations', 'paper_bound', 'deployed_certificate', 'nominal_sweep',
           'gain_scale_sweep', 'subset_bounds']


def measured_perturbations(idents, i, J_n, B_n, conditions=None):
    """Return ``(w, {c: (Delta_q, Delta_v)})`` of joint ``i`` (gravity stiffness taken out).

    ``Delta_q`` of the link angle, ``Delta_v`` of the motor velocity, against
    ``P_n = 1/(J_n s^2 + B_n s)`` (and ``s P_n``); the fitted ``k_g`` of each condition is
    removed as a torque feedback at the motor input, as for ``W_U``.
    """
    w = idents[0]['siso'][i]['link_angle'].w
    s = 1j * w
    pn = 1.0 / (J_n * s ** 2 + B_n * s)
    out = {}
    for c, d in enumerate(idents):
        if conditions is not None and c not in conditions:
            continue
        kg = d['fit']['joints'][i]['k_g']
        gq = d['siso'][i]['link_angle'].G
        gv = d['siso'][i]['motor_velocity'].G
        g0q = 1.0 / (1.0 / gq - kg)
        g0v = gv * (1.0 + kg * g0q)
        out[c] = (g0q / pn - 1.0, g0v / (s * pn) - 1.0)
    return w, out


def _worst(values, w):
    peak, where, cond = -1.0, None, None
    for c, v in values.items():
        k = int(np.argmax(v))
        if v[k] > peak:
            peak, where, cond = float(v[k]), float(w[k]), c
    return {'peak': peak, 'w': where, 'condition': cond}


def paper_bound(idents, i, J_n, B_n, kp, kd, conditions=None):
    r"""Return :math:`\beta_{11} = \max |\Delta_c T_0|`, below any bounding W_U's (11)."""
    w, d = measured_perturbations(idents, i, J_n, B_n, conditions)
    L = freqresp(*loop_tf(J_n, B_n, kp, kd), w)
    t0 = L / (1.0 + L)
    return _worst({c: np.abs(dq * t0) for c, (dq, _) in d.items()}, w)


def deployed_certificate(idents, i, J_n, B_n, kp, kd, num=None, den=None, conditions=None):
    """Return ``max |M|`` of the deployed loop on the measured lines (``num=None``: PD only).

    ``holds``: ``max |M| < 1``, i.e. the measured loop as deployed is stable on the measured
    grid and conditions (see the module docstring for the argument and its scope).
    """
    w, d = measured_perturbations(idents, i, J_n, B_n, conditions)
    s = 1j * w
    pn = 1.0 / (J_n * s ** 2 + B_n * s)
    L = freqresp(*loop_tf(J_n, B_n, kp, kd), w)
    q = np.zeros_like(s) if num is None else freqresp(np.asarray(num, float),
                                                      np.asarray(den, float), w)
    vals = {c: np.abs((kp * pn * dq + (kd * s * pn + q) * dv) / (1.0 + L))
            for c, (dq, dv) in d.items()}
    out = _worst(vals, w)
    out['holds'] = bool(out['peak'] < 1.0)
    return out


def nominal_sweep(idents, i, kp, kd, B_n, j_values):
    """Return ``[(J_n, paper_bound)]``: the bound of (11) for other nominal inertias."""
    return [(float(j), paper_bound(idents, i, float(j), B_n, kp, kd)) for j in j_values]


def gain_scale_sweep(idents, i, J_n, B_n, kp, kd, scales):
    """Return ``[(alpha, paper_bound, deployed PD-only max |M|)]`` for ``alpha (K_p, K_d)``."""
    return [(float(a), paper_bound(idents, i, J_n, B_n, a * kp, a * kd),
             deployed_certificate(idents, i, J_n, B_n, a * kp, a * kd))
            for a in scales]


def subset_bounds(idents, i, J_n, B_n, kp, kd, payloads):
    """Return ``{payload subset: paper_bound}`` over the conditions of each payload subset.

    ``payloads`` lists the payload of every condition (same order as ``idents``).
    """
    values = sorted(set(payloads))
    subsets = [(p,) for p in values] + [tuple(values[a:b]) for a in range(len(values))
                                        for b in range(a + 2, len(values) + 1)]
    out = {}
    for sub in subsets:
        conds = [c for c, p in enumerate(payloads) if p in sub]
        out[sub] = paper_bound(idents, i, J_n, B_n, kp, kd, conds)
    return out


def design_certified(design):
    """Run the designer on ``design['spec']``; return ``(records, certified per joint)``.

    Certified: the designer's ``optimal`` and ``binomial`` filters pass every certifying
    condition and the model check (4) (:func:`dob_tools.design.pipeline.design_spec`).
    """
    from dob_tools.design.pipeline import design_spec
    from dob_tools.design.spec import validate_spec
    records, reasons = design_spec(validate_spec(design['spec'], 'identified spec'))
    ok = {}
    for r in records:
        ok[r['joint']] = (not r['error']) and all(
            r['filters'][k]['certificate']['certified']
            and r['filters'][k]['certificate']['model_valid'] for k in ('optimal', 'binomial'))
    return records, ok, reasons


def find_certifying_scale(idents, controller, dt, scales, build, margin=0.1):
    """Return the largest PD gain scale of ``scales`` at which the designer certifies.

    Parameters
    ----------
    idents : list of dict
        :func:`.pipeline.identify_condition` of every condition.
    controller : dict
        The controller of the runs (``kp, kd`` per joint: the gains scaled).
    dt : float
        Control period [s].
    scales : sequence of float
        Candidate scales, tried from the largest; a scale is skipped without designing when
        the data bound (11) of a joint is above ``1/(1 + margin)`` (no fitted W_U can pass).
    build : callable
        ``build(idents, controller) -> design`` (:func:`.pipeline.build_design` with the
        run's options).
    margin : float
        The W_U margin.

    Returns
    -------
    dict or None
        ``scale``, ``controller`` (scaled), ``design``, ``records`` (designer), ``tried``
        (every scale with its verdict); ``None`` when no scale certifies.

    """
    tried = []
    n = len(controller['kp'])
    for a in sorted(scales, reverse=True):
        ctrl = dict(controller, kp=[a * float(v) for v in controller['kp']],
                    kd=[a * float(v) for v in controller['kd']])
        fits = [[d['fit']['joints'][i] for d in idents] for i in range(n)]
        from dob_tools.identify.fit import choose_nominal
        bounds = []
        for i in range(n):
            J_n, B_n = choose_nominal([f['J_total'] for f in fits[i]],
                                      [f['B_total'] for f in fits[i]])
            bounds.append(paper_bound(idents, i, J_n, B_n, ctrl['kp'][i], ctrl['kd'][i])['peak'])
        if max(bounds) * (1.0 + margin) >= 1.0:
            tried.append({'scale': a, 'bounds': bounds, 'verdict': 'data bound of (11) >= 1'})
            continue
        design = build(idents, ctrl)
        records, ok, reasons = design_certified(design)
        tried.append({'scale': a, 'bounds': bounds,
                      'verdict': 'certified' if all(ok.values()) else '; '.join(reasons)})
        if all(ok.values()):
            return {'scale': a, 'controller': ctrl, 'design': design, 'records': records,
                    'tried': tried}
    return {'scale': None, 'tried': tried}
