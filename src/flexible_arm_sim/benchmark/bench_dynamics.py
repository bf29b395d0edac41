# flexible_arm_sim/benchmark/bench_dynamics.py - real-time factor of the dynamics alone
"""Print the real-time factor of the RK4 arm dynamics at a 1 kHz control rate (no ROS).

Side by side in one run, interleaved (the best of ``--repeats`` rounds of each, so a load
burst on a shared machine hits both alike): the stepper before the arm interface
(``baseline_stepper.py``, commit bc95649), today's :class:`ArmStepper` on the paper arm
(its :class:`~dob_common.plant.arms.TwoLinkArm` fast kernel), the generic path
(:class:`~dob_common.plant.arms.SerialArm` of the same arm, any joint count) and the numpy
reference (``model.dynamics`` + ``rk4_step``). The last line checks that today's stepper gives
the baseline's trajectory.

Run: ``python benchmark/bench_dynamics.py [--seconds 5] [--rate 1000] [--repeats 5]`` from the
package dir.
"""

import argparse
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from baseline_stepper import BaselineArmStepper  # noqa: E402
from dob_common import paper  # noqa: E402
from dob_common.plant import model  # noqa: E402
from dob_common.plant.arms import SerialArm  # noqa: E402
from dob_common.plant.integrators import ArmStepper, DEFAULT_SUBSTEPS, rk4_step  # noqa: E402
import numpy as np  # noqa: E402

from flexible_arm_sim.params import load_arm_params  # noqa: E402


def run(stepper, seconds, dt):
    """Simulate ``seconds`` of PD-controlled motion; return (wall time per step [s], states)."""
    kp = np.array([paper.TABLE_B1[j]['kp'] for j in paper.JOINTS])     # Table B-I
    kd = np.array([paper.TABLE_B1[j]['kd'] for j in paper.JOINTS])
    q_ref = np.array([0.0, math.pi / 2])
    x = model.pack_state(q_ref)
    n = int(round(seconds / dt))
    out = [None] * n
    start = time.perf_counter()
    for k in range(n):
        tau = kp * (q_ref - x[:2]) - kd * x[6:8]
        x = stepper(x, tau, dt, np.ones(2) if k * dt >= 0.5 else None)
        out[k] = x
    return (time.perf_counter() - start) / n, out


def best_of(candidates, seconds, dt, repeats):
    """Interleave the candidates ``repeats`` times; return the best time per step of each."""
    best = {name: math.inf for name in candidates}
    for _ in range(repeats):
        for name, step in candidates.items():
            best[name] = min(best[name], run(step, seconds, dt)[0])
    return best


def main():
    """Print real-time factors, baseline vs today, for the default and neighbouring substeps."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--seconds', type=float, default=5.0, help='simulated time [s]')
    parser.add_argument('--rate', type=float, default=1000.0, help='control rate [Hz]')
    parser.add_argument('--repeats', type=int, default=5, help='interleaved rounds')
    args = parser.parse_args()
    arm = load_arm_params()
    dt = 1.0 / args.rate
    print(f'real-time factor at {args.rate:g} Hz, best of {args.repeats} interleaved rounds of '
          f'{args.seconds:g} s simulated:')
    for substeps in sorted({1, DEFAULT_SUBSTEPS, 4}):
        best = best_of({'baseline': BaselineArmStepper(arm, substeps).step,
                        'today': ArmStepper(arm, substeps).step},
                       args.seconds, dt, args.repeats)
        old, new = dt / best['baseline'], dt / best['today']
        mark = '  <- default' if substeps == DEFAULT_SUBSTEPS else ''
        print(f'  substeps={substeps}: baseline (bc95649) {old:6.1f}x '
              f'({best["baseline"] * 1e6:6.2f} us/step), today ArmStepper {new:6.1f}x '
              f'({best["today"] * 1e6:6.2f} us/step), today/baseline {new / old:5.3f}{mark}')

    short = min(args.seconds, 1.0)
    generic = ArmStepper(SerialArm(arm), DEFAULT_SUBSTEPS).step

    def reference(x, tau, dt, tau_link):
        return rk4_step(lambda z: model.dynamics(arm, z, tau, tau_link), x, dt, DEFAULT_SUBSTEPS)

    for name, step in (('generic path (SerialArm of the paper arm)', generic),
                       ('numpy reference (model.dynamics + rk4_step)', reference)):
        per_step = run(step, short, dt)[0]
        print(f'  {name}, substeps={DEFAULT_SUBSTEPS}: {dt / per_step:6.1f}x '
              f'({per_step * 1e6:7.2f} us/step)')

    old = np.array(run(BaselineArmStepper(arm).step, args.seconds, dt)[1])
    new = np.array(run(ArmStepper(arm).step, args.seconds, dt)[1])
    gen = np.array(run(generic, short, dt)[1])
    print(f'trajectory, {args.seconds:g} s closed loop: today vs baseline max |dx| = '
          f'{np.max(np.abs(new - old)):.3g} (bitwise equal: {np.array_equal(new, old)}); '
          f'generic vs baseline over {short:g} s: {np.max(np.abs(gen - old[:len(gen)])):.3g}')


if __name__ == '__main__':
    main()
