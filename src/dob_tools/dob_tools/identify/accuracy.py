# dob_tools/identify/accuracy.py - the accuracy table on the simulated paper arm
"""Run the identification experiments on the simulated paper arm and print what was found.

``python -m dob_tools.identify.accuracy [--quick] [--out DIR]``: per condition (q2 over its
range, payload 0 / 10 / 20 kg) one run per joint with realistic sensing; prints the accuracy
table (truth vs identified, per joint and condition), the difference of the truth to eq. (20),
the fitted W_U's over-bound, the designer's verdict on the identified spec and the data
certificate of the filters the designer writes (or of the paper's, when it refuses), and the
wall times. Writes the spec to ``DIR/identified_design.yaml``.
"""

import os
import sys
import time

from dob_common import paper
from dob_common.spinning import ArgumentParser
from flexible_arm_sim.params import load_arm_params
import numpy as np
import yaml

from dob_tools.identify import pipeline as PL
from dob_tools.identify.plants import ArmPlant
from dob_tools.identify.truth import (closed_loop_truth, eq20_difference, locked_resonance,
                                      truth_scalars)

__all__ = ['main', 'PAPER_BINOMIAL', 'PAPER_OPTIMAL', 'REALISTIC_SENSING', 'conditions']

#: Binomial profile of config/paper_dob.yaml (the controller holding the arm in the runs:
#: the paper's optimal filters (25)/(26) let the 20 kg, q2 = 0 arm oscillate, see README):
#: the (n, k, q) binomial filters of the optimal filters' bandwidth, per joint.
PAPER_BINOMIAL = [paper.binomial_filter(**paper.STRUCTURE, wc=paper.BINOMIAL_CUTOFF[j])
                  for j in paper.JOINTS]
#: The paper's optimal filters, eqs. (25), (26).
PAPER_OPTIMAL = [tuple(list(c) for c in paper.Q_OPT[j]) for j in paper.JOINTS]
REALISTIC_SENSING = {'link_resolution': 2 * np.pi / 2 ** 19,
                     'motor_resolution': 2 * np.pi / 2 ** 14 / 100.0,
                     'velocity_noise_std': 2e-3, 'delay_samples': 1, 'seed': 1}
#: The controller of the runs: Table B-I gains, Table C-I nominal inertias, B_n = B + B_M.
CONTROLLER = {'kp': [paper.TABLE_B1[j]['kp'] for j in paper.JOINTS],
              'kd': [paper.TABLE_B1[j]['kd'] for j in paper.JOINTS],
              'j_n': [paper.TABLE_C1[j]['J_n'] for j in paper.JOINTS],
              'b_n': [paper.NOMINAL_DAMPING[j] for j in paper.JOINTS],
              'filters': PAPER_BINOMIAL, 'dob_enabled': True}


def conditions(quick=False):
    """Return the conditions of the runs: q1 = 0, q2 over its range, the payloads."""
    q2s = (0.0, np.pi) if quick else (0.0, np.pi / 2, np.pi)
    pays = (0.0, 20.0) if quick else (0.0, 10.0, 20.0)
    return [{'posture': [0.0, float(q2)], 'payload': float(m)} for m in pays for q2 in q2s]


