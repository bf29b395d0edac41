#!/usr/bin/env python3
"""Loop cost: CPU per control cycle of each process of the lockstep loop.

Measured in one run, side by side, on this machine, each in lockstep at ``--rate`` (1 kHz):

1. **floor**: the raw rclpy ping-pong - a minimal lockstep "simulator" (this script with
   ``--pinger``: publish a JointState, wait for the answer, publish the next) against
   ``command_echo`` (a bare subscriber that answers every state with one JointState); composed:
   both nodes in the pinger's process on one EventsExecutor (``--pinger --composed``);
2. ``sim_node`` + ``controller_node``;
3. ``sim_node`` + ``controller_node`` + ``recorder_node`` (all topics);

2 and 3 once more as one process (``ros2 run dob_tools compose``: the same node classes, one
EventsExecutor, the recorder on an executor thread of its own), and two recorded runs side by
side in each mode (unless ``--no-pair``): a table of separate vs composed.

For each: the real-time factor (simulated steps per wall second over the window, from the
simulator's ``~/status``), and the CPU per cycle of every process from its own CPU time
(``utime + stime`` of ``/proc/<pid>/stat``) over the same window, divided by the cycles
simulated in it. Then, unless ``--no-profile``, the recorded run of each mode once more: the
CPU per cycle of every thread (``/proc/<pid>/task``; Python threads named by ``py-spy dump``),
and the main threads sampled by ``py-spy``, each sample in the category of its innermost frame
that has one (:data:`CATEGORIES`); a category's share times the thread's CPU per cycle is its
ms per cycle.

Ends with one line ``loop cost: total X ms/cycle, RTF Y (recorded), floor Z``.

Run with the workspace sourced (``. scripts/env.sh``): ``python benchmarks/bench_loop_cost.py``.
Every process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and this run's ROS_DOMAIN_ID.
"""

import argparse
import collections
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..', 'test'))

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('DOB_TEST_DOMAIN_ID', str(os.getpid() % 100 + 101))

from ros_harness import domain_id, installed_executable, next_domain, NodeProcess  # noqa: E402
from ros_harness import WORKSPACE  # noqa: E402

PARAMS = os.path.join(WORKSPACE, 'src', 'dob_controller', 'config', 'paper_dob.yaml')
TICK = os.sysconf('SC_CLK_TCK')
SPY = os.path.join(os.path.dirname(sys.executable), 'py-spy')

# profile categories of a py-spy frame 'function (file:line)'; the innermost frame that
# matches one decides the sample's category
CATEGORIES = (
    ('message construction', ('/msg/_', 'builtin_interfaces/')),
    ('publishing', ('publish (',)),
    ('taking', ('take_message', '_take', 'take (')),
    ('logging', ('rcutils_logger', 'logging')),
    ('writing (MCAP)', ('mcap/', 'bag/writer.py')),
    ('timers', ('timer.py', 'clock.py')),
    # the executor's own (C++) time - taking, deserialising, dispatching - shows as the line of
    # run_node (or of the container) that called spin: it goes to 'executor', not to our code
    ('executor', ('rclpy/', 'executors', 'events_executor', 'dob_common/spinning.py',
                  'dob_common/compose.py')),
    ('simulator (Python, numpy)', ('flexible_arm_sim/',)),
    ('controller (Python, numpy)', ('dob_controller/',)),
    ('recorder (Python)', ('dob_tools/',)),
)
OTHER = 'other'


