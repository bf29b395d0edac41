"""Per-cycle compute time of ControlLaw.update for 2 and 7 joints (median, p99).

Run: ``python benchmark/bench_core.py [n_ticks]`` from the package directory.
"""

# bench_core.py - timing of the ROS-free PD + DOB core at the 1 kHz control rate.

import sys
import time

from dob_common import paper
from dob_common.control_law import ControlLaw
from dob_common.dob import DobBank
from dob_common.qfilter import QFilter
from dob_common.signals.reference import Reference
import numpy as np


def bench(n_joints, n_ticks=20000, dt=1e-3):
    """Return per-tick times [s] of ``ControlLaw.update`` for ``n_joints`` paper joints."""
    first = paper.JOINTS[0]
    opt = [QFilter(*paper.Q_OPT[j]) for j in paper.JOINTS]
    filters = [opt[i % 2] for i in range(n_joints)]
    j_n = [paper.TABLE_C1[paper.JOINTS[i % 2]]['J_n'] for i in range(n_joints)]
    law = ControlLaw([paper.TABLE_B1[first]['kp']] * n_joints,
                     [paper.TABLE_B1[first]['kd']] * n_joints,
                     DobBank(filters, j_n, paper.NOMINAL_DAMPING[first], dt, 2000.0),
                     Reference.sine(n_joints), 3000.0)
    rng = np.random.default_rng(0)
    meas = 0.01 * rng.normal(size=(n_ticks, 4, n_joints))
    times = np.empty(n_ticks)
    clock = time.perf_counter
    for k in range(n_ticks):
        m = meas[k]
        t0 = clock()
        law.update(k * dt, m[0], m[1], m[2], m[3])
        times[k] = clock() - t0
    return times[1000:]   # drop warm-up


def main():
    """Print median and p99 per-cycle time for 2 and 7 joints."""
    n_ticks = int(sys.argv[1]) if len(sys.argv) > 1 else 20000
    print(f'ControlLaw.update, {n_ticks} ticks, python {sys.version.split()[0]}, '
          f'numpy {np.__version__}')
    for n in (2, 7):
        t = bench(n, n_ticks) * 1e6
        print(f'{n} joints: median {np.median(t):6.1f} us   p99 {np.percentile(t, 99):6.1f} us'
              f'   max {t.max():7.1f} us   (budget at 1 kHz: 1000 us)')


if __name__ == '__main__':
    main()