def main(argv=None):
    """Entry point; returns the exit status."""
    ap = ArgumentParser(prog='python -m dob_tools.identify.accuracy')
    ap.add_argument('--quick', action='store_true', help='4 conditions instead of 9')
    ap.add_argument('--out', default='identify_out', help='output folder')
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    arm = load_arm_params()
    dt = 1e-3
    conds = conditions(args.quick)
    t0 = time.perf_counter()
    exps = PL.simulate_experiments(lambda m: ArmPlant(arm, payload=m), conds, CONTROLLER,
                                   sensing=REALISTIC_SENSING,
                                   progress=lambda s: print(s, file=sys.stderr))
    t_sim = time.perf_counter() - t0
    t0 = time.perf_counter()
    idents = PL.identify_conditions([runs for _, runs in exps], dt)
    design = PL.build_design(idents, CONTROLLER, dt, source='identified on the simulated '
                             'paper arm (dob_tools.identify.accuracy)')
    t_id = time.perf_counter() - t0
    print('| joint | payload [kg] | q2 [rad] | J_M+J_ii true / id [kg m^2] | err | '
          'B+B_M true / id | err | k_g true / id [N m/rad] | shaft mode (locked) true / id '
          '[rad/s] | err | FRF max dB err (0.5..0.7 w_res) | eq. (20) max rel. diff. |')
    print('|---|---|---|---|---|---|---|---|---|---|---|---|')
    for cond, ident in zip(conds, idents):
        plant = ArmPlant(arm, payload=cond['payload'])
        ts = truth_scalars(plant, cond['posture'], CONTROLLER, dt, 1)
        for i, t in enumerate(ts):
            g = ident['fit']['joints'][i]
            wl = locked_resonance(t['J_link'], t['J_M'], t['K_f'], t['k_g'])
            fr = ident['siso'][i]
            w = fr['motor_velocity'].w
            sel = (w >= 0.5 - 1e-6) & (w <= 0.7 * t['w_res'])
            tr = closed_loop_truth(plant, cond['posture'], CONTROLLER, w, dt, 1)
            err = max(float(np.max(np.abs(20 * np.log10(np.abs(fr[k].G[sel] / tr[k][i][sel])))))
                      for k in ('motor_velocity', 'link_angle'))
            d20 = eq20_difference(plant, cond['posture'], tr, i)
            print(f"| {plant.names[i]} | {cond['payload']:g} | {cond['posture'][1]:.3f} | "
                  f"{t['J_total']:.2f} / {g['J_total']:.2f} | "
                  f"{100 * (g['J_total'] / t['J_total'] - 1):+.2f} % | "
                  f"{t['B_total']:.1f} / {g['B_total']:.1f} | "
                  f"{100 * (g['B_total'] / t['B_total'] - 1):+.1f} % | "
                  f"{t['k_g']:.1f} / {g['k_g']:.1f} | {wl:.3f} / {g['w_locked']:.3f} | "
                  f"{100 * (g['w_locked'] / wl - 1):+.2f} % | {err:.3f} | "
                  f"{d20['link_angle_max_rel']:.3g} at {d20['link_angle_w']:.1f} rad/s |")
    for rec in design['joints']:
        b, bd = rec['bound'], rec['bound_dense']
        print(f"{rec['name']}: J_n = {rec['J_n']:.2f}, B_n = {rec['B_n']:.2f}; W_U num "
              f"{np.array2string(rec['W_U'][0], precision=5)} den "
              f"{np.array2string(rec['W_U'][1], precision=5)}; worst over-bound "
              f"|W_U|/|Delta| = {b['ratio']:.4f} at {b['w']:.3f} rad/s (condition "
              f"{b['condition']}, measured lines), {bd['ratio']:.4f} at {bd['w']:.3f} rad/s "
              '(fitted models between lines)')
        for note in rec['notes']:
            print(f'  note: {note}')
    spec_path = os.path.join(args.out, 'identified_design.yaml')
    with open(spec_path, 'w', encoding='utf-8') as fh:
        fh.write('# Design spec identified from data (dob_tools.identify); design_qfilter input\n')
        yaml.safe_dump(design['spec'], fh, sort_keys=False)
    from dob_tools.design.pipeline import design_spec
    from dob_tools.design.spec import load_spec
    records, reasons = design_spec(load_spec(spec_path))
    filters = {}
    for rec, r in zip(design['joints'], records):
        kp, kd = r['kp'], r['kd']
        if r['error']:
            print(f"designer: {r['joint']}: {r['error']}")
            k = len(filters)
            num, den = PAPER_OPTIMAL[k]
            label = "paper's eq. (25)/(26) filter (designer refused)"
        else:
            num, den = r['filters']['optimal']['num'], r['filters']['optimal']['den']
            label = 'data-driven optimal, certified' if \
                r['filters']['optimal']['certificate']['certified'] else 'data-driven optimal'
        filters[rec['name']] = {'num': num, 'den': den, 'kp': kp, 'kd': kd, 'label': label}
    cert = PL.certify_on_data(design, filters)
    print(f"data certificate ({cert['scope']}):")
    for name, c in cert['joints'].items():
        print(f"  {name} [{filters[name]['label']}]: max |Delta T| = {c['peak']:.4g} at "
              f"{c['w']:.3f} rad/s, condition {c['condition']} (gravity stiffness as "
              f"disturbance): {'holds' if c['holds'] else 'FAILS'}; as measured "
              f"{c['peak_keep']:.4g} at {c['w_keep']:.3f} rad/s")
    print(f'wrote {spec_path}')
    print(f'time: experiments {t_sim:.1f} s, identification + W_U + spec {t_id:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
