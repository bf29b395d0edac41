"""Fault and bad-input suite of the controller: requests, topics, start-up, faults.

Every bad input is sent to a real controller process over DDS (parameter services, topics,
command line) and must be refused with its reason while the node keeps running on its previous
values: the parameters read back through the parameter services are unchanged, and the
controller still answers valid states. The module counts what it tried (printed at the end of
each test with ``-s``).
"""

import math
import os
import random
import re
import signal
import subprocess
import time

import pytest
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import qos_profile_parameters
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from helpers.controller_rig import controller_argv, NAMES, PAPER_PARAMS, PERIOD_NS, stamp
from ros_harness import installed_executable, NodeProcess, ros_env

pytestmark = pytest.mark.ros

TALLY = {'tried': 0, 'refused': 0, 'crashes': 0}


def P(name, value):
    return Parameter(name, value=value)


Q_OPT1 = ([8.2, 28.8476, 48.2734], [1.0, 8.2, 28.8476, 48.2734])

# (label, parameters, atomic?, words expected in every refusal reason)
BAD_REQUESTS = [
    ('string q_num while a profile is active', [P('joint1.q_num', 'abc')], True, 'type'),
    ('string q_num, SetParameters (ros2 param set)', [P('joint1.q_num', 'abc')], False,
     'type'),
    ('string array q_den', [P('joint1.q_den', ['a', 'b'])], True, 'type'),
    ('empty list (rclpy: byte array) for q_num', [P('joint1.q_num', [])], True, 'type'),
    ('bool kp', [P('joint1.kp', True)], True, 'type'),
    ('integer kp', [P('joint1.kp', 5)], True, 'type'),
    ('string kd', [P('joint1.kd', 'fast')], False, 'type'),
    ('filter with 1e300 coefficients', [P('joint1.q_num', [1e300, 1e300]),
                                        P('joint1.q_den', [1.0, 1e300, 1e300])], True,
     'beyond'),
    ('filter with 1e-300 leading coefficient', [P('joint1.q_num', [1.0]),
                                                P('joint1.q_den', [1e-300, 1.0])], True,
     'faster than the control rate'),
    ('pole at 1e9 rad/s', [P('joint1.q_num', [1e9]), P('joint1.q_den', [1.0, 1e9])], True,
     'faster than the control rate'),
    ('unstable denominator', [P('joint1.q_num', [1.0, 2.0]),
                              P('joint1.q_den', [1.0, -1.0, 2.0])], True, 'unstable'),
    ('25 coefficients', [P('joint1.q_num', [1.0] * 25), P('joint1.q_den', [1.0] * 26)], True,
     'at most'),
    ('unstable denominator half of a profile', [P('profile.binomial.joint1.q_den',
                                                  [1.0, -1.0])], True, 'unstable'),
    ('NaN in a profile numerator', [P('profile.binomial.joint1.q_num', [math.nan, 1.0])],
     False, 'finite'),
    ('state_timeout = -1', [P('state_timeout', -1.0)], True, 'range'),
    ('state_timeout = NaN', [P('state_timeout', math.nan)], True, 'range'),
    ('reference_timeout = -5', [P('reference_timeout', -5.0)], False, 'range'),
    ('kp = 1e300', [P('joint1.kp', 1e300)], True, 'range'),
    ('kp = inf', [P('joint1.kp', math.inf)], True, 'range'),
    ('nominal_inertia = 0', [P('joint2.nominal_inertia', 0.0)], True, 'range'),
    ('undeclared parameter', [P('joint3.kp', 1.0)], True, 'joint3.kp'),
    ('undeclared parameter, SetParameters', [P('bogus', 1.0)], False, 'bogus'),
    ('fixed rate_hz', [P('rate_hz', 100.0)], True, 'rate_hz is fixed after start-up'),
    ('fixed torque_limit', [P('joint1.torque_limit', 1.0)], False, 'fixed after start-up'),
    ('fixed realtime_priority', [P('realtime_priority', 50)], False, 'fixed after start-up'),
    ('string realtime_priority (the type is checked first)', [P('realtime_priority', 'high')],
     True, 'type'),
    ('fixed joints', [P('joints', ['joint1'])], False, 'joints is fixed'),
    ('fixed profiles, one dropped', [P('profiles', ['optimal'])], True, 'profiles is fixed'),
    ("fixed, rclpy's own", [P('start_type_description_service', False)], False,
     'start_type_description_service is fixed'),
    # names: printable, non-empty, declared; checked before any other work (a NUL in a name
    # never reaches the node: rosidl's C strings end the name there, in the sender's
    # serialisation and in the receiver's; dob_controller.changes refuses it anyway)
    ('empty name', [P('', 1.0)], True, "parameter name ''"),
    ('empty name, SetParameters', [P('', 1.0)], False, "parameter name ''"),
    ('tab in a name', [P('joint1.kp\tzzz', 5.0)], True, 'printable'),
    ('newline in a name', [P('joint1.kp\n', 5.0)], False, 'printable'),
    ('300-character name', [P('x' * 300, 5.0)], True, 'printable'),
    ('undeclared name beside a valid one, atomic', [P('joint1.kp', 10.0), P('joint9.kd', 1.0)],
     True, 'joint9.kd'),
    # sizes: checked before any other work (never factored)
    ('10000-coefficient pair', [P('joint1.q_num', [1.0] * 10000),
                                P('joint1.q_den', [1.0] * 10001)], True, 'an array of 10000'),
    ('2000-coefficient half, SetParameters', [P('joint1.q_den', [1.0] * 2000)], False,
     'an array of 2000'),
    ('2000-coefficient profile half', [P('profile.binomial.joint2.q_num', [1.0] * 2000)], True,
     'an array of 2000'),
    ('40-coefficient pair (within the array bound, over the order bound)', [
        P('joint1.q_num', [1.0] * 39), P('joint1.q_den', [1.0] * 40)], True, 'at most 21'),
    ('5000-character description', [P('profile.optimal.description', 'x' * 5000)], False,
     'a string of 5000'),
    ('1000 profile names', [P('profiles', [f'p{i}' for i in range(1000)])], True,
     'an array of 1000'),
    ('5000-character reference type', [P('joint1.reference.type', 's' * 5000)], True,
     'a string of 5000'),
    # switch_at: a stamp time [s], never negative or NaN
    ('switch_at = -1', [P('switch_at', -1.0)], True, 'range'),
    ('switch_at = NaN', [P('switch_at', math.nan)], False, 'range'),
    ('string switch_at', [P('switch_at', 'now')], True, 'type'),
    ('switch_at = 1e300', [P('switch_at', 1e300)], True, 'range'),
    ('unknown profile', [P('active_profile', 'nonexistent')], True, 'not in profiles'),
    ('integer active_profile', [P('active_profile', 5)], True, 'type'),
    ('string dob_enabled', [P('dob_enabled', 'yes')], True, 'type'),
    ('unknown reference type', [P('joint1.reference.type', 'square')], True,
     'one of hold|step|sine'),
    ('negative reference frequency', [P('joint2.reference.frequency', -1.0)], True, 'range'),
    ('valid kp with a string filter, atomic', [P('joint1.kp', 10.0),
                                               P('joint1.q_num', 'abc')], True, 'type'),
    ('valid gain with a NaN gain, atomic', [P('joint1.kp', 10.0), P('joint2.kd', math.nan)],
     True, 'range'),
    ('live filter half that breaks DC gain, both halves set', [
        P('joint1.q_num', [8.2, 28.8476, 24.0]), P('joint1.q_den', Q_OPT1[1])], True,
     'dc gain'),
]


