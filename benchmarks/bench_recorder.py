#!/usr/bin/env python3
"""Recorder benchmark: zero loss of a running 1 kHz loop under CPU load; ceiling.

1. The loop in real time: ``sim_node`` (realtime, 1 kHz), ``controller_node`` (1 kHz), two
   numbered 1 kHz topics (reliable; ``/numbered`` keep_last(10) like the loop's publishers,
   ``/numbered_deep`` keep_last(1000)) side by side, and ``--burners``
   CPU-bound processes competing for the cores; the recorder records every topic for
   ``--duration`` simulated seconds (default 60). Figures: every numbered message present?
   per-topic messages recorded and lost (the recorder's sequence-gap / DDS-event count), gaps in
   the header stamps of the periodic loop topics (the simulator's own missed steps show up
   there too), the first recorded stamp of each loop topic.
2. Throughput ceiling: two numbered topics published at a total rate stepping up
   (``--rates``) for ``--step`` seconds each (publisher depth 1000, no competing load); the
   ceiling is the highest total rate the recorder sustained with zero loss (checked by the
   numbers in the bag and the recorder's report) while the publishers reached that rate.

Options: ``--compare-transports`` adds a second recorder on Fast DDS UDPv4 only, and
``--old-recorder FILE`` runs another recorder module (e.g. an older one, saved from git with
``git show REV:PATH > old.py``) on the same loop run.
Printed last: ``throughput ceiling: N msg/s ...``. Run with the workspace sourced
(``. scripts/env.sh``): ``python benchmarks/bench_recorder.py [--duration 60]``. Every process
runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and its own ROS_DOMAIN_ID.
"""

import argparse
import os
import re
import signal
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..', 'test'))

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('DOB_TEST_DOMAIN_ID', str(os.getpid() % 100 + 1))

from helpers.recorder_test_tools import burn_cpu, frames, numbered  # noqa: E402
from helpers.recorder_test_tools import start_recorder  # noqa: E402
import rclpy  # noqa: E402
from ros_harness import installed_executable, next_domain, NodeProcess  # noqa: E402
from ros_harness import domain_id, WORKSPACE  # noqa: E402

from dob_tools.bag.loss import read_loss, stamp_gaps  # noqa: E402
from dob_tools.bag.reader import open_bag  # noqa: E402
from dob_tools.bag.readiness import wait_recorder_ready  # noqa: E402

PARAMS = os.path.join(WORKSPACE, 'src', 'dob_controller', 'config', 'paper_dob.yaml')
LOOP_TOPICS = ['/joint_states', '/motor_states', '/clock', '/effort_command']


def _published(pub):
    m = re.search(r'published (\d+) late (\d+) elapsed ([0-9.]+)', pub.log())
    return (int(m.group(1)), int(m.group(2)), float(m.group(3))) if m else (0, 0, 0.0)


def stop_all(procs):
    for p in procs:
        p.close()


