#!/usr/bin/env python3
"""Parameter changes must not delay control cycles (issue 9, point 5).

Runs ``sim_node`` in real-time mode at 1 kHz with ``controller_node`` (the paper's parameters),
and measures, side by side in one run, alternating windows of 1 s:

- **swaps**: a separate process (this script with ``--swapper``) sends 100 profile swaps in
  1 s (``set_parameters_atomically([active_profile])``, binomial <-> optimal, every 10 ms,
  asynchronously, as a user's tool would);
- **quiet**: the same process, sending nothing for the same time.

Figures: the controller's state-to-command latency, seen by this process (time at which the
``effort_command`` answering a state arrived minus the time at which that ``joint_states``
message arrived here - both over DDS from the other two processes), median and p99 per kind
of window; the simulator's command timeouts (zero-torque episodes: its ``no valid command``
warnings) during each kind; the swaps accepted. Targets: 0 command timeouts with swaps, p99
with swaps at most 1.2 x p99 without.

Run with the workspace sourced: ``python benchmarks/bench_param_changes.py [--rounds 3]``.
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..', 'test'))

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('DOB_TEST_DOMAIN_ID', str(os.getpid() % 100 + 1))

import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from ros_harness import domain_id, installed_executable, next_domain, NodeProcess  # noqa: E402
from ros_harness import ros_env, WORKSPACE  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
PARAMS = os.path.join(WORKSPACE, 'src', 'dob_controller', 'config', 'paper_dob.yaml')
ZERO_TORQUE = 'motors get zero torque'


def pct(values, p):
    """Return the p-th percentile (nearest rank) of ``values``."""
    s = sorted(values)
    return s[min(len(s) - 1, int(round(p / 100.0 * (len(s) - 1))))]


def swapper(count, seconds):
    """Send ``count`` profile swaps spread over ``seconds``; print start, end, accepted."""
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    rclpy.init()
    node = rclpy.create_node('bench_swapper')
    client = AsyncParameterClient(node, '/dob_controller')
    if not client.wait_for_services(timeout_sec=30.0):
        print('ERROR no parameter services', flush=True)
        return 2
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    futures = []
    start = time.time()
    t0 = time.perf_counter()
    period = seconds / count if count else seconds
    for i in range(max(count, 1)):
        slot = t0 + i * period
        while time.perf_counter() < slot:
            ex.spin_once(timeout_sec=max(0.0, min(slot - time.perf_counter(), 0.001)))
        if count:
            futures.append(client.set_parameters_atomically(
                [Parameter('active_profile', value=('binomial', 'optimal')[i % 2])]))
    while time.perf_counter() < t0 + seconds:
        ex.spin_once(timeout_sec=0.001)
    end = time.time()
    deadline = time.monotonic() + 20.0
    while not all(f.done() for f in futures) and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.01)
    ok = sum(1 for f in futures if f.done() and f.result().result.successful)
    print(f'WINDOW {start:.6f} {end:.6f} ACCEPTED {ok} OF {count}', flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


class Probe:
    """Receive states and commands; keep receive times by stamp."""

    def __init__(self, context):
        self.node = rclpy.create_node('bench_probe', context=context)
        self.state_rx = {}
        self.cmd_rx = {}
        self.node.create_subscription(JointState, 'joint_states', self.on_state, QOS)
        self.node.create_subscription(JointState, 'effort_command', self.on_cmd, QOS)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)

    def on_state(self, msg):
        self.state_rx[msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec] = time.time()

    def on_cmd(self, msg):
        self.cmd_rx.setdefault(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec,
                               time.time())

    def spin_while(self, predicate, timeout):
        deadline = time.monotonic() + timeout
        while predicate() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)

    def latencies(self, start, end):
        """Return state-to-command latencies [s] of the states received in [start, end]."""
        return [self.cmd_rx[k] - t for k, t in self.state_rx.items()
                if start <= t <= end and k in self.cmd_rx]

    def unanswered(self, start, end):
        return sum(1 for k, t in self.state_rx.items() if start <= t <= end - 0.05
                   and k not in self.cmd_rx)


def run_window(probe, count, seconds):
    """Run one swapper window; return ``(start, end, accepted)``."""
    with tempfile.TemporaryFile('w+') as out:
        proc = subprocess.Popen([sys.executable, os.path.abspath(__file__), '--swapper',
                                 str(count), '--window', str(seconds)], stdout=out,
                                stderr=subprocess.STDOUT, env=ros_env(),
                                start_new_session=True)
        probe.spin_while(lambda: proc.poll() is None, 90.0)
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        out.seek(0)
        text = out.read()
    for line in text.splitlines():
        if line.startswith('WINDOW'):
            f = line.split()
            return float(f[1]), float(f[2]), int(f[4])
    raise RuntimeError(f'swapper failed: {text}')


def main():
    """Run the alternating windows and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--rounds', type=int, default=3, help='windows of each kind')
    ap.add_argument('--swaps', type=int, default=100, help='swaps per window')
    ap.add_argument('--window', type=float, default=1.0, help='[s]')
    ap.add_argument('--rate', type=float, default=1000.0, help='[Hz]')
    ap.add_argument('--swapper', type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.swapper is not None:
        return swapper(args.swapper, args.window)
    next_domain()
    print(f'parameter-change benchmark: {args.rate:g} Hz real time, {args.rounds} x '
          f'({args.swaps} swaps in {args.window:g} s | quiet {args.window:g} s), '
          f'ROS_DOMAIN_ID={domain_id()}, executor {os.environ.get("DOB_EXECUTOR", "events")}')
    sim = NodeProcess([installed_executable('flexible_arm_sim', 'sim_node'), '--ros-args',
                       '-p', 'timing_mode:=realtime', '-p', f'rate_hz:={args.rate}'],
                      'bench_sim')
    ctl = NodeProcess([installed_executable('dob_controller', 'controller_node'),
                       '--ros-args', '--params-file', PARAMS, '-p', f'rate_hz:={args.rate}'],
                      'bench_controller')
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=domain_id())
    probe = Probe(ctx)
    try:
        probe.spin_while(lambda: len(probe.cmd_rx) < 2000, 60.0)
        if len(probe.cmd_rx) < 2000:
            raise RuntimeError('the loop does not run:\n' + ctl.log() + sim.log())
        lat = {'quiet': [], 'swaps': []}
        timeouts = {'quiet': 0, 'swaps': 0}
        lost = {'quiet': 0, 'swaps': 0}
        accepted = 0
        for _ in range(args.rounds):
            for kind, count in (('quiet', 0), ('swaps', args.swaps)):
                before = sim.log().count(ZERO_TORQUE)
                start, end, ok = run_window(probe, count, args.window)
                probe.spin_while(lambda: True, 0.3)            # answers of the last states
                timeouts[kind] += sim.log().count(ZERO_TORQUE) - before
                lat[kind] += probe.latencies(start, end)
                lost[kind] += probe.unanswered(start, end)
                accepted += ok
        print('state -> command latency seen by a third process (median, p99, max):')
        for kind in ('quiet', 'swaps'):
            v = lat[kind]
            print(f'  {kind:<6} n={len(v):5d}  median {1e3 * statistics.median(v):6.3f} ms  '
                  f'p99 {1e3 * pct(v, 99):6.3f} ms  max {1e3 * max(v):7.3f} ms  '
                  f'unanswered {lost[kind]}  simulator command timeouts {timeouts[kind]}')
        ratio = pct(lat['swaps'], 99) / pct(lat['quiet'], 99)
        print(f'  swaps accepted: {accepted} of {args.rounds * args.swaps}')
        print(f'  p99 with swaps / p99 without: {ratio:.3f} (target <= 1.20); '
              f'command timeouts with swaps: {timeouts["swaps"]} (target 0)')
    finally:
        probe.node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        ctl.close()
        sim.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