def test_bad_parameter_requests_are_refused_and_change_nothing(rig):
    r = rig()
    r.wait_ready()
    assert r.send_good(), r.ctl.log()
    before = r.snapshot()
    swaps = r.last_state().filter_swaps
    for label, params, atomic, words in BAD_REQUESTS:
        TALLY['tried'] += 1
        results = [r.set_atomically(params)] if atomic else r.set_each(params)
        for res in results:
            assert not res.successful, (label, res.reason)
            assert words.lower() in res.reason.lower(), (label, res.reason)
        TALLY['refused'] += 1
        assert r.ctl.alive(), (label, r.ctl.log())
        assert r.snapshot() == before, label
        assert r.send_good(5), (label, r.ctl.log())
    state = r.last_state()
    assert state.filter_swaps == swaps and state.active_profile == 'optimal'
    assert r.ctl.stop() == 0
    print(f'\nparameter requests: {len(BAD_REQUESTS)} tried, all refused, 0 crashes')


def test_a_flood_of_requests_is_answered_every_one_and_the_loop_goes_on(rig):
    """500 requests sent at once (good and bad, both services): each gets its answer.

    The client reads its answers through a queue as deep as the services' own
    (``qos_profile_parameters``, 1000): with rclpy's default client queue (10), a client that
    sends faster than it reads loses its own answers - not the node's doing.
    """
    r = rig()
    r.wait_ready()
    assert r.send_good()
    before = r.snapshot()
    client = AsyncParameterClient(r.node, '/dob_controller', qos_profile=qos_profile_parameters)
    assert client.wait_for_services(30.0)
    futures = []
    for i in range(500):
        if i % 5 == 4:
            futures.append(('bad', client.set_parameters_atomically([P('', float(i))])))
        else:
            futures.append(('good', client.set_parameters(
                [P('active_profile', ('binomial', 'optimal')[i % 2])])))
    for _ in range(10):                 # the loop keeps answering states meanwhile
        assert r.send_good(2), r.ctl.log()
    assert r.spin(300.0, lambda: all(f.done() for _, f in futures)), \
        sum(f.done() for _, f in futures)
    for kind, f in futures:
        res = f.result()
        if kind == 'bad':
            assert not res.result.successful and "parameter name ''" in res.result.reason
        else:
            assert all(x.successful for x in res.results), res.results
    TALLY['tried'] += 1
    TALLY['refused'] += 1
    assert r.send_good(), r.ctl.log()
    after = r.snapshot()
    assert after['active_profile'] == 'binomial'        # the last good request: i = 498
    assert {k: v for k, v in after.items() if not k.startswith(('active_profile', 'joint'))} \
        == {k: v for k, v in before.items() if not k.startswith(('active_profile', 'joint'))}
    assert r.last_state().active_profile == 'binomial'
    assert r.ctl.stop() == 0