def loop_run(duration, burners, out, env=None, compare=False, old=None):
    """Record the running loop + numbered 1 kHz topics under CPU load; print the figures.

    With ``compare``, a second recorder with Fast DDS on UDPv4 only records the same run.
    """
    next_domain()
    n = int(round(duration * 1000))
    procs = burn_cpu(burners)
    recorders = [('recorder (Fast DDS default transports)', 'dob_recorder', env)]
    if compare:
        recorders.append(('recorder on UDPv4 only', 'dob_recorder_udp',
                          dict(env or {}, FASTDDS_BUILTIN_TRANSPORTS='UDPv4')))
    if old:
        recorders.append(('previous recorder', 'old_recorder', env))
    recs = []
    for label, name, rec_env in recorders:
        exe = ([sys.executable, old] if name == 'old_recorder'
               else [installed_executable('dob_tools', 'recorder_node')])
        argv = exe + ['--ros-args', '-r', f'__node:={name}',
                      '-p', f'output:={os.path.join(out, name)}', '-p', 'progress_period:=10.0',
                      '-p', 'exclude:=[/dob_recorder/status, /dob_recorder_udp/status]']
        rec = NodeProcess(argv, name=name, env=rec_env)
        recs.append((label, name, rec))
        procs.append(rec)
    ctl = NodeProcess([installed_executable('dob_controller', 'controller_node'), '--ros-args',
                       '--params-file', PARAMS, '-p', 'rate_hz:=1000.0',
                       '-p', 'use_sim_time:=true'], name='controller')
    procs.append(ctl)
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=domain_id())
    probe = rclpy.create_node('bench_probe', context=ctx)
    try:
        for _, name, rec in recs:
            if name == 'old_recorder':      # no status topic: wait for its log line
                while 'subscribed to /dob_controller/controller_state' not in rec.log():
                    time.sleep(0.1)
                continue
            wait_recorder_ready(probe, ['/effort_command', '/dob_controller/controller_state'],
                                60.0, recorder='/' + name)
        subs = ['--subscribers', str(len(recs))]
        pub = numbered('/numbered', 1000, n, *subs)
        deep = numbered('/numbered_deep', 1000, n, '--depth', '1000', *subs)
        procs += [pub, deep]
        sim = NodeProcess([installed_executable('flexible_arm_sim', 'sim_node'), '--ros-args',
                           '-p', 'timing_mode:=realtime', '-p', 'rate_hz:=1000.0',
                           '-p', f'max_duration:={duration}', '-p', 'exit_at_end:=true'],
                          name='sim')
        procs.append(sim)
        t0 = time.monotonic()
        print(f'  loop running: {duration:g} s at 1 kHz, {burners} CPU burner(s), '
              f'{len(recs)} recorder(s) ...', flush=True)
        sim.proc.wait(duration * 3 + 60)
        pub.proc.wait(60)
        deep.proc.wait(60)
        wall = time.monotonic() - t0
    finally:
        probe.destroy_node()
        rclpy.try_shutdown(context=ctx)
    ctl.stop(signal.SIGINT)
    codes = [rec.stop(signal.SIGINT) for _, _, rec in recs]
    sent, late, _ = _published(pub)
    sent_deep, late_deep, _ = _published(deep)
    stop_all(procs)
    print(f'  wall {wall:.1f} s for {duration:g} s of loop; /numbered published {sent} '
          f'(late ticks {late}), /numbered_deep {sent_deep} (late ticks {late_deep})')
    figures = []
    for (label, name, _), code in zip(recs, codes):
        bag = os.path.join(out, name)
        got = frames(bag, '/numbered')
        got_deep = frames(bag, '/numbered_deep')
        missing, missing_deep = n - len(set(got)), n - len(set(got_deep))
        opened = open_bag(bag)
        loss = read_loss(opened)
        if name == 'old_recorder':          # no loss report: count from the numbers and stamps
            figures.append(f'{label}: numbered missing {missing_deep}/{n} (publisher depth '
                           f'1000), {missing}/{n} (depth 10), exit {code}')
        print(f'  {label}: exit {code}, {opened.message_count} messages '
              f'({opened.size_bytes / 2**20:.1f} MiB); /numbered (publisher keep_last(10), as '
              f'in the loop) missing {missing}; /numbered_deep (keep_last(1000)) missing '
              f'{missing_deep}')
        for topic, info in opened.topics.items():
            lost = loss.lost(topic) if loss.known else '? (no loss report)'
            line = f'    {topic:<36} {info.count:7d} recorded, lost {lost}'
            if topic in LOOP_TOPICS:
                gaps = stamp_gaps(opened, topic, 1_000_000)
                line += (f', stamp gaps {len(gaps)} ({sum(g for _, g in gaps)} stamps), '
                         f'first stamp {_first_stamp(opened, topic):.3f} s')
            print(line)
        if name != 'old_recorder':
            figures.append(f'{label}: numbered missing {missing_deep}/{n} (publisher depth '
                           f'1000), {missing}/{n} (depth 10), all topics lost {loss.total}, '
                           f'exit {code}')
    print(f'zero-loss figure ({duration:g} s loop + 1 kHz numbered topics, {burners} CPU '
          f'burner(s)): ' + '; '.join(figures), flush=True)


