# flexible_arm_sim/benchmark/bench_dynamics.py - real-time factor of the dynamics alone
"""Print the real-time factor of the RK4 arm dynamics at a 1 kHz control rate (no ROS).

Run: ``python benchmark/bench_dynamics.py [--seconds 10] [--rate 1000]`` from the package dir.
"""

import argparse
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np  # noqa: E402

from flexible_arm_sim import model  # noqa: E402, I100
from flexible_arm_sim.integrators import ArmStepper, DEFAULT_SUBSTEPS, rk4_step  # noqa: E402
from flexible_arm_sim.params import load_arm_params  # noqa: E402


def run(stepper, seconds, dt):
    """Simulate ``seconds`` of PD-controlled motion; return wall time per step [s]."""
    kp, kd = np.array([1200.0, 1800.0]), np.array([1000.0, 900.0])
    q_ref = np.array([0.0, math.pi / 2])
    x = model.pack_state(q_ref)
    n = int(round(seconds / dt))
    start = time.perf_counter()
    for k in range(n):
        tau = kp * (q_ref - x[:2]) - kd * x[6:8]
        x = stepper(x, tau, dt, np.ones(2) if k * dt >= 0.5 else None)
    return (time.perf_counter() - start) / n


def main():
    """Print real-time factors for the default and neighbouring substep counts."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--seconds', type=float, default=10.0, help='simulated time [s]')
    parser.add_argument('--rate', type=float, default=1000.0, help='control rate [Hz]')
    args = parser.parse_args()
    arm = load_arm_params()
    dt = 1.0 / args.rate
    for substeps in sorted({1, DEFAULT_SUBSTEPS, 4}):
        per_step = run(ArmStepper(arm, substeps).step, args.seconds, dt)
        mark = '  <- default' if substeps == DEFAULT_SUBSTEPS else ''
        print(f'ArmStepper substeps={substeps}: {per_step * 1e6:7.2f} us per control step, '
              f'real-time factor {dt / per_step:7.1f}x at {args.rate:g} Hz{mark}')

    def reference(x, tau, dt, tau_link):
        return rk4_step(lambda z: model.dynamics(arm, z, tau, tau_link), x, dt, DEFAULT_SUBSTEPS)

    per_step = run(reference, min(args.seconds, 2.0), dt)
    print(f'numpy reference (model.dynamics + rk4_step), substeps={DEFAULT_SUBSTEPS}: '
          f'{per_step * 1e6:7.2f} us, real-time factor {dt / per_step:7.1f}x')


if __name__ == '__main__':
    main()
