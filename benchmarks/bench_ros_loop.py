#!/usr/bin/env python3
"""ROS-level benchmarks, measured side by side in one run (issues 3 and 4).

1. Raw rclpy publish/subscribe round trip: this process publishes a JointState state and waits
   for the answer of ``command_echo`` (a bare rclpy subscriber that publishes one JointState per
   state) - the floor any node pays.
2. State -> command latency of ``controller_node``: this process plays the arm at 1 kHz
   (motor_states, then joint_states, stamped), the controller answers with effort_command;
   latency = answer received - state published. Also the controller's own per-cycle compute
   time (``ControllerState.compute_time``).
3. Real-time factor of ``sim_node`` in lockstep with ``command_echo`` and with
   ``controller_node``, from the simulator's ``~/status``.

Run with the workspace sourced (``. scripts/env.sh``): ``python benchmarks/bench_ros_loop.py``.
Every process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and this run's ROS_DOMAIN_ID.
"""

import argparse
import os
import statistics
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..', 'test'))

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('DOB_TEST_DOMAIN_ID', str(os.getpid() % 100 + 1))

from builtin_interfaces.msg import Time  # noqa: E402
from dob_msgs.msg import ControllerState, SimulatorStatus  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from ros_harness import domain_id, installed_executable, next_domain, NodeProcess  # noqa: E402
from ros_harness import WORKSPACE  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
PARAMS = os.path.join(WORKSPACE, 'src', 'dob_controller', 'config', 'paper_dob.yaml')


def pct(values, p):
    """Return the p-th percentile (nearest rank) of ``values``."""
    s = sorted(values)
    return s[min(len(s) - 1, int(round(p / 100.0 * (len(s) - 1))))]


def summary(name, lat_s, period):
    """Print median, p99, max and late cycles of latencies [s]."""
    late = sum(1 for v in lat_s if v > period)
    print(f'  {name:<34} n={len(lat_s):5d}  median {1e3 * statistics.median(lat_s):6.3f} ms  '
          f'p99 {1e3 * pct(lat_s, 99):6.3f} ms  max {1e3 * max(lat_s):7.3f} ms  '
          f'late (> {1e3 * period:.0f} ms) {late} ({100.0 * late / len(lat_s):.1f} %)')
    return {'median': statistics.median(lat_s), 'p99': pct(lat_s, 99), 'max': max(lat_s),
            'late': late, 'n': len(lat_s)}


class Arm:
    """This process as the arm: publishes states at a fixed rate, times the answers."""

    def __init__(self, context, joints):
        self.node = rclpy.create_node('bench_arm', context=context)
        self.pub_j = self.node.create_publisher(JointState, 'joint_states', QOS)
        self.pub_m = self.node.create_publisher(JointState, 'motor_states', QOS)
        self.answers = {}
        self.compute = []
        self.node.create_subscription(JointState, 'effort_command', self.on_cmd, QOS)
        self.executor = SingleThreadedExecutor(context=context)
        self.k = 0                            # stamps keep increasing across runs
        self.executor.add_node(self.node)
        self.js = JointState(name=joints, position=[0.0] * len(joints),
                             velocity=[0.0] * len(joints), effort=[0.0] * len(joints))
        self.ms = JointState(name=joints, position=[0.0] * len(joints),
                             velocity=[0.0] * len(joints), effort=[0.0] * len(joints))

    def on_cmd(self, msg):
        key = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        self.answers.setdefault(key, time.perf_counter())

    def wait_for(self, predicate, timeout):
        deadline = time.monotonic() + timeout
        while not predicate() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)
        return predicate()

    def run(self, rate, seconds, with_motor):
        period = 1.0 / rate
        sent = {}
        n = int(seconds * rate)
        t0 = time.perf_counter() + 0.05
        for i in range(1, n + 1):
            slot = t0 + i * period
            self.k += 1
            k = self.k
            while True:                       # serve callbacks until this state's slot
                left = slot - time.perf_counter()
                if left <= 0:
                    break
                self.executor.spin_once(timeout_sec=min(left, 0.0005))
            ns = k * 10**6 + 10**12
            stamp = Time(sec=ns // 10**9, nanosec=ns % 10**9)
            if with_motor:
                self.ms.header.stamp = stamp
                self.pub_m.publish(self.ms)
            self.js.header.stamp = stamp
            sent[ns] = time.perf_counter()
            self.pub_j.publish(self.js)
        end = time.perf_counter() + 0.5
        while time.perf_counter() < end:
            self.executor.spin_once(timeout_sec=0.01)
        lat = [self.answers[k] - t for k, t in sent.items() if k in self.answers]
        lost = len(sent) - len(lat)
        self.answers.clear()
        return lat, lost


def rtf_run(partner, seconds, rate):
    """Return the median simulator real-time factor in lockstep with ``partner``."""
    next_domain()               # fresh discovery state for each pair of processes
    sim = NodeProcess([installed_executable('flexible_arm_sim', 'sim_node'), '--ros-args',
                       '-p', 'timing_mode:=lockstep', '-p', f'rate_hz:={rate}'], 'bench_sim')
    other = NodeProcess(partner, 'bench_partner')
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=domain_id())
    node = rclpy.create_node('bench_status', context=ctx)
    status = []
    node.create_subscription(SimulatorStatus, '/flexible_arm_sim/status', status.append, 10)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    deadline = time.monotonic() + 30.0
    while (not status or status[-1].steps == 0) and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    start = len(status)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    values = [s.real_time_factor for s in status[start + 2:]]
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)
    sim.close()
    other.close()
    return statistics.median(values) if values else float('nan')