def _first_stamp(bag, topic):
    field = 'clock' if bag.topics[topic].type == 'rosgraph_msgs/msg/Clock' else 'header.stamp'
    stamps = bag.columns(topic, [field])[field] if bag.topics[topic].count else []
    return stamps[0] * 1e-9 if len(stamps) else float('nan')


def ceiling_step(rate, seconds, out):
    """Record two numbered topics at ``rate`` msg/s in total; return (zero loss, achieved)."""
    next_domain()
    bag = os.path.join(out, f'rate{rate}')
    per = rate // 2
    n = int(per * seconds)
    rec = start_recorder(bag, 'topics:=[/tp0, /tp1]', 'progress_period:=10.0')
    batch = max(1, per // 1000)
    pubs = [numbered(f'/tp{k}', per, n, '--depth', '1000', '--batch', str(batch))
            for k in range(2)]
    for p in pubs:
        p.proc.wait(seconds * 10 + 60)
    code = rec.stop(signal.SIGINT)
    results = [_published(p) for p in pubs]
    stop_all(pubs + [rec])
    complete = all(frames(bag, f'/tp{k}') == [str(i) for i in range(n)] for k in range(2))
    lost = read_loss(bag).total
    achieved = sum(s for s, _, _ in results) / max(max(e for _, _, e in results), 1e-9)
    ok = complete and lost == 0 and code == 0
    print(f'  {rate:6d} msg/s offered, {achieved:8.0f} msg/s achieved by the publishers: '
          f'{"zero loss" if ok else f"LOSS (lost {lost}, complete {complete}, exit {code})"}',
          flush=True)
    return ok, achieved


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=60.0, help='loop seconds (60)')
    parser.add_argument('--burners', type=int, default=1, help='CPU-bound competitors (1)')
    parser.add_argument('--rates', type=int, nargs='+',
                        default=[2000, 4000, 8000, 12000, 16000, 24000, 32000])
    parser.add_argument('--step', type=float, default=6.0, help='seconds per rate (6)')
    parser.add_argument('--skip-loop', action='store_true')
    parser.add_argument('--recorder-env', nargs='*', default=[], metavar='K=V',
                        help='extra environment of the recorder process only')
    parser.add_argument('--old-recorder', metavar='FILE',
                        help='also run this recorder_node.py on the same loop (e.g. an older '
                        'one: git show 8b36a52:src/dob_tools/dob_tools/'
                        'recorder_node.py > old.py)')
    parser.add_argument('--compare-transports', action='store_true',
                        help='a second recorder on Fast DDS UDPv4 only records the same run')
    args = parser.parse_args()
    out = tempfile.mkdtemp(prefix='bench_recorder_')
    print(f'bench_recorder: bags under {out}; {os.cpu_count()} CPUs', flush=True)
    if not args.skip_loop:
        print('1. running loop under CPU load', flush=True)
        loop_run(args.duration, args.burners, out,
                 env=dict(kv.split('=', 1) for kv in args.recorder_env) or None,
                 compare=args.compare_transports, old=args.old_recorder)
    print('2. throughput ceiling (2 topics, publisher depth 1000, no competing load)',
          flush=True)
    best, note = 0, '; highest rate tried - a lower bound'
    for rate in args.rates:
        ok, achieved = ceiling_step(rate, args.step, out)
        if not ok:
            note = f'; {rate} msg/s offered ({achieved:.0f} achieved) lost messages'
            break
        best = rate
        if achieved < 0.95 * rate:
            note = '; the publishers could not offer more - a lower bound'
            break
    print(f'throughput ceiling: {best} msg/s sustained with zero loss ({args.step:g} s steps, '
          f'keep_last({10000}) subscriptions{note})', flush=True)


if __name__ == '__main__':
    main()
