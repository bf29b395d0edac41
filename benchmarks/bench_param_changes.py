#!/usr/bin/env python3
"""Parameter changes must not delay control cycles.

Runs ``sim_node`` in real-time mode at 1 kHz with ``controller_node`` (the paper's parameters),
and measures, side by side in one run, alternating windows of 1 s:

- **swaps**: a separate process (this script with ``--swapper``) sends 100 profile swaps in
  1 s (``set_parameters_atomically([active_profile])``, binomial <-> optimal, every 10 ms,
  asynchronously, as a user's tool would);
- **quiet**: the same process, sending nothing for the same time.

Figures: the controller's state-to-command latency, from a bag that ``recorder_node`` records
of every topic meanwhile: the reception time, at the recorder, of the ``effort_command``
answering a state minus that of the ``joint_states`` message (the bag's log times: the
middleware's ``received_timestamp``, taken by the DDS receive thread). A probe process
subscribing at 1 kHz, as before, loaded the 2 cores enough to set the p99 itself. Median and
p99 per kind of window; the simulator's command timeouts (zero-torque episodes: its ``no valid
command`` warnings) during each kind; the swaps accepted. Targets: 0 command timeouts with
swaps, p99 with swaps at most 1.2 x p99 without.

The recorder is the instrument: on the default scheduler its receive thread waits behind the
other processes when the swaps load the cores, and the timestamps it takes then say as much
about the recorder as about the controller. ``--recorder-priority 40`` puts it on SCHED_FIFO
below a ``--realtime-priority 50`` controller (it never delays the controller, nothing else
delays it). The controller's rclpy (Jazzy's EventsExecutor) gives callbacks no message info,
so the controller cannot time the states itself.

Run with the workspace sourced: ``python benchmarks/bench_param_changes.py [--rounds 15]
[--realtime-priority 50 --recorder-priority 40] [--parameter-services thread] [--swaps 0]``
(``--swaps 0``: nothing sent in either kind of window, the ratio this machine's noise gives;
with 5 windows of each it ranged 0.91-1.29 here, with 15 it was 1.07).
"""

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..', 'test'))

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('DOB_TEST_DOMAIN_ID', str(os.getpid() % 100 + 1))

from dob_common.scheduling import make_realtime  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from ros_harness import domain_id, installed_executable, next_domain, NodeProcess  # noqa: E402
from ros_harness import ros_env, WORKSPACE  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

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


def bag_receptions(bag):
    """Return ``(states, commands)``: {stamp ns: reception time [s]} of a recorded loop.

    The reception times are the bag's log times: the middleware's ``received_timestamp`` at
    the recorder, taken by the DDS receive thread (wall clock).
    """
    from rclpy.serialization import deserialize_message
    from dob_tools.bag import open_bag
    rx = {'/joint_states': {}, '/effort_command': {}}
    for topic, log_ns, _, data in open_bag(bag).messages(list(rx)):
        st = deserialize_message(data, JointState).header.stamp
        rx[topic].setdefault(st.sec * 10**9 + st.nanosec, 1e-9 * log_ns)
    return rx['/joint_states'], rx['/effort_command']


def window_latencies(states, cmds, start, end):
    """Return (latencies [s], unanswered count) of the states received in [start, end]."""
    lat = [cmds[k] - t for k, t in states.items() if start <= t <= end and k in cmds]
    lost = sum(1 for k, t in states.items() if start <= t <= end - 0.05 and k not in cmds)
    return lat, lost


