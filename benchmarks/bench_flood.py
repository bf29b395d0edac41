#!/usr/bin/env python3
"""Simulator real-time factor under a flood of invalid commands.

Side by side, in one run, for each timing mode:

- **without flood**: ``sim_node`` + ``command_echo`` (answers every state, stamped);
- **with flood**: the same pair plus a flooding process that publishes invalid
  ``effort_command`` messages (NaN, wrong size, unknown name, future stamp, 1e300, in turn) at
  10x the control rate (10 kHz for the default 1 kHz), in batches every millisecond.

Reported per run: the median real-time factor of the simulator's ``~/status`` reports, the
refused commands it counted, its command timeouts (zero-torque episodes) and the number of
"command refused" log lines (throttled: about one per second). Realtime mode shows whether the
simulator keeps real time (factor 1.0) under the flood; lockstep shows its throughput. The
flooder itself needs CPU (publishing 10 000 messages a second): on a 2-core machine part of
the slow-down is CPU contention, not the simulator's checks (its achieved rate is printed).

Run with the workspace sourced (``. scripts/env.sh``): ``python benchmarks/bench_flood.py``;
the figure is printed last. Every process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and
its own ROS_DOMAIN_ID.
"""

import argparse
import math
import os
import statistics
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..', 'test'))

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('DOB_TEST_DOMAIN_ID', str(os.getpid() % 100 + 1))

from dob_msgs.msg import SimulatorStatus  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from ros_harness import domain_id, installed_executable, next_domain, NodeProcess  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
HOLD = '[1029.0, 245.0]'


def flood(rate, seconds):
    """Child process: publish invalid commands at ``rate`` Hz for ``seconds``; print the count."""
    rclpy.init()
    node = rclpy.create_node('bench_flooder')
    pub = node.create_publisher(JointState, 'effort_command', QOS)
    nan = float('nan')
    bad = [JointState(name=['joint1', 'joint2'], effort=[nan, 0.0]),
           JointState(name=['joint1'], effort=[1.0]),
           JointState(name=['joint1', 'elbow'], effort=[1.0, 2.0]),
           JointState(name=['joint1', 'joint2'], effort=[1029.0, 245.0]),
           JointState(name=['joint1', 'joint2'], effort=[1e300, 0.0])]
    bad[3].header.stamp.sec = 10**6                          # far in the future
    deadline = time.monotonic() + 30.0
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.01)
    period = 1.0 / rate
    t0 = time.perf_counter()
    sent = 0
    end = t0 + seconds
    while True:                     # batches every 1 ms, sleeping in between (no busy wait)
        now = time.perf_counter()
        if now >= end:
            break
        due = int((now - t0) / period) + 1 - sent
        for _ in range(min(due, 100)):
            pub.publish(bad[sent % len(bad)])
            sent += 1
        time.sleep(0.001)
    print(f'flooded {sent} invalid commands in {time.perf_counter() - t0:.2f} s '
          f'({sent / (time.perf_counter() - t0):.0f} Hz)', flush=True)
    node.destroy_node()
    rclpy.shutdown()


def run(mode, rate, seconds, with_flood):
    """One run; return a dict of figures from the simulator's status and log."""
    next_domain()
    sim = NodeProcess([installed_executable('flexible_arm_sim', 'sim_node'), '--ros-args',
                       '-p', f'timing_mode:={mode}', '-p', f'rate_hz:={rate}',
                       '-p', 'command_timeout:=0.05'], 'bench_sim')
    echo = NodeProcess([installed_executable('flexible_arm_sim', 'command_echo'),
                        '--ros-args', '-p', f'offset:={HOLD}'], 'bench_echo')
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=domain_id())
    node = rclpy.create_node('bench_status', context=ctx)
    status = []
    node.create_subscription(SimulatorStatus, '/flexible_arm_sim/status', status.append, 10)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    deadline = time.monotonic() + 60.0
    while (not status or status[-1].commands_accepted < 100) and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    flooder = None
    if with_flood:
        flooder = NodeProcess([sys.executable, os.path.abspath(__file__), '--flood-child',
                               str(10 * rate), str(seconds + 2.0)], 'bench_flooder')
        while (status[-1].commands_rejected < 100 and time.monotonic() < deadline and
               flooder.alive()):
            ex.spin_once(timeout_sec=0.05)
    start = len(status)
    first = status[-1]
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    last = status[-1]
    rtf = [s.real_time_factor for s in status[start + 1:]]
    sim_log = sim.log()
    if flooder is not None:
        flooder.proc.wait(seconds + 30.0)
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)
    sim.close()
    echo.close()
    out = {
        'rtf': statistics.median(rtf) if rtf else math.nan,
        'rejected': last.commands_rejected - first.commands_rejected,
        'accepted': last.commands_accepted - first.commands_accepted,
        'timeouts': sim_log.count('motors get zero torque'),
        'log_lines': sim_log.count('command refused'),
        'flood': flooder.log().strip().splitlines()[-1] if flooder is not None and
        flooder.log().strip() else '',
    }
    if flooder is not None:
        flooder.close()
    return out


def main():
    """Run both timing modes with and without the flood; print the figures, the figure last."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--seconds', type=float, default=8.0, help='per run [s]')
    ap.add_argument('--rate', type=float, default=1000.0, help='control rate [Hz]')
    ap.add_argument('--modes', default='realtime,lockstep')
    ap.add_argument('--flood-child', nargs=2, type=float, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.flood_child:
        flood(*args.flood_child)
        return
    print(f'flood benchmark: {args.rate:g} Hz control, flood {10 * args.rate:g} Hz of invalid '
          f'effort_command, {args.seconds:g} s per run, domains from {domain_id()}')
    figures = {}
    for mode in args.modes.split(','):
        for with_flood in (False, True):
            r = run(mode, args.rate, args.seconds, with_flood)
            figures[(mode, with_flood)] = r
            label = f'{mode:8s} {"with flood" if with_flood else "no flood  "}'
            print(f'  {label}: real-time factor {r["rtf"]:5.2f}, accepted {r["accepted"]}, '
                  f'refused {r["rejected"]}, zero-torque episodes {r["timeouts"]}, '
                  f'"command refused" log lines {r["log_lines"]}'
                  + (f'; {r["flood"]}' if r['flood'] else ''))
    parts = []
    for mode in args.modes.split(','):
        a, b = figures[(mode, False)], figures[(mode, True)]
        parts.append(f'{mode} {b["rtf"]:.2f}x with flood vs {a["rtf"]:.2f}x without '
                     f'({100.0 * (b["rtf"] / a["rtf"] - 1.0):+.0f} %)')
    print('simulator real-time factor under a 10x invalid-command flood: ' + '; '.join(parts))


if __name__ == '__main__':
    main()