def test_staged_half_filter_is_not_live_and_completes(rig):
    """A single half that breaks the pair is staged (accepted, not live); its pair completes it."""
    r = rig()
    r.wait_ready()
    assert r.send_good()
    swaps = r.last_state().filter_swaps
    num, den = [2.0, 1.0], [1.0, 2.0, 1.0]        # (2s + 1)/(s + 1)^2
    res = r.set_atomically([P('joint1.q_num', num)])
    assert res.successful, res.reason   # (rclpy drops the reason of a successful set)
    state = r.last_state()
    assert state.filter_swaps == swaps and 'joint1' in state.staged_filters
    assert state.active_profile == 'custom'
    res = r.set_atomically([P('joint1.q_den', den)])
    assert res.successful, res.reason
    state = r.last_state()
    assert state.filter_swaps == swaps + 1 and 'joint1' not in state.staged_filters
    # back to the profile: one swap, everything consistent again
    assert r.set_atomically([P('active_profile', 'optimal')]).successful
    state = r.last_state()
    assert state.filter_swaps == swaps + 2 and list(state.staged_filters) == []
    assert r.ctl.stop() == 0


def test_a_swap_burst_is_logged_once_a_second_and_the_last_profile_is_live(rig):
    """40 profile swaps as fast as a tool sends them: at most a line a second, none lost."""
    r = rig()
    r.wait_ready()
    assert r.send_good()
    t0 = time.monotonic()
    names = ('binomial', 'optimal')
    for i in range(40):                             # each one a change of profile
        res = r.set_atomically([P('active_profile', names[i % 2])])
        assert res.successful, res.reason
    r.spin(1.1)
    res = r.set_atomically([P('active_profile', 'binomial')])     # change 41
    assert res.successful, res.reason
    elapsed = time.monotonic() - t0
    state = r.last_state()
    assert state.active_profile == 'binomial' and list(state.staged_filters) == []
    lines = [ln for ln in r.ctl.log().splitlines() if 'filters now' in ln]
    assert 2 <= len(lines) <= elapsed + 2, lines
    unsaid = [int(re.search(r'; (\d+) more change', ln).group(1)) if 'more change' in ln else 0
              for ln in lines]
    # every change is a line or counted in the next one; the last line names the last profile
    assert len(lines) + sum(unsaid) == 41, lines
    assert "profile 'binomial'" in lines[-1] and unsaid[-1] > 0, lines
    assert r.ctl.stop() == 0


