# dob_tools/design/pipeline.py - per-joint design flow: weights, two methods, certificates
"""Design flow of one spec (Yun & Su 2014, Sec. III-IV): (4) -> (11) -> (12) -> (15)-(16)."""

import sys

from dob_common.plant.joint import (delta_family, family_members, family_resonances,
                                    flexible_joint_tf, loop_tf)
import numpy as np

from dob_tools.design._lti import max_real_pole, trim
from dob_tools.design.binomial import binomial_q, max_binomial_cutoff
from dob_tools.design.certificate import (certify, CERTIFYING_CONDITIONS, condition_title,
                                          deployed_family_worst, JointContext,
                                          low_frequency_sensitivity, MODEL_CONDITIONS)
from dob_tools.design.equaliser import equaliser_applicable, equaliser_design
from dob_tools.design.hinf_design import design_optimal, DesignFailed
from dob_tools.design.weights import check_wq, e_function, fit_wu, scale_wq, suggest_wq

__all__ = ['design_joint', 'design_spec', 'DesignRefused', 'MARGIN_TOL']

MARGIN_TOL = 1e-6   # a peak within this of 1 is 'marginal' and does not certify


class DesignRefused(RuntimeError):
    """Raised in strict mode when a filter to be written is not certified."""


def _tf(d):
    return np.asarray(d['num'], dtype=float), np.asarray(d['den'], dtype=float)


def _lst(a):
    return [float(x) for x in np.asarray(a, dtype=float)]


def _apply_tol(cert):
    for key, c in cert['conditions'].items():
        if np.isfinite(c.get('peak', np.nan)):
            c['marginal'] = bool(abs(c['margin']) <= MARGIN_TOL)
            c['holds'] = bool(c['margin'] > MARGIN_TOL)
    cert['certified'] = all(cert['conditions'][k]['holds'] for k in CERTIFYING_CONDITIONS)
    return cert


def _reason(key, cert):
    """Return ``"key (title: value)"`` of a failing condition, for refusal messages."""
    c = cert['conditions'][key]
    if 'max_real_pole' in c:
        value = f"max Re = {c['max_real_pole']:+.4g} 1/s"
        if c.get('worst_member'):
            value += f" at J = {c['worst_member']['J']:.4g}"
    else:
        value = f"peak {c['peak']:.4g}"
    return f"{key} ({' '.join(condition_title(key, cert).split())}: {value})"


def _filter_entry(label, num, den, ctx, extra=None):
    cert = _apply_tol(certify(ctx, num, den))
    entry = {'label': label, 'num': _lst(trim(num)), 'den': _lst(trim(den)),
             'certificate': cert, 'wq_used': {'num': _lst(ctx.wq[0]), 'den': _lst(ctx.wq[1])}}
    if extra:
        entry.update(extra)
    return entry


