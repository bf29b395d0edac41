"""SIGINT / SIGTERM end every node with status 0 at any moment, started the way users start them.

The nodes run as the installed executables (what ``ros2 run`` runs), in their own process
group, and are signalled by PID:

- at several moments after spawn (0.05, 0.3, 1.0 s: during the imports of rclpy, numpy and
  python-control, which take seconds on a loaded machine, and during construction) and once
  running;
- in the background of a non-interactive ``bash -c 'exe & wait'``, where SIGINT is inherited as
  ignored (the test checks that premise with ``sleep``), then SIGINT'd by PID;
- start-up refusals: one line naming the parameter, status 2, no traceback;
- ``set_profile`` (a command, not a node) ends at once with 128 + the signal number.

The nodes are the simulator, the controller and the recorder (all run by
``dob_common.spinning.run_node``), and the three in one process (``compose``).

Only a signal sent before the interpreter can run any Python code (the first ~30 ms) cannot be
honoured; the early moments therefore wait, besides the time after spawn, until the process has
installed its SIGTERM handler (read from ``/proc/<pid>/status``), which the entry points do as
their first statement. Exit deadlines are generous (the requirement is 2 s; the measured time
is in the failure message).
"""

import os
import re
import signal
import subprocess
import tempfile
import time

import pytest

from ros_harness import installed_executable, NodeProcess, ros_env, wait_for, WORKSPACE

pytestmark = pytest.mark.ros

CONTROLLER_PARAMS = os.path.join(WORKSPACE, 'src', 'dob_controller', 'config', 'paper_dob.yaml')
DEADLINE = 10.0          # generous bound on the exit after the signal [s] (target: 2 s)


NODES = ['sim_node', 'controller_node', 'recorder_node', 'compose']
MARKERS = {'sim_node': 'simulation of', 'controller_node': 'dob_controller',
           'recorder_node': 'recording to', 'compose': 'simulation of'}


def _argv(node):
    if node == 'compose':               # the three in one process (the simulator built last)
        bag = os.path.join(tempfile.mkdtemp(prefix='dob_signals_'), 'bag')
        return [installed_executable('dob_tools', 'compose'),
                'dob_tools.bag.recorder:RecorderNode', '--ros-args', '-p', f'output:={bag}',
                '--', 'dob_controller.controller_node:ControllerNode', '--ros-args',
                '--params-file', CONTROLLER_PARAMS,
                '--', 'flexible_arm_sim.sim_node:SimNode', '--ros-args',
                '-p', 'timing_mode:=lockstep']
    if node == 'sim_node':
        return [installed_executable('flexible_arm_sim', 'sim_node'), '--ros-args',
                '-p', 'timing_mode:=lockstep']
    if node == 'recorder_node':
        bag = os.path.join(tempfile.mkdtemp(prefix='dob_signals_'), 'bag')
        return [installed_executable('dob_tools', 'recorder_node'), '--ros-args',
                '-p', f'output:={bag}']
    return [installed_executable('dob_controller', 'controller_node'), '--ros-args',
            '--params-file', CONTROLLER_PARAMS]


def _handlers_first(node):
    """True when the installed executable installs its handlers before the slow imports."""
    path = _argv(node)[0]
    with open(path) as f:
        text = f.read()
    return 'EASY-INSTALL-ENTRY-SCRIPT' not in text and 'load_entry_point' not in text


def _caught(pid, sig):
    """Return True when ``pid`` has a handler for ``sig`` (SigCgt of /proc/<pid>/status)."""
    try:
        with open(f'/proc/{pid}/status') as f:
            for line in f:
                if line.startswith('SigCgt:'):
                    return bool(int(line.split()[1], 16) & (1 << (sig - 1)))
    except OSError:
        pass
    return False


def _signal_at(proc, sig, moment, spawned, wait_handler=True):
    """Send ``sig`` at ``moment`` s after spawn (and after the handler is in place)."""
    if wait_handler:
        assert wait_for(lambda: _caught(proc.pid, signal.SIGTERM) or not proc.alive(), 30.0,
                        period=0.002), proc.log()
    left = spawned + moment - time.monotonic()
    if left > 0:
        time.sleep(left)
    sent = time.monotonic()
    os.kill(proc.pid, sig)
    return sent


def _exit_after(proc, sent):
    try:
        proc.proc.wait(DEADLINE)
    except subprocess.TimeoutExpired:
        pytest.fail(f'{proc.name} still running {DEADLINE} s after the signal:\n{proc.log()}')
    return proc.proc.returncode, time.monotonic() - sent


@pytest.mark.parametrize('moment', [0.05, 0.3, 1.0])
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize('node', NODES)
def test_node_ends_on_a_signal_during_start_up(node, sig, moment):
    assert _handlers_first(node), f'{node} is a console script: it imports before main() runs'
    spawned = time.monotonic()
    proc = NodeProcess(_argv(node), name=node)
    sent = _signal_at(proc, sig, moment, spawned)
    rc, took = _exit_after(proc, sent)
    assert rc == 0, (rc, proc.log())
    assert took < DEADLINE and 'Traceback' not in proc.log(), proc.log()


