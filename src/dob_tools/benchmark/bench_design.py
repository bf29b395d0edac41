# benchmark/bench_design.py - wall time of the two-joint paper design (no plots)
"""Benchmark: design and certify the paper case (Yun & Su 2014, Sec. IV), target < 2 s."""

import os
import sys
import time

_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(_HERE, '..'))
sys.path.insert(0, os.path.join(_HERE, '..', '..', 'dob_controller'))

from dob_tools.design.pipeline import design_spec  # noqa: E402
from dob_tools.design.spec import load_spec  # noqa: E402

__all__ = ['main']


def main(repeats=3):
    """Print the best and mean wall time of ``design_spec`` on the paper spec."""
    spec = load_spec(os.path.join(_HERE, '..', 'config', 'design', 'paper_design.yaml'))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        records, _ = design_spec(spec)
        times.append(time.perf_counter() - t0)
    g = ', '.join(f"{r['joint']} gamma {r['gamma']['method1']:.6g}/{r['gamma']['method2']:.6g}"
                  for r in records)
    print(f'paper design ({len(records)} joints, both methods, certificates, no plots): '
          f'best {min(times):.3f} s, mean {sum(times) / len(times):.3f} s  [{g}]')
    return min(times)


if __name__ == '__main__':
    main()