def _refusals(r):
    s = r.last_state()
    return s.states_refused, s.references_refused, s.last_refusal


def _wait_count(r, which, above, timeout=30.0):
    """Poll the refusal counts (one good state each time) until count ``which`` > above."""
    got = r.spin(0.0, lambda: _refusals(r)[which] > above)
    deadline = 20
    while not got and deadline:
        deadline -= 1
        r.spin(0.2)
        got = _refusals(r)[which] > above
    return got


def test_bad_topic_messages_are_refused_counted_and_throttled(rig):
    r = rig(args=['-p', 'state_timeout:=2.0'])
    r.wait_ready()
    assert r.send_good(), r.ctl.log()
    cases = [
        ('NaN link angle', dict(position=[math.nan, 0.0]), 'non-finite'),
        ('1e300 link velocity', dict(velocity=[1e300, 0.0]), 'implausible'),
        ('state without joint2', dict(names=['joint1'], position=[0.0], velocity=[0.0],
                                      effort=[0.0]), 'missing'),
        ('velocity array too short', dict(velocity=[0.0]), 'too short'),
        ('inf link angle', dict(position=[0.0, -math.inf]), 'non-finite'),
    ]
    for label, kwargs, words in cases:
        TALLY['tried'] += 1
        n0, _, _ = _refusals(r)
        ns = r.next_ns()
        names = kwargs.pop('names', NAMES)
        r.publish_state(ns, names=names, **kwargs)
        assert _wait_count(r, 0, n0), label
        assert not r.answered(ns), label
        assert words in _refusals(r)[2], (label, _refusals(r)[2])
        TALLY['refused'] += 1
        assert r.send_good(5), (label, r.ctl.log())
    # motor half whose arrays do not match its names
    TALLY['tried'] += 1
    n0 = _refusals(r)[0]
    r.pub_m.publish(JointState(header=Header(stamp=stamp(r.next_ns())), name=NAMES,
                               position=[0.0], velocity=[0.0, 0.0]))
    assert _wait_count(r, 0, n0)
    assert 'motor_states' in _refusals(r)[2]
    TALLY['refused'] += 1
    # a state older than the accepted stream while it goes on
    TALLY['tried'] += 1
    n0 = _refusals(r)[0]
    old = (r.k - 100) * 10**9 // 500
    r.publish_state(old)
    assert _wait_count(r, 0, n0)
    assert not r.answered(old) and 'accepted stream' in _refusals(r)[2]
    TALLY['refused'] += 1
    # references: out of range, NaN velocity, wrong velocity length, missing joint
    refs = [
        ('reference 1e6 rad', JointState(name=NAMES, position=[1e6, 0.0]), 'must lie'),
        ('reference NaN velocity', JointState(name=NAMES, position=[0.0, 0.0],
                                              velocity=[math.nan, 0.0]), 'must lie'),
        ('reference velocity length', JointState(name=NAMES, position=[0.0, 0.0],
                                                 velocity=[0.0]), 'must match'),
        ('reference without joint2', JointState(name=['joint1'], position=[0.0]), 'missing'),
        ('reference NaN angle', JointState(name=NAMES, position=[math.nan, 0.0]), 'must lie'),
    ]
    for label, msg, words in refs:
        TALLY['tried'] += 1
        _, m0, _ = _refusals(r)
        r.pub_ref.publish(msg)
        assert _wait_count(r, 1, m0), label
        assert words in _refusals(r)[2], (label, _refusals(r)[2])
        TALLY['refused'] += 1
    # the override never took: the reference is still the parameter sine (|r| <= 1 rad)
    assert all(abs(j.reference) <= 1.0 for j in r.last_state().joints)
    # a flood of 2000 invalid references: counted, a handful of log lines
    TALLY['tried'] += 1
    _, m0, _ = _refusals(r)
    lines0 = r.ctl.log().count('reference refused')
    for _ in range(2000):
        r.pub_ref.publish(JointState(name=NAMES, position=[math.inf, 0.0]))
        r.executor.spin_once(timeout_sec=0)
    # (the subscription keeps 10 messages: under a flood some never reach the callback)
    assert _wait_count(r, 1, m0 + 200), _refusals(r)
    r.spin(1.0)
    assert r.ctl.log().count('reference refused') - lines0 < 20
    TALLY['refused'] += 1
    assert r.send_good(5) and r.ctl.alive()
    assert r.ctl.stop() == 0