@pytest.mark.parametrize('node', NODES)
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_node_ends_on_a_signal_once_its_handlers_are_in(node, sig):
    # covers the construction phase of the controller (its handlers come after its imports)
    spawned = time.monotonic()
    proc = NodeProcess(_argv(node), name=node)
    sent = _signal_at(proc, sig, 0.0, spawned)
    rc, took = _exit_after(proc, sent)
    assert rc == 0 and 'Traceback' not in proc.log(), (rc, proc.log())


@pytest.mark.parametrize('node', NODES)
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_running_node_ends_on_a_signal(node, sig):
    proc = NodeProcess(_argv(node), name=node)
    marker = MARKERS[node]
    assert wait_for(lambda: marker in proc.log() or not proc.alive(), 60.0), proc.log()
    time.sleep(0.5)                                   # spinning now
    assert proc.alive(), proc.log()
    sent = time.monotonic()
    os.kill(proc.pid, sig)
    rc, took = _exit_after(proc, sent)
    assert rc == 0 and 'Traceback' not in proc.log(), (rc, took, proc.log())


def _background(argv):
    """Start ``argv`` as ``bash -c 'exe & wait'``; return (bash process, node PID)."""
    script = ' '.join(f"'{a}'" for a in argv) + ' & echo "node pid $!"; wait $!'
    bash = NodeProcess(['bash', '-c', script], name='bash')
    assert wait_for(lambda: 'node pid' in bash.log(), 30.0), bash.log()
    pid = int(re.search(r'node pid (\d+)', bash.log()).group(1))
    return bash, pid


def test_background_of_a_non_interactive_shell_inherits_an_ignored_sigint():
    # the premise: bash starts background jobs of a script with SIGINT ignored
    bash, pid = _background(['sleep', '30'])

    def exec_done():                 # the forked child has become `sleep` (SIGINT set first)
        with open(f'/proc/{pid}/cmdline', 'rb') as f:
            return f.read().startswith(b'sleep')
    assert wait_for(exec_done, 10.0)
    os.kill(pid, signal.SIGINT)
    time.sleep(0.5)
    assert os.path.exists(f'/proc/{pid}') and bash.alive()       # sleep ignored it
    os.kill(pid, signal.SIGTERM)
    bash.proc.wait(10.0)


@pytest.mark.parametrize('node', NODES)
def test_node_in_the_background_of_a_shell_ends_on_sigint(node):
    bash, pid = _background(_argv(node))
    marker = MARKERS[node]
    assert wait_for(lambda: marker in bash.log() or not bash.alive(), 60.0), bash.log()
    assert bash.alive(), bash.log()
    os.kill(pid, signal.SIGINT)                   # by PID, as a script's `kill -INT $pid`
    try:
        bash.proc.wait(DEADLINE)                  # `wait $!` returns the node's status
    except subprocess.TimeoutExpired:
        os.kill(pid, signal.SIGTERM)
        pytest.fail(f'{node} ignored SIGINT in the background of a shell:\n{bash.log()}')
    assert bash.proc.returncode == 0, bash.log()


@pytest.mark.parametrize('node, args, name', [
    ('sim_node', ['-p', 'payload:=-5.0'], 'payload'),
    ('sim_node', ['-p', 'lockstep_timeout:=-1.0'], 'lockstep_timeout'),
    ('sim_node', ['-p', 'initial_positions:=[0.0]'], 'initial_positions'),
    ('sim_node', ['-p', 'payload'], 'payload'),                     # malformed --ros-args
    ('controller_node', ['-p', 'state_timeout:=abc'], 'state_timeout'),
    ('recorder_node', ['-p', 'depth:=0'], 'depth'),
])
def test_start_up_refusal_is_one_line_and_status_2(node, args, name):
    res = subprocess.run(_argv(node) + args, env=ros_env(), capture_output=True, text=True,
                         timeout=120)
    out = (res.stdout + res.stderr).strip()
    lines = [ln for ln in out.splitlines() if not ln.startswith('[ERROR] [') or 'rcl' not in ln]
    assert res.returncode == 2, out
    assert len(lines) == 1 and name in lines[0] and 'Traceback' not in out, out


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_set_profile_ends_at_once_on_a_signal_while_it_waits(sig):
    # nobody answers: set_profile waits up to --timeout for the controller's services
    proc = NodeProcess([installed_executable('dob_tools', 'set_profile'), '--profile', 'optimal',
                        '--node', '/nobody_here', '--timeout', '60'], name='set_profile')
    assert wait_for(lambda: _caught(proc.pid, signal.SIGTERM) or not proc.alive(), 30.0,
                    period=0.002), proc.log()
    time.sleep(1.5)                                   # in rclpy.init or the wait by now
    assert proc.alive(), proc.log()
    sent = time.monotonic()
    os.kill(proc.pid, sig)
    rc, took = _exit_after(proc, sent)
    # an interrupted command did not do its job: 128 + signal, one clean exit, no traceback
    assert rc == 128 + sig and 'Traceback' not in proc.log(), (rc, took, proc.log())
