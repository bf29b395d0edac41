"""``realtime_priority``: the controller's threads on SCHED_FIFO, or a clear refusal (Linux).

The policies are read from ``/proc/<pid>/task`` of the controller process (what the kernel
schedules), and the loop is checked to answer states in both cases. Whether this machine lets
a process take SCHED_FIFO is found out first, with a throwaway child; the refused case is made
by dropping CAP_SYS_NICE with ``capsh`` (and the rtprio limit 0) around the controller.
"""

import os
import resource
import shutil
import subprocess
import sys

from dob_common.scheduling import thread_policies
import pytest
from rclpy.parameter import Parameter

from helpers.controller_rig import controller_argv, PAPER_PARAMS
from ros_harness import NodeProcess

pytestmark = [pytest.mark.ros,
              pytest.mark.skipif(not hasattr(os, 'sched_setscheduler'),
                                 reason='SCHED_FIFO is Linux only')]
PRIORITY = 10


def _fifo_permitted():
    probe = subprocess.run([sys.executable, '-c', 'import os; os.sched_setscheduler('
                            f'0, os.SCHED_FIFO, os.sched_param({PRIORITY}))'],
                           capture_output=True, timeout=60)
    return probe.returncode == 0


def _policies_when_ready(r):
    r.wait_ready()
    assert r.send_good(), r.ctl.log()
    return thread_policies(r.ctl.pid)


def test_realtime_priority_puts_every_thread_of_the_controller_on_fifo(rig):
    if not _fifo_permitted():
        pytest.skip('this machine refuses SCHED_FIFO to this user (the refusal is tested '
                    'below)')
    r = rig(args=['-p', f'realtime_priority:={PRIORITY}'])
    policies = _policies_when_ready(r)
    assert policies[r.ctl.pid] == (os.SCHED_FIFO, PRIORITY), policies     # the control thread
    assert set(policies.values()) == {(os.SCHED_FIFO, PRIORITY)}, policies
    # the parameter services (rclpy's, in the loop's executor) answer: a swap goes live
    res = r.set_atomically([Parameter('active_profile', value='binomial')])
    assert res.successful, res.reason
    assert r.last_state().active_profile == 'binomial'
    assert set(thread_policies(r.ctl.pid).values()) == {(os.SCHED_FIFO, PRIORITY)}
    assert r.ctl.stop() == 0


@pytest.mark.skipif(shutil.which('capsh') is None, reason='needs capsh (libcap2-bin)')
def test_realtime_priority_refused_by_the_system_runs_on_the_default_scheduler(rig):
    if resource.getrlimit(resource.RLIMIT_RTPRIO)[0] >= PRIORITY:
        pytest.skip('the rtprio limit of this user allows SCHED_FIFO without CAP_SYS_NICE')
    r = rig(start=False)
    argv = ['capsh', '--drop=cap_sys_nice', '--', '-c', 'exec "$0" "$@"'] + \
        controller_argv(PAPER_PARAMS, ['-p', f'realtime_priority:={PRIORITY}'])
    r.ctl = NodeProcess(argv, name='controller')
    policies = _policies_when_ready(r)
    log = r.ctl.log()
    assert f'realtime_priority {PRIORITY} refused by the system' in log, log
    assert 'running on the default scheduler' in log and 'Traceback' not in log, log
    assert all(p == os.SCHED_OTHER for p, _ in policies.values()), policies
    assert r.ctl.alive() and r.ctl.stop() == 0