def test_future_stamp_burst_does_not_latch(rig):
    """20 states stamped 1e6 s ahead are refused; the real stream goes on being answered."""
    r = rig()
    r.wait_ready()
    assert r.send_good()
    TALLY['tried'] += 1
    far = 10**15
    for i in range(20):
        r.publish_state(far + i * 2_000_000)
    assert r.send_good(50), r.ctl.log()
    assert not any(a[0] >= far for a in r.answers)
    TALLY['refused'] += 1
    # the same burst while no real stream runs: followed, then the real (older) stream is
    # taken back once the burst has been silent for state_timeout
    r.spin(0.5)
    for i in range(20):
        r.publish_state(far + i * 2_000_000)
        r.spin(0.002)
    assert r.send_good(100, timeout=30.0), r.ctl.log()
    assert r.ctl.stop() == 0


@pytest.mark.parametrize('args, words', [
    (['-p', 'state_timeout:=-1.0'], 'state_timeout'),
    (['-p', 'reference_timeout:=-5.0'], 'reference_timeout'),
    (['-p', 'state_timeout:=abc'], 'state_timeout'),
    (['-p', 'joint1.kp:=5'], 'decimal point'),
    (['-p', "active_profile:=''", '-p', 'joint1.q_num:=[1.0e9]', '-p',
      'joint1.q_den:=[1.0, 1.0e9]'], 'faster than the control rate'),
    (['-p', 'joints:=[joint1, joint1]'], 'unique'),
    (['-p', 'active_profile:=nonexistent'], 'not in profiles'),
    (['-p', 'realtime_priority:=100'], 'realtime_priority'),
    (['-p', 'realtime_priority:=-1'], 'realtime_priority'),
    (['-p', 'realtime_priority:=high'], 'realtime_priority'),
    (['-p', 'realtime_priority:=2.5'], 'realtime_priority'),
    (['-p', 'realtime_priority:=.nan'], 'realtime_priority'),
    (['-p', 'switch_at:=-1.0'], 'switch_at'),
    (['-p', 'switch_at:=soon'], 'switch_at'),
])
def test_startup_refusals_are_one_clear_error(args, words):
    TALLY['tried'] += 1
    proc = NodeProcess(controller_argv(PAPER_PARAMS, args), name='controller')
    try:
        proc.proc.wait(60.0)
    except subprocess.TimeoutExpired:
        pytest.fail(f'controller started with {args}: ' + proc.log())
    log = proc.log()
    assert proc.proc.returncode != 0, log
    assert words in log and 'Traceback' not in log, log
    TALLY['refused'] += 1


SET_PROFILE_BAD = [
    (['--params-file', '/nonexistent/x.yaml'], 2, 'cannot read'),
    (['--params-file', '{bad}'], 2, 'not valid YAML'),
    (['--params-file', '{noparams}'], 2, 'ros__parameters'),
    (['--params-file', '{othernode}'], 2, 'no parameters for /dob_controller'),
    (['--timeout', '-1', '--profile', 'optimal'], 2, 'must be a finite number'),
    (['--at-time', 'nan', '--profile', 'optimal'], 2, 'finite time'),
    (['--profile'], 2, 'expected one argument'),
]