def design_joint(js, grid, margin=0.02, verbose=False):
    """Design and certify the filters of one joint spec ``js`` (see :mod:`.spec`).

    Returns
    -------
    dict
        JSON-ready record: weights, ``E``/``Delta`` summaries, ``filters`` (reference,
        ``optimal_raw`` = the supremum of (15) for the given ``W_Q``, ``optimal`` = the
        certified (nearest passing) design, ``binomial``), gammas of both methods,
        low-frequency sensitivity ratios, and ``error`` when no admissible filter exists.
    """
    name = js['name']
    n, k, q = (js['structure'][x] for x in 'nkq')
    lam = js['weights']['lambda']
    members = family_members(js['plant'])
    res = family_resonances(members)
    w = np.unique(np.r_[np.geomspace(grid['lo'], grid['hi'], grid['points']),
                        res, res * (1 - 1e-3), res * (1 + 1e-3)])
    w = w[(w >= grid['lo']) & (w <= grid['hi'])]
    dmax = delta_family(members, js['J_n'], js['B_n'], w).max(axis=0)
    rec = {'joint': name, 'structure': {'n': n, 'k': k, 'q': q}, 'lambda': lam,
           'kp': js['kp'], 'kd': js['kd'], 'J_n': js['J_n'], 'B_n': js['B_n'],
           'pd_velocity': js['pd_velocity'], 'dob_velocity': js['dob_velocity'],
           'family_size': len(members), 'family_resonances': _lst(np.unique(res.round(6))),
           'filters': {}, 'notes': [], 'error': None}
    if js['weights']['W_U'] == 'derive':
        wu = fit_wu(w, dmax, margin=margin, res_freqs=res)
        rec['notes'].append('W_U fitted over the plant family (derive)')
    else:
        wu = _tf(js['weights']['W_U'])
    loop = loop_tf(js['J_n'], js['B_n'], js['kp'], js['kd'])
    e_vals = e_function(w, wu, loop)
    rec['W_U'] = {'num': _lst(wu[0]), 'den': _lst(wu[1])}
    ctx_kw = {'name': name, 'loop': loop, 'nominal': (js['J_n'], js['B_n']), 'kp': js['kp'],
              'kd': js['kd'], 'wu': wu, 'members': members, 'w': w, 'delta_max': dmax,
              'e_vals': e_vals, 'pd_velocity': js['pd_velocity'],
              'dob_velocity': js['dob_velocity']}
    plot = {'w': w, 'delta': delta_family(members, js['J_n'], js['B_n'], w), 'dmax': dmax,
            'wu': wu, 'loop': loop, 'e_vals': e_vals, 'members': members}
    rec['_plot'] = plot
    if js['weights']['W_Q'] == 'derive':
        if np.any(e_vals <= 0.0):
            wq_spec = None
        else:
            wq_spec = suggest_wq(w, e_vals, margin=margin)
            rec['notes'].append('W_Q suggested from E(w) (derive)')
    else:
        wq_spec = _tf(js['weights']['W_Q'])
    ctx_spec = JointContext(wq=wq_spec if wq_spec is not None else (np.ones(1), np.ones(1)),
                            **ctx_kw)
    for rname, rtf in js['reference_filters'].items():
        rec['filters'][rname] = _filter_entry(rname, *_tf(rtf), ctx_spec)
    probe = _apply_tol(certify(ctx_spec, *binomial_q(n, k, q, 1.0)))
    c11 = probe['conditions']['eq11']
    rec['eq11'] = c11
    if not c11['holds']:
        rec['error'] = (f'no admissible filter for {name}: condition (11) fails, the PD loop '
                        f"alone is not robust to W_U (||W_U T0||inf = {c11['peak']:.4g} at "
                        f"w = {c11['w']:.4g} rad/s, T0 stable: {c11['T0_stable']}); "
                        'E(w) <= 0 there, so no W_Q satisfies (12)')
        return rec
    rec['W_Q_spec'] = {'num': _lst(wq_spec[0]), 'den': _lst(wq_spec[1])}
    r12, w12 = check_wq(w, wq_spec, e_vals)
    rec['eq12_spec'] = {'peak': r12, 'w': w12, 'holds': bool(r12 < 1.0 - MARGIN_TOL)}
    # (a) the supremum of (15) for the spec's W_Q: reproduces (25)/(26) in the paper case
    label = f'{name} '
    try:
        m1 = design_optimal(n, k, q, wq_spec, lam=lam, verbose=verbose, label=label)
    except (DesignFailed, ValueError) as exc:
        rec['error'] = f'no filter for {name}: {exc}'
        return rec
    ok2, why2 = equaliser_applicable(n, k, q, wq_spec)
    gamma2, m2 = None, None
    if ok2:
        try:
            num2, den2, gamma2 = equaliser_design(n, k, q, wq_spec)
            m2 = {'num': _lst(num2), 'den': _lst(den2), 'gamma': gamma2}
        except ValueError as exc:
            why2 = str(exc)
    rec['gamma'] = {'method1': m1.gamma, 'method1_grid': m1.gamma_grid,
                    'method2': gamma2, 'method2_note': None if m2 else why2,
                    'rel_diff': (abs(m1.gamma - gamma2) / gamma2) if gamma2 else None}
    rec['method2_filter'] = m2
    rec['filters']['optimal_raw'] = _filter_entry(
        'optimal (supremum of (15), spec W_Q)', m1.num, m1.den, ctx_spec,
        {'gamma': m1.gamma})
    # (b) nearest passing design: W_Q gain scaled until (12) holds with margin, then the
    #     design weight W_Q/(1 - margin) so that (13) holds strictly for the certified W_Q
    wq_cert = wq_spec if r12 < 1.0 / (1.0 + margin) else scale_wq(w, wq_spec, e_vals, margin)
    if wq_cert is not wq_spec:
        rec['notes'].append(f'(12) fails/marginal with the spec W_Q (peak |W_Q^-1|/E = '
                            f'{r12:.4g} at {w12:.4g} rad/s): W_Q gain scaled by '
                            f'{wq_spec[0][0] / wq_cert[0][0]:.6g}')
    ctx_cert = JointContext(wq=wq_cert, **ctx_kw)
    optimal = rec['filters']['optimal_raw']
    if not optimal['certificate']['certified'] or wq_cert is not wq_spec:
        wq_design = (np.asarray(wq_cert[0]) / (1.0 - margin), np.asarray(wq_cert[1]))
        try:
            m1c = design_optimal(n, k, q, wq_design, lam=lam, verbose=verbose,
                                 label=label + '(certified) ')
        except (DesignFailed, ValueError) as exc:
            rec['error'] = f'no certified filter for {name}: {exc}'
            return rec
        optimal = _filter_entry('optimal (nearest certified)', m1c.num, m1c.den, ctx_cert,
                                {'gamma': m1c.gamma,
                                 'design_wq': {'num': _lst(wq_design[0]),
                                               'den': _lst(wq_design[1])}})
        rec['notes'].append(f'certified design: optimum for W_Q/(1 - {margin:g}), certified '
                            'against W_Q (strict margin on (13))')
    rec['filters']['optimal'] = optimal
    # binomial counterparts: (i) the supremum cutoff of ||W_Q Q_b|| < 1 for the spec W_Q
    # (the paper's comparison), (ii) the largest cutoff with ||W_Q Q_b|| <= 1 - margin for
    # the certified W_Q (the profile written, certified like the optimal one)
    wc_sup = max_binomial_cutoff(n, k, q, wq_spec)
    if js['binomial_cutoff'] == 'max':
        wc = max_binomial_cutoff(n, k, q, (np.asarray(wq_cert[0]) / (1.0 - margin),
                                           np.asarray(wq_cert[1])))
    else:
        wc = js['binomial_cutoff']
    rec['binomial_cutoff'] = wc
    rec['binomial_cutoff_sup_spec_wq'] = wc_sup
    rec['filters']['binomial_spec'] = _filter_entry(
        f'binomial (n={n},k={k},q={q}), wc={wc_sup:.6g} rad/s (sup for spec W_Q)',
        *binomial_q(n, k, q, wc_sup), ctx_spec, {'wc': wc_sup})
    bnum, bden = binomial_q(n, k, q, wc)
    rec['filters']['binomial'] = _filter_entry(f'binomial (n={n},k={k},q={q}), wc={wc:.6g} '
                                               'rad/s', bnum, bden, ctx_cert, {'wc': wc})
    fam_pd = max(max_real_pole(np.polyadd(flexible_joint_tf(**m)[1],
                                          np.polymul([js['kd'], js['kp']],
                                                     flexible_joint_tf(**m)[0])))
                 for m in members)
    rec['family_pd_only_max_real_pole'] = float(fam_pd)
    if fam_pd >= 0.0:
        rec['notes'].append(f"the paper's PD loop alone (D on link velocity) is unstable on the "
                            f'plant family of (20) (max Re(pole) = {fam_pd:+.4g}): W_U does '
                            'not bound Delta')
    dep_pd, dep_m = deployed_family_worst(members, None, None, js['J_n'], js['B_n'], js['kp'],
                                          js['kd'], js['pd_velocity'], js['dob_velocity'])
    rec['family_pd_only_deployed_max_real_pole'] = dep_pd
    rec['notes'].append(f"PD loop alone as deployed (D on {js['pd_velocity']} velocity) on the "
                        f"plant family: {'stable' if dep_pd < 0.0 else 'UNSTABLE'}, worst Re = "
                        f"{dep_pd:+.4g} 1/s at J = {dep_m['J']:.4g}")
    lf = {}
    for key in [kk for kk in rec['filters'] if not kk.startswith('binomial')]:
        f = rec['filters'][key]
        ref = 'binomial' if key == 'optimal' else 'binomial_spec'
        ob, gb = low_frequency_sensitivity(rec['filters'][ref]['num'],
                                           rec['filters'][ref]['den'])
        of, gf = low_frequency_sensitivity(f['num'], f['den'])
        ratio = gb / gf if of == ob else float('nan')
        lf[key] = {'order': of, 'gain': gf, 'versus': ref, 'binomial_gain': gb, 'ratio': ratio,
                   'ratio_db': float(20 * np.log10(ratio)) if np.isfinite(ratio) else None}
    rec['low_frequency_sensitivity'] = lf
    return rec


