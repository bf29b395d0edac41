"""The controller's parameter services are answered by a child process.

``dob_controller.param_process``: the child holds a mirror of the controller's parameters,
validates every request with the controller's own callbacks and hands the accepted outcome to
the controller, so that no request shares the interpreter with the loop. Checked here through
the real services and the real process tree (``/proc``): the child exists, answers in the
controller's name (services and parameter events), makes what it accepts live from the next
cycle, ends with the controller (SIGINT, and SIGKILL of the controller), and is replaced, with
the values then in force, when it dies on its own.
"""

import os
import signal

import pytest
from rcl_interfaces.msg import ParameterEvent
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_parameter_events

from helpers.proc_tree import gone as _gone, parameter_process as _children
from ros_harness import wait_for

pytestmark = pytest.mark.ros


def test_a_child_answers_in_the_controllers_name_and_ends_with_it(rig):
    r = rig()
    events = []
    r.node.create_subscription(ParameterEvent, '/parameter_events', events.append,
                               qos_profile_parameter_events)
    r.wait_ready()
    assert r.send_good(), r.ctl.log()
    kids = _children(r.ctl.pid)
    assert len(kids) == 1, kids
    child = kids[0]
    assert os.getsid(child) == child                   # its own session: no terminal Ctrl-C
    assert os.sched_getscheduler(child) == os.SCHED_OTHER
    res = r.set_atomically([Parameter('active_profile', value='binomial')])
    assert res.successful, res.reason
    # answered "successful" only once the controller holds the outcome: live at once
    assert r.last_state().active_profile == 'binomial'
    assert r.snapshot()['active_profile'] == 'binomial'
    assert r.spin(20.0, lambda: any(
        e.node == '/dob_controller' and any(p.name == 'active_profile'
                                            for p in e.changed_parameters) for e in events))
    assert not [e.node for e in events if e.node != '/dob_controller']
    refused = r.set_atomically([Parameter('state_timeout', value=-1.0)])
    assert not refused.successful and 'state_timeout' in refused.reason
    assert r.snapshot()['state_timeout'] > 0
    assert r.ctl.stop() == 0
    assert wait_for(lambda: _gone(child), 20.0), 'the parameter process outlived the controller'


def test_the_child_ends_when_the_controller_is_killed(rig):
    r = rig()
    r.wait_ready()
    child = _children(r.ctl.pid)[0]
    os.kill(r.ctl.pid, signal.SIGKILL)
    r.ctl.proc.wait(20.0)
    assert wait_for(lambda: _gone(child), 20.0), 'the parameter process outlived a SIGKILL'


def test_a_dead_child_is_replaced_with_the_values_in_force(rig):
    r = rig()
    r.wait_ready()
    res = r.set_atomically([Parameter('active_profile', value='binomial')])
    assert res.successful, res.reason
    child = _children(r.ctl.pid)[0]
    os.kill(child, signal.SIGKILL)
    assert wait_for(lambda: 'ended unexpectedly' in r.ctl.log(), 20.0), r.ctl.log()
    assert wait_for(lambda: 'offered again' in r.ctl.log(), 60.0), r.ctl.log()
    assert [k for k in _children(r.ctl.pid) if k != child], r.ctl.log()
    assert r.send_good(), r.ctl.log()                  # the loop went on meanwhile
    # a request reaches the new child once the two have matched (the dead one's endpoints
    # may linger in the graph until its lease expires): ask again until answered
    values = None
    for _ in range(30):
        future = r.params.get_parameters(['active_profile'])
        if r.spin(2.0, future.done):
            values = future.result().values
            break
    assert values is not None, r.ctl.log()
    assert values[0].string_value == 'binomial'
    res = r.set_atomically([Parameter('active_profile', value='optimal')])
    assert res.successful, res.reason
    assert r.last_state().active_profile == 'optimal'
    assert r.ctl.stop() == 0