def test_set_profile_bad_arguments_and_files(tmp_path):
    files = {'bad': tmp_path / 'bad.yaml', 'noparams': tmp_path / 'noparams.yaml',
             'othernode': tmp_path / 'other.yaml'}
    files['bad'].write_text('/**: {ros__parameters: [unclosed\n')
    files['noparams'].write_text('/**:\n  joints: [joint1]\n')
    files['othernode'].write_text('/flexible_arm_sim:\n  ros__parameters:\n    payload: 1.0\n')
    exe = installed_executable('dob_tools', 'set_profile')
    for argv, status, words in SET_PROFILE_BAD:
        TALLY['tried'] += 1
        argv = [a.format(**{k: str(v) for k, v in files.items()}) for a in argv]
        res = subprocess.run([exe] + argv + ['--timeout', '5'] if '--timeout' not in argv
                             else [exe] + argv, capture_output=True, text=True, timeout=120,
                             env=ros_env())
        out = res.stdout + res.stderr
        assert res.returncode == status, (argv, out)
        assert words in out and 'Traceback' not in out, (argv, out)
        assert len(res.stderr.strip().splitlines()) <= 2, (argv, out)
        TALLY['refused'] += 1


def test_set_profile_refusals_from_a_running_controller(rig, tmp_path):
    r = rig()
    r.wait_ready()
    exe = installed_executable('dob_tools', 'set_profile')
    before = r.snapshot()
    joints = tmp_path / 'joints.yaml'
    joints.write_text('/dob_controller:\n  ros__parameters:\n    joints: [a, b]\n'
                      '    joint1:\n      kp: 10.0\n')
    undeclared = tmp_path / 'undeclared.yaml'
    undeclared.write_text('/**:\n  ros__parameters:\n    joint7:\n      kp: 10.0\n')
    for argv, words in ((['--profile', 'nonexistent'], 'not in profiles'),
                        (['--params-file', str(joints)], 'joints is fixed after start-up'),
                        (['--params-file', str(undeclared)], 'joint7.kp')):
        TALLY['tried'] += 1
        res = subprocess.run([exe] + argv, capture_output=True, text=True, timeout=120,
                             env=ros_env())
        out = res.stdout + res.stderr
        assert res.returncode == 1 and words in out and 'Traceback' not in out, (argv, out)
        assert r.snapshot() == before and r.ctl.alive()
        TALLY['refused'] += 1
    assert r.ctl.stop() == 0


def test_simulator_killed_and_restarted_controller_resumes(rig):
    """Lockstep with use_sim_time: the watchdog fires on the steady clock; a restart resumes."""
    sim_argv = [installed_executable('flexible_arm_sim', 'sim_node'), '--ros-args',
                '-p', 'timing_mode:=lockstep', '-p', 'rate_hz:=500.0',
                '-p', 'lockstep_timeout:=10.0']
    sim = NodeProcess(sim_argv, name='sim')
    r = rig(args=['-p', 'use_sim_time:=true'])
    r.wait_ready()
    assert r.spin(60.0, lambda: r.states and
                  r.states[-1].header.stamp.sec >= 1), r.ctl.log() + sim.log()
    os.kill(sim.pid, signal.SIGKILL)
    sim.proc.wait(10.0)
    assert r.spin(30.0, lambda: 'no joint states' in r.ctl.log()), r.ctl.log()
    restarts = r.states[-1].restarts
    sim2 = NodeProcess(sim_argv, name='sim2')
    # the new simulator's clock starts again at 0: the controller follows it and goes on
    assert r.spin(60.0, lambda: r.states and r.states[-1].restarts > restarts
                  and r.states[-1].header.stamp.sec >= 1), r.ctl.log() + sim2.log()
    err = max(abs(j.error) for j in r.states[-1].joints)
    assert err < 0.5, err
    assert r.ctl.stop() == 0 and sim2.stop() == 0


