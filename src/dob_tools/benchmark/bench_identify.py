#!/usr/bin/env python3
# bench_identify.py - time from identification bags to the design spec
"""Benchmark of ``identify_joints`` on the paper arm's identification runs.

Simulates the runs once in the lockstep harness (``dob_tools.identify``; q2 in {0, pi/2, pi},
payload 0 / 10 / 20 kg, each joint excited in turn, realistic sensing) and writes them as
MCAP bags of ``~/controller_state`` with their sidecars into ``--bags`` (reused when
present), then times the command's work from bags to spec: reading the sidecars and the bags,
the FRFs, the fits, W_U, E, W_Q, writing the spec. The time is printed last (target: under
10 s on the 2-core machine), with the CPU time of the process and the load average beside it:
on the shared machine the wall time follows the load.

Usage: ``python src/dob_tools/benchmark/bench_identify.py [--quick] [--bags DIR]``
(``--quick``: 4 conditions instead of 9).
"""

import argparse
import os
import sys
import tempfile
import time

import dob_tools.identify  # noqa: F401  (before numpy: one BLAS thread, see its docstring)
from dob_tools.identify import pipeline as PL
from dob_tools.identify.accuracy import conditions, CONTROLLER, REALISTIC_SENSING
from dob_tools.identify.bags import write_recording
from dob_tools.identify.cli import run
from dob_tools.identify.plants import ArmPlant
from dob_tools.identify.runs import write_sidecar


def _live_parameters(cond, excited):
    """Return the controller's parameters of a run as its sidecar holds them."""
    names = ['joint1', 'joint2']
    p = {'joints': names}
    for i, j in enumerate(names):
        p.update({f'{j}.kp': CONTROLLER['kp'][i], f'{j}.kd': CONTROLLER['kd'][i],
                  f'{j}.nominal_inertia': CONTROLLER['j_n'][i],
                  f'{j}.nominal_damping': CONTROLLER['b_n'][i],
                  f'{j}.q_num': list(CONTROLLER['filters'][i][0]),
                  f'{j}.q_den': list(CONTROLLER['filters'][i][1]),
                  f'{j}.reference.offset': float(cond['posture'][i])})
    p.update({f'{excited}.excitation.type': 'multisine',
              f'{excited}.excitation.period': PL.DEFAULT_EXCITATION['period']})
    return p


def main():
    """Run the benchmark; print the bags-to-spec time last."""
    ap = argparse.ArgumentParser()
    ap.add_argument('--quick', action='store_true')
    ap.add_argument('--bags', default=None, help='bag cache folder (default a temp folder)')
    args = ap.parse_args()
    folder = args.bags or tempfile.mkdtemp(prefix='bench_identify_')
    os.makedirs(folder, exist_ok=True)
    conds = conditions(args.quick)
    names = ['joint1', 'joint2']
    bags = [os.path.join(folder, f'c{ci}_{n}') for ci in range(len(conds)) for n in names]
    if not all(os.path.isdir(b) and os.path.isfile(b + '.json') for b in bags):
        from flexible_arm_sim.params import load_arm_params
        arm = load_arm_params()
        t0 = time.perf_counter()
        exps = PL.simulate_experiments(lambda m: ArmPlant(arm, payload=m), conds, CONTROLLER,
                                       sensing=REALISTIC_SENSING,
                                       progress=lambda s: print(s, file=sys.stderr))
        for ci, (cond, runs) in enumerate(exps):
            for n, rec in zip(names, runs):
                bag = write_recording(rec, os.path.join(folder, f'c{ci}_{n}'))
                write_sidecar(bag, _live_parameters(cond, n), {'payload': cond['payload']})
        print(f'simulated and wrote {len(bags)} bags in {time.perf_counter() - t0:.1f} s '
              f'({folder})', file=sys.stderr)
    cpu0 = time.process_time()
    _, paths, seconds = run(bags, os.path.join(folder, 'out'), quiet=True, study=False)
    print(f'conditions: {len(conds)}, bags: {len(bags)}, spec: {paths["spec"]}')
    cpu = time.process_time() - cpu0
    load = os.getloadavg()[0] if hasattr(os, 'getloadavg') else float('nan')
    print(f'time from bags to spec: {seconds:.2f} s wall, {cpu:.2f} s CPU of this process, '
          f'load average {load:.1f} on {os.cpu_count()} cores (target < 10 s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