def main():
    """Run all three measurements and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--seconds', type=float, default=10.0, help='per measurement [s]')
    ap.add_argument('--rate', type=float, default=1000.0, help='[Hz]')
    args = ap.parse_args()
    period = 1.0 / args.rate
    joints = ['joint1', 'joint2']
    print(f'ROS loop benchmark: {args.rate:g} Hz, {args.seconds:g} s each, '
          f'ROS_DOMAIN_ID={domain_id()}, rmw {os.environ.get("RMW_IMPLEMENTATION", "default")}')

    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=domain_id())
    arm = Arm(ctx, joints)
    results = {}
    echo = NodeProcess([installed_executable('flexible_arm_sim', 'command_echo')], 'echo')
    arm.wait_for(lambda: arm.pub_j.get_subscription_count() > 0, 20.0)
    arm.run(args.rate, 1.0, False)                         # warm-up
    lat, lost = arm.run(args.rate, args.seconds, False)
    echo.close()
    print('state -> command round trip over DDS (this process plays the arm, '
          f'executor of the nodes: {os.environ.get("DOB_EXECUTOR", "events")}):')
    results['raw'] = summary('raw rclpy (command_echo)', lat, period)
    ctl = NodeProcess([installed_executable('dob_controller', 'controller_node'),
                       '--ros-args', '--params-file', PARAMS, '-p', f'rate_hz:={args.rate}',
                       '-p', 'joint1.reference.type:=hold', '-p', 'joint2.reference.type:=hold'],
                      'controller')
    arm.wait_for(lambda: arm.pub_j.get_subscription_count() > 0 and
                 arm.pub_m.get_subscription_count() > 0, 20.0)
    arm.run(args.rate, 1.0, True)
    lat, lost_c = arm.run(args.rate, args.seconds, True)
    # the controller's own compute time, from its diagnostics, in a separate short run so that
    # receiving them does not load this process during the latency measurement
    arm.node.create_subscription(ControllerState, '/dob_controller/controller_state',
                                 lambda m: arm.compute.append(m.compute_time), QOS)
    arm.run(args.rate, 2.0, True)
    ctl.close()
    results['controller'] = summary('controller_node (PD + DOB)', lat, period)
    print(f'  unanswered states: raw {lost}, controller {lost_c}')
    c = arm.compute
    print(f'  controller compute time per cycle: median {1e6 * statistics.median(c):.1f} us, '
          f'p99 {1e6 * pct(c, 99):.1f} us, max {1e6 * max(c):.1f} us (n={len(c)})')
    ratio = results['controller']['p99'] / results['raw']['p99']
    print(f'  p99 ratio controller / raw round trip: {ratio:.2f} (target <= 1.5)')
    arm.node.destroy_node()
    rclpy.try_shutdown(context=ctx)

    print('simulator real-time factor in lockstep (median of ~10 Hz status reports):')
    rtf_echo = rtf_run([installed_executable('flexible_arm_sim', 'command_echo'),
                        '--ros-args', '-p', 'offset:=[1029.0, 245.0]'], args.seconds, args.rate)
    print(f'  sim_node + command_echo     {rtf_echo:5.2f}x real time (target >= 2x)')
    rtf_ctl = rtf_run([installed_executable('dob_controller', 'controller_node'), '--ros-args',
                       '--params-file', PARAMS, '-p', f'rate_hz:={args.rate}'],
                      args.seconds, args.rate)
    print(f'  sim_node + controller_node  {rtf_ctl:5.2f}x real time')


if __name__ == '__main__':
    main()