def run_window(count, seconds):
    """Run one swapper window; return ``(start, end, accepted)``."""
    with tempfile.TemporaryFile('w+') as out:
        proc = subprocess.Popen([sys.executable, os.path.abspath(__file__), '--swapper',
                                 str(count), '--window', str(seconds)], stdout=out,
                                stderr=subprocess.STDOUT, env=ros_env(),
                                start_new_session=True)
        try:
            proc.wait(90.0)
        except subprocess.TimeoutExpired:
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
    ap.add_argument('--rounds', type=int, default=15, help='windows of each kind')
    ap.add_argument('--swaps', type=int, default=100, help='swaps per window')
    ap.add_argument('--window', type=float, default=1.0, help='[s]')
    ap.add_argument('--rate', type=float, default=1000.0, help='[Hz]')
    ap.add_argument('--realtime-priority', type=int, default=0,
                    help="the controller's realtime_priority parameter (0: default scheduler)")
    ap.add_argument('--parameter-services', choices=('process', 'thread'), default='process',
                    help="the controller's parameter_services parameter")
    ap.add_argument('--recorder-priority', type=int, default=0,
                    help='SCHED_FIFO priority of the recorder, the instrument (0: default '
                    'scheduler); above the controller it timestamps each message as it '
                    'arrives, whatever else loads the cores')
    ap.add_argument('--swapper', type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.swapper is not None:
        return swapper(args.swapper, args.window)
    for name in ('realtime_priority', 'recorder_priority'):
        if not 0 <= getattr(args, name) <= 99:
            ap.error(f'--{name.replace("_", "-")} must be 0..99 (0: default scheduler)')
    next_domain()
    recorder = (f'SCHED_FIFO {args.recorder_priority}' if args.recorder_priority
                else 'default scheduler')
    print(f'parameter-change benchmark: {args.rate:g} Hz real time, {args.rounds} x '
          f'({args.swaps} swaps in {args.window:g} s | quiet {args.window:g} s), recorder '
          f'running, ROS_DOMAIN_ID={domain_id()}, '
          f'executor {os.environ.get("DOB_EXECUTOR", "events")}, controller realtime_priority '
          f'{args.realtime_priority}, parameter_services {args.parameter_services}, recorder '
          f'{recorder}')
    bag_dir = tempfile.mkdtemp(prefix='dob-bench-param-')
    bag = os.path.join(bag_dir, 'bag')
    rec = NodeProcess([installed_executable('dob_tools', 'recorder_node'), '--ros-args',
                       '-p', f'output:={bag}'], 'bench_recorder')
    ctl = NodeProcess([installed_executable('dob_controller', 'controller_node'),
                       '--ros-args', '--params-file', PARAMS, '-p', f'rate_hz:={args.rate}',
                       '-p', f'realtime_priority:={args.realtime_priority}',
                       '-p', f'parameter_services:={args.parameter_services}'],
                      'bench_controller')
    if args.recorder_priority:
        _, why = make_realtime(args.recorder_priority, pid=rec.pid)
        if why:
            for proc in (ctl, rec):
                proc.close()
            raise SystemExit(f'bench_param_changes: --recorder-priority refused: {why}')
    time.sleep(2.0)
    sim = NodeProcess([installed_executable('flexible_arm_sim', 'sim_node'), '--ros-args',
                       '-p', 'timing_mode:=realtime', '-p', f'rate_hz:={args.rate}'],
                      'bench_sim')
    try:
        deadline = time.monotonic() + 60.0
        while 'simulation of' not in sim.log() and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(2.0)                                     # the loop runs: warm-up
        windows = []
        timeouts = {'quiet': 0, 'swaps': 0}
        accepted = 0
        for _ in range(args.rounds):
            for kind, count in (('quiet', 0), ('swaps', args.swaps)):
                before = sim.log().count(ZERO_TORQUE)
                start, end, ok = run_window(count, args.window)
                time.sleep(0.3)                             # answers of the last states
                timeouts[kind] += sim.log().count(ZERO_TORQUE) - before
                windows.append((kind, start, end))
                accepted += ok
        sim.stop()
        ctl.stop()
        for proc in (ctl, sim):             # what the nodes said at WARN or above, if anything
            said = [ln for ln in proc.log().splitlines() if ln.startswith(('[WARN]', '[ERROR]'))]
            if said:
                print(f'  {proc.name} said {len(said)} warning/error line(s), the first: '
                      + ' | '.join(said[:4]))
        if rec.stop() != 0:
            raise RuntimeError('recorder failed:\n' + rec.log())
        states, cmds = bag_receptions(bag)
        if len(cmds) < 2000:
            raise RuntimeError('the loop does not run:\n' + ctl.log() + sim.log())
        lat = {'quiet': [], 'swaps': []}
        lost = {'quiet': 0, 'swaps': 0}
        for kind, start, end in windows:
            v, n = window_latencies(states, cmds, start, end)
            lat[kind] += v
            lost[kind] += n
        print('state -> command latency from the reception times in the bag (median, p99, max):')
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
        for proc in (sim, ctl, rec):
            proc.close()
        shutil.rmtree(bag_dir, ignore_errors=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
