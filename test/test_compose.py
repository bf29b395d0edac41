"""The container ``compose``: refusals in one line, nothing left running; signals end all nodes.

The installed ``compose`` runs the recorder, the controller and the simulator (the classes that
``ros2 run`` runs) in one process, with LOCALHOST discovery and this test's ROS domain; the bag
is read back with rosbags (an independent reader).
"""

import os
import re
import signal
import subprocess

import pytest
from ros_harness import installed_executable, NodeProcess, ros_env, wait_for, WORKSPACE
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores

pytestmark = pytest.mark.ros

PARAMS = os.path.join(WORKSPACE, 'src', 'dob_controller', 'config', 'paper_dob.yaml')
RECORDER = 'dob_tools.bag.recorder:RecorderNode'
CONTROLLER = 'dob_controller.controller_node:ControllerNode'
SIMULATOR = 'flexible_arm_sim.sim_node:SimNode'
RATE = 500


def loop_nodes(bag, controller=(), simulator=()):
    """``compose`` arguments: recorder, controller, lockstep simulator."""
    return ([RECORDER, '--ros-args', '-p', f'output:={bag}', '-p', 'progress_period:=0.2',
             '--', CONTROLLER, '--ros-args', '--params-file', PARAMS, '-p',
             f'rate_hz:={RATE}.0', *controller,
             '--', SIMULATOR, '--ros-args', '-p', 'timing_mode:=lockstep', '-p',
             f'rate_hz:={RATE}.0', '-p', 'lockstep_timeout:=5.0', *simulator])


def compose(args, timeout=120):
    """Run ``compose`` to its end in its own session; return (result, process group gone)."""
    proc = subprocess.Popen([installed_executable('dob_tools', 'compose'), *args],
                            env=ros_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err, group_gone(proc.pid)


def group_gone(pgid):
    """Return True when no process of the group ``pgid`` is left (nothing left running)."""
    def gone():
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        return False
    return wait_for(gone, 10.0)


def stamps(bag, topic):
    """Header stamps [ns] of every message of ``topic``, read with rosbags."""
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        msgs = [store.deserialize_cdr(raw, c.msgtype)
                for c, _, raw in reader.messages(connections=conns)]
    return [(m.header.stamp if hasattr(m, 'header') else m.clock).sec * 10**9
            + (m.header.stamp if hasattr(m, 'header') else m.clock).nanosec for m in msgs]


@pytest.mark.parametrize('target, words', [
    ('flexible_arm_sim.sim_node:NoSuchNode', 'has no NoSuchNode'),
    ('no_such_package.node:Node', 'cannot import no_such_package.node'),
    ('not a target', 'expected package.module:Class'),
])
def test_an_unknown_class_is_refused_in_one_line(target, words):
    code, out, err, gone = compose([SIMULATOR, '--', target])
    assert code == 2, out + err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('compose: ') and words in lines[0], err
    assert gone


def test_a_bad_parameter_of_one_node_is_refused_in_one_line_and_nothing_runs(tmp_path):
    bag = tmp_path / 'bag'
    code, out, err, gone = compose(loop_nodes(bag, controller=('-p', 'joint1.kp:=-1.0')))
    assert code == 2, out + err
    # besides the log records of the recorder that was built before the controller
    lines = [line for line in err.strip().splitlines() if not line.startswith('[')]
    assert len(lines) == 1, err
    assert lines[0].startswith(f'compose: {CONTROLLER}: ') and 'kp' in lines[0], err
    assert 'Traceback' not in out + err
    assert gone                                     # the recorder built before it ended too
    assert 'closed' in out                          # ... and closed its bag
    with Reader(bag) as reader:                     # complete: rosbags opens it
        assert reader.message_count >= 0


@pytest.mark.slow
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_a_signal_ends_every_node_with_status_0_and_a_complete_bag(tmp_path, sig):
    bag = tmp_path / 'bag'
    proc = NodeProcess([installed_executable('dob_tools', 'compose'), *loop_nodes(bag)],
                       name='compose')

    def recorded():             # the fewest recorded of the loop's topics (each is subscribed
        counts = [re.findall(rf'{t} (\d+) \(', proc.log())     # as it is discovered)
                  for t in ('/joint_states', '/motor_states', '/clock')]
        return min(int(c[-1]) if c else 0 for c in counts)
    assert wait_for(lambda: recorded() >= 2 * RATE or not proc.alive(), 120.0), proc.log()
    assert proc.alive(), proc.log()                 # the loop runs when the signal comes
    assert proc.stop(sig, timeout=30.0) == 0, proc.log()
    log = proc.log()
    assert 'Traceback' not in log and 'rror' not in log, log
    assert group_gone(proc.pid)
    closed = re.search(r'closed .*: (\d+) messages, 0 lost', log)
    assert closed, log
    with Reader(bag) as reader:                     # complete: rosbags opens every message
        assert sum(1 for _ in reader.messages()) == int(closed.group(1))
    # the loop ran in lockstep to the end and lost nothing: consecutive states, one per step
    for topic in ('/joint_states', '/motor_states', '/clock'):
        got = stamps(bag, topic)
        assert len(got) >= 2 * RATE, topic
        step = 10**9 // RATE
        assert all(b - a == step for a, b in zip(got, got[1:])), topic
    # ... and every command answers a state of the simulator (the controller's stamps)
    commands = stamps(bag, '/effort_command')
    assert commands and set(commands) <= set(stamps(bag, '/clock'))