def cpu_seconds(pid, tid=None):
    """Return utime + stime [s] of process ``pid`` (all its threads), or of its thread ``tid``."""
    with open(f'/proc/{pid}/stat' if tid is None else f'/proc/{pid}/task/{tid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def thread_cpu(pid):
    """Return {thread id: utime + stime [s]} of the threads of process ``pid``."""
    out = {}
    for tid in os.listdir(f'/proc/{pid}/task'):
        try:
            out[int(tid)] = cpu_seconds(pid, tid)
        except OSError:             # ended meanwhile
            pass
    return out


def thread_names(pid):
    """Return {thread id: name} of the Python threads of ``pid`` (``py-spy dump``)."""
    text = subprocess.run([SPY, 'dump', '--pid', str(pid)], capture_output=True,
                          text=True, timeout=60).stdout
    return {int(m.group(1)): m.group(2)
            for m in re.finditer(r'^Thread (\d+) \([^)]*\): "([^"]*)"', text, re.M)}


# ---- the floor: a minimal lockstep pinger ----------------------------------------------------
def pinger(rate, seconds, composed):
    """Lockstep ping-pong against command_echo (composed: in this process); prints 'PINGER ...'."""
    import rclpy
    from builtin_interfaces.msg import Time
    from dob_common.spinning import make_executor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    rclpy.init()
    node = rclpy.create_node('bench_pinger')
    pub = node.create_publisher(JointState, 'joint_states', qos)
    got = []
    node.create_subscription(JointState, 'effort_command', got.append, qos)
    ex = make_executor('events' if composed else 'single')
    ex.add_node(node)
    if composed:
        from flexible_arm_sim.command_echo import CommandEcho
        from rclpy.parameter import Parameter
        ex.add_node(CommandEcho(parameter_overrides=[Parameter('offset', value=[0.0]),
                                                     Parameter('amplitude', value=[0.0])]))
    msg = JointState(name=['joint1', 'joint2'], position=[0.0, 0.0], velocity=[0.0, 0.0],
                     effort=[0.0, 0.0])
    while pub.get_subscription_count() == 0:
        ex.spin_once(timeout_sec=0.05)
    period_ns = int(round(1e9 / rate))
    k = 0
    t_end = None
    start = None
    while True:
        k += 1
        ns = k * period_ns
        msg.header.stamp = Time(sec=ns // 10**9, nanosec=ns % 10**9)
        got.clear()
        pub.publish(msg)
        deadline = time.monotonic() + 1.0
        while not got and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.1)
        if k == 200:                       # warm-up done: the window starts
            start = time.monotonic()
            cpu0 = time.process_time()
            print(f'PINGER start {k}', flush=True)
            t_end = start + seconds
        if t_end is not None and time.monotonic() >= t_end:
            print(f'PINGER steps {k - 200} wall {time.monotonic() - start:.6f} '
                  f'cpu {time.process_time() - cpu0:.6f}', flush=True)
            break
    node.destroy_node()
    rclpy.try_shutdown()


# ---- one configuration -----------------------------------------------------------------------
class Run:
    """Processes of one configuration, started in this run's fresh domain.

    ``composed``: the same nodes in one process (``compose``: one EventsExecutor for the
    simulator and the controller, the recorder on its own executor thread), else a process each.
    """

    def __init__(self, label, rate, record, composed=False):
        self.label = label
        self.rate = rate
        self.procs = {}
        self.threads = {}
        self.bag_dir = None
        self.domain = next_domain()
        exe = installed_executable

        def start(name, argv):
            self.procs[name] = NodeProcess(argv, f'loopcost-{name}')

        if composed:
            argv = [exe('dob_tools', 'compose')]
            if record:
                self.bag_dir = tempfile.mkdtemp(prefix='dob-loopcost-bag-')
                argv += ['dob_tools.bag.recorder:RecorderNode', '--ros-args', '-p',
                         f'output:={os.path.join(self.bag_dir, "bag")}', '--']
            argv += ['dob_controller.controller_node:ControllerNode', '--ros-args',
                     '--params-file', PARAMS, '-p', f'rate_hz:={rate}',
                     '--', 'flexible_arm_sim.sim_node:SimNode', '--ros-args',
                     '-p', 'timing_mode:=lockstep', '-p', f'rate_hz:={rate}',
                     '-p', 'lockstep_timeout:=5.0']
            start('composed', argv)
            return
        if record:
            self.bag_dir = tempfile.mkdtemp(prefix='dob-loopcost-bag-')
            start('recorder', [exe('dob_tools', 'recorder_node'), '--ros-args', '-p',
                               f'output:={os.path.join(self.bag_dir, "bag")}'])
        start('controller', [exe('dob_controller', 'controller_node'), '--ros-args',
                             '--params-file', PARAMS, '-p', f'rate_hz:={rate}'])
        time.sleep(2.0 if record else 1.0)     # let the recorder/controller come up first
        start('sim', [exe('flexible_arm_sim', 'sim_node'), '--ros-args', '-p',
                      'timing_mode:=lockstep', '-p', f'rate_hz:={rate}',
                      '-p', 'lockstep_timeout:=5.0'])

    def measure(self, seconds, profile_dir=None, barrier=None):
        """Return (rtf, {process: cpu ms per cycle}) over a window of ``seconds``.

        With ``profile_dir``, every process is sampled by py-spy over the window into
        ``<profile_dir>/<process>.txt`` (collapsed stacks). With ``barrier`` (runs side by
        side, each measured by a thread), the window starts when every loop runs.
        """
        import rclpy
        from dob_msgs.msg import SimulatorStatus
        from rclpy.executors import SingleThreadedExecutor
        ctx = rclpy.context.Context()
        rclpy.init(context=ctx, domain_id=self.domain)
        node = rclpy.create_node(f'bench_loop_cost_{self.domain}', context=ctx)
        status = []
        node.create_subscription(SimulatorStatus, '/flexible_arm_sim/status', status.append, 10)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)

        def spin_until(pred, timeout):
            deadline = time.monotonic() + timeout
            while not pred() and time.monotonic() < deadline:
                ex.spin_once(timeout_sec=0.05)
            return pred()

        ok = spin_until(lambda: status and status[-1].steps > 2 * self.rate, 60.0)
        if not ok:
            raise RuntimeError(f'{self.label}: the loop did not start; logs: ' + ', '.join(
                p.log_path for p in self.procs.values()))
        if barrier is not None:
            barrier.wait()
        n0 = len(status)
        spin_until(lambda: len(status) > n0, 5.0)
        s0, w0 = status[-1].steps, time.monotonic()
        c0 = {k: cpu_seconds(p.pid) for k, p in self.procs.items()}
        spies = []
        if profile_dir:
            t0 = {k: thread_cpu(p.pid) for k, p in self.procs.items()}
            for k, p in self.procs.items():
                spies.append(subprocess.Popen(
                    [SPY, 'record', '--pid', str(p.pid), '--duration', str(int(seconds)),
                     '--rate', '200', '--nonblocking', '--format', 'raw', '--output',
                     os.path.join(profile_dir, k + '.txt')],
                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        end = w0 + seconds
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        n1 = len(status)
        spin_until(lambda: len(status) > n1, 5.0)
        s1, w1 = status[-1].steps, time.monotonic()
        c1 = {k: cpu_seconds(p.pid) for k, p in self.procs.items()}
        steps = s1 - s0
        if profile_dir:
            for k, p in self.procs.items():      # {process: {thread name: ms per cycle}}
                t1, names = thread_cpu(p.pid), thread_names(p.pid)
                per = collections.Counter()
                for tid, sec in t1.items():
                    per[names.get(tid, 'native (DDS, ...)')] += sec - t0[k].get(tid, 0.0)
                self.threads[k] = {n: 1e3 * v / steps for n, v in per.items()}
        for spy in spies:
            spy.wait(timeout=60)
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        rtf = steps / self.rate / (w1 - w0)
        cpu = {k: 1e3 * (c1[k] - c0[k]) / steps for k in self.procs}
        return rtf, cpu

    def close(self):
        """Stop every process by PID (SIGINT first) and remove the bag."""
        for name in ('sim', 'controller', 'recorder', 'composed'):
            if name in self.procs:
                self.procs[name].close()
        if self.bag_dir:
            shutil.rmtree(self.bag_dir, ignore_errors=True)


def side_by_side(label, rate, seconds, composed, n=2):
    """Return [(rtf, cpu)] of ``n`` recorded runs side by side, each in its own domain."""
    import threading
    runs = [Run(f'{label} #{i + 1}', rate, True, composed=composed) for i in range(n)]
    barrier = threading.Barrier(n)
    out = [None] * n

    def one(i):
        try:
            out[i] = runs[i].measure(seconds, barrier=barrier)
        except Exception as err:  # noqa: B902 - reported below with the run's label
            barrier.abort()
            out[i] = err
    try:
        threads = [threading.Thread(target=one, args=(i,)) for i in range(n)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        for run in runs:
            run.close()
    for res in out:
        if isinstance(res, Exception):
            raise res
    return out


def floor_run(rate, seconds, composed=False):
    """Return (rtf, {process: cpu ms per cycle}, round trip ms) of the raw ping-pong."""
    next_domain()
    echo = None if composed else NodeProcess([installed_executable(
        'flexible_arm_sim', 'command_echo')], 'loopcost-echo')
    ping = NodeProcess([sys.executable, os.path.abspath(__file__), '--pinger', '--rate',
                        str(rate), '--seconds', str(seconds)] + ['--composed'] * composed,
                       'loopcost-pinger')
    deadline = time.monotonic() + 60.0 + seconds
    c0 = c1 = 0.0 if composed else None
    echo_cpu = (lambda: 0.0) if composed else (lambda: cpu_seconds(echo.pid))
    while time.monotonic() < deadline and ping.alive():
        log = ping.log()
        if c0 is None and 'PINGER start' in log:
            c0 = echo_cpu()
        if 'PINGER steps' in log:
            c1 = echo_cpu()
            break
        time.sleep(0.01)
    line = [ln for ln in ping.log().splitlines() if ln.startswith('PINGER steps')]
    ping.close()
    if echo:
        echo.close()
    if not line or c0 is None or c1 is None:
        raise RuntimeError('ping-pong floor did not run; log: ' + ping.log_path)
    _, _, steps, _, wall, _, cpu_ping = line[0].split()
    steps, wall = int(steps), float(wall)
    cpu = {'pinger': 1e3 * float(cpu_ping) / steps, 'echo': 1e3 * (c1 - c0) / steps}
    return steps / rate / wall, cpu, 1e3 * wall / steps


def breakdown(path):
    """Return ({category: share}, samples) of the main thread's samples in a py-spy raw file.

    The other threads (the recorder's taker, writer and executor) are measured by their own
    CPU time (:meth:`Run.measure`): py-spy counts a thread that waits in ``Event.wait`` as
    busy.
    """
    counts = collections.Counter()
    with open(path) as f:
        for line in f:
            stack, _, n = line.rstrip().rpartition(' ')
            if not stack or not n.isdigit() or stack.startswith('Thread._bootstrap'):
                continue
            for frame in reversed(stack.split(';')):           # innermost first
                cat = next((name for name, pats in CATEGORIES
                            if any(p in frame for p in pats)), None)
                if cat:
                    break
            counts[cat or OTHER] += int(n)
    total = sum(counts.values()) or 1
    return {name: counts[name] / total for name, _ in CATEGORIES + ((OTHER, ()),)}, total


def profile(rate, seconds, composed):
    """Run the recorded configuration once more, sampled; print its threads and categories."""
    prof_dir = tempfile.mkdtemp(prefix='dob-loopcost-prof-')
    run = Run('profiled', rate, True, composed=composed)
    try:
        rtf, _ = run.measure(seconds, profile_dir=prof_dir)
    finally:
        run.close()
    mode = 'composed (one process)' if composed else 'separate processes'
    print()
    print(f'where the cycle goes, recorded run, {mode}, RTF {rtf:.2f}x while sampled; load '
          f'average {open("/proc/loadavg").read().split()[0]}')
    print('| process: thread | CPU per cycle |')
    print('|---|---|')
    for proc, threads in run.threads.items():
        for name, ms in sorted(threads.items(), key=lambda kv: -kv[1]):
            print(f'| {proc}: {name} | {ms:.3f} ms |')
    names = list(run.threads)
    shares = {n: breakdown(os.path.join(prof_dir, n + '.txt')) for n in names}
    print('| category (main thread) | ' + ' | '.join(names) + ' |')
    print('|---|' + '---|' * len(names))
    for cat in [c for c, _ in CATEGORIES] + [OTHER]:
        cells = []
        for n in names:
            share, main_ms = shares[n][0][cat], run.threads[n].get('MainThread', 0.0)
            cells.append(f'{share * main_ms:.3f} ms ({100 * share:.0f} %)')
        print(f'| {cat} | ' + ' | '.join(cells) + ' |')
    print('| samples | ' + ' | '.join(str(shares[n][1]) for n in names) + ' |')
    shutil.rmtree(prof_dir, ignore_errors=True)


def main():
    """Measure the three configurations, print the table and the breakdown."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--seconds', type=float, default=15.0, help='measurement window [s]')
    ap.add_argument('--rate', type=float, default=1000.0, help='[Hz]')
    ap.add_argument('--no-profile', action='store_true', help='skip the py-spy breakdown')
    ap.add_argument('--no-pair', action='store_true',
                    help='skip the two recorded runs side by side (each mode)')
    ap.add_argument('--pinger', action='store_true', help=argparse.SUPPRESS)
    ap.add_argument('--composed', action='store_true', help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.pinger:
        pinger(args.rate, args.seconds, args.composed)
        return
    print(f'loop cost benchmark: lockstep {args.rate:g} Hz, {args.seconds:g} s windows, '
          f'ROS_DOMAIN_ID from {domain_id()}, executor {os.environ.get("DOB_EXECUTOR", "events")}'
          f', {os.cpu_count()} cores, load average '
          + ' '.join(open('/proc/loadavg').read().split()[:3]), flush=True)
    rtf_f, cpu_f, rt_ms = floor_run(args.rate, args.seconds)
    rtf_fc, cpu_fc, _ = floor_run(args.rate, args.seconds, composed=True)
    print(f'  floor: RTF {rtf_f:.2f}, round trip {rt_ms:.3f} ms; composed RTF {rtf_fc:.2f}',
          flush=True)
    results = {}
    for composed in (False, True):
        mode = 'composed' if composed else 'separate'
        for label, record in (('sim + controller', False),
                              ('sim + controller + recorder (all topics)', True)):
            run = Run(label, args.rate, record, composed=composed)
            try:
                rtf, cpu = run.measure(args.seconds)
            finally:
                run.close()
            results[record, composed] = [(rtf, cpu)]
            print(f'  {mode}, {label}: RTF {rtf:.2f}, {sum(cpu.values()):.3f} ms CPU per '
                  'cycle', flush=True)
        if not args.no_pair:
            label = 'two recorded runs side by side'
            results['pair', composed] = side_by_side(label, args.rate, args.seconds, composed)
            print(f'  {mode}, {label}: RTF ' + ', '.join(
                f'{r:.2f}' for r, _ in results['pair', composed]), flush=True)

    print()
    print('separate processes vs one composed process (``compose``), the same nodes; CPU per '
          'cycle: all processes of a run together (of each: ' + ', '.join(
              f'{k} {v:.3f} ms' for k, v in results[True, False][0][1].items()) + ')')
    print('| configuration | separate: RTF | separate: CPU per cycle | composed: RTF | '
          'composed: CPU per cycle |')
    print('|---|---|---|---|---|')
    print(f'| raw ping-pong floor (pinger + command_echo) | {rtf_f:.2f}x | '
          f'{sum(cpu_f.values()):.3f} ms | {rtf_fc:.2f}x | {sum(cpu_fc.values()):.3f} ms |')
    configs = [('sim + controller', False), ('sim + controller + recorder (all topics)', True)]
    if not args.no_pair:
        configs.append(('two recorded runs side by side (each)', 'pair'))
    for label, key in configs:
        cells = []
        for composed in (False, True):
            got = results[key, composed]
            cells.append(' / '.join(f'{r:.2f}x' for r, _ in got))
            cells.append(' / '.join(f'{sum(c.values()):.3f} ms' for _, c in got))
        print(f'| {label} | ' + ' | '.join(cells) + ' |')

    if not args.no_profile:
        for composed in (True, False):
            profile(args.rate, args.seconds, composed)

    rtf_rec, cpu_rec = results[True, False][0]
    rtf_comp, cpu_comp = results[True, True][0]
    print()
    print(f'loop cost: total {sum(cpu_rec.values()):.2f} ms/cycle, RTF {rtf_rec:.2f} '
          f'(recorded), floor {rt_ms:.3f} ms/cycle (RTF {rtf_f:.2f}); composed recorded: '
          f'{sum(cpu_comp.values()):.3f} ms/cycle, RTF {rtf_comp:.2f}; load average '
          + ' '.join(open('/proc/loadavg').read().split()[:3]))


if __name__ == '__main__':
    main()