def test_a_rogue_peer_can_neither_reset_nor_stall_the_loop(rig):
    """One outlier state does not restart the observers; a too-close stamp costs nothing."""
    r = rig()
    r.wait_ready()
    assert r.send_good()
    base = r.last_state()
    restarts, refused = base.restarts, base.states_refused
    # the stream pauses (longer than state_timeout), then one state stamped 0 arrives - from
    # a second publisher, as a rogue peer would send it - and the stream goes on where it was
    r.spin(0.5)
    rogue = r.node.create_publisher(JointState, 'joint_states', 10)
    rogue_m = r.node.create_publisher(JointState, 'motor_states', 10)
    header = Header(stamp=stamp(0))
    names = list(NAMES)
    rogue_m.publish(JointState(header=header, name=names, position=[0.0] * 2,
                               velocity=[0.0] * 2))
    rogue.publish(JointState(header=header, name=names, position=[0.0] * 2,
                             velocity=[0.0] * 2, effort=[0.0] * 2))
    assert r.spin(30.0, lambda: r.answered(0)), r.ctl.log()       # answered, tentatively
    state = r.last_state()                    # the accepted stream goes on: the outlier undone
    assert state.restarts == restarts, (state.restarts, restarts, r.ctl.log())
    assert state.states_refused == refused + 1 and 'outlier' in state.last_refusal
    # a state 1 ns after the accepted one is refused; the stream goes on unharmed
    ns = r.k * PERIOD_NS
    r.publish_state(ns + 1)
    state = r.last_state()
    assert state.states_refused == refused + 2 and 'half a control period' in state.last_refusal
    assert not r.answered(ns + 1) and state.restarts == restarts
    # the second publisher of joint_states is reported
    assert r.spin(30.0, lambda: r.states and r.states[-1].state_publishers >= 2) or \
        r.last_state().state_publishers >= 2, r.ctl.log()
    TALLY['tried'] += 3
    TALLY['refused'] += 3
    # a real restart (the stream itself starts again at 0) is still followed
    r.spin(0.5)
    r.k = 0
    assert r.send_good(5), r.ctl.log()
    assert r.last_state().restarts == restarts + 1
    assert r.ctl.stop() == 0


NODE_FILES = [('dob_controller', 'controller_node', '--params-file'),
              ('flexible_arm_sim', 'sim_node', '--params-file'),
              ('flexible_arm_sim', 'command_echo', '--params-file'),
              ('flexible_arm_sim', 'sim_node', 'arm_config')]
NODE_FILE_KINDS = {'fifo': 'a FIFO', 'directory': 'a directory', 'random bytes': 'not a text file',
                   'empty': 'expected a mapping', 'missing': 'no such file'}


@pytest.mark.parametrize('kind', list(NODE_FILE_KINDS))
@pytest.mark.parametrize('package, executable, argument', NODE_FILES,
                         ids=[f'{e} {a}' for _, e, a in NODE_FILES])
def test_a_node_file_that_cannot_be_read_is_refused_at_once(tmp_path, package, executable,
                                                            argument, kind):
    """A FIFO (rcl would block on it for good), a directory, random bytes, an empty file (rcl
    would start without a word) or a missing file: one line naming it, status 2, no node."""
    path = tmp_path / 'file.yaml'
    if kind == 'fifo':
        os.mkfifo(path)
    elif kind == 'directory':
        path.mkdir()
    elif kind == 'random bytes':
        path.write_bytes(random.Random(23).randbytes(4096))
    elif kind == 'empty':
        path.write_bytes(b'')
    words = NODE_FILE_KINDS[kind]
    if argument == 'arm_config' and kind == 'empty':
        words = 'top level must be a mapping'
    args = ['--params-file', str(path)] if argument == '--params-file' else \
        ['-p', f'arm_config:={path}']
    TALLY['tried'] += 1
    proc = NodeProcess([installed_executable(package, executable), '--ros-args'] + args,
                       name=executable)
    try:
        proc.proc.wait(60.0)
    except subprocess.TimeoutExpired:
        pytest.fail(f'{executable} blocked on {path}: ' + proc.log())
    log = proc.log()
    assert proc.proc.returncode == 2 and words in log and str(path) in log, log
    assert 'Traceback' not in log and len(log.strip().splitlines()) == 1, log
    TALLY['refused'] += 1


def test_zz_tally():
    """Print the counts of this module (inputs tried, refused, crashes)."""
    print(f"\nfault suite: {TALLY['tried']} bad inputs tried, {TALLY['refused']} refused, "
          f"{TALLY['crashes']} crashes")
    assert TALLY['crashes'] == 0