def design_spec(spec, strict=False, trust_weights=False, verbose=False):
    """Design every joint of ``spec``; in strict mode raise :class:`DesignRefused`.

    Strict mode refuses when a filter to be written (``optimal``, ``binomial``) is not
    certified (the paper conditions or the family closed loop *as deployed* fail), when a
    joint has no admissible filter, and - unless ``trust_weights`` - when the model check
    (4) fails.  The paper's link-velocity loop is informative and never refuses.  Each
    reason names the joint, the filter and every failing check (key, title, value).
    """
    records = []
    for js in spec['joints']:
        if verbose:
            print(f"[design] joint {js['name']}", file=sys.stderr)
        records.append(design_joint(js, spec['grid'], spec['margin'], verbose=verbose))
    reasons = []
    for rec in records:
        if rec['error']:
            reasons.append(rec['error'])
            continue
        for key in ('optimal', 'binomial'):
            cert = rec['filters'][key]['certificate']
            keys = CERTIFYING_CONDITIONS + (() if trust_weights else MODEL_CONDITIONS)
            bad = [_reason(c, cert) for c in keys if not cert['conditions'][c]['holds']]
            if bad:
                reasons.append(f"{rec['joint']} {key}: fails {', '.join(bad)}")
    if strict and reasons:
        raise DesignRefused('strict mode: refusing to write uncertified filters: '
                            + '; '.join(reasons))
    return records, reasons
