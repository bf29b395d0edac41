"""``realtime_priority``: the controller's threads on SCHED_FIFO, or a clear refusal (Linux).

The policies are read from ``/proc/<pid>/task`` of the controller process (what the kernel
schedules), and the loop is checked to answer states in both cases. Whether this machine lets
a process take SCHED_FIFO is found out first, with a throwaway child; the refused case is made
by dropping CAP_SYS_NICE with ``capsh`` (and the rtprio limit 0) around the controller.
"""

import os
import resource
import shutil
import signal
import subprocess
import sys

from dob_common.scheduling import thread_policies
import pytest
from rclpy.parameter import Parameter

from helpers.controller_rig import controller_argv, PAPER_PARAMS
from helpers.proc_tree import parameter_process
from ros_harness import NodeProcess, wait_for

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


def test_realtime_priority_puts_the_loop_on_fifo_and_the_services_one_below(rig):
    if not _fifo_permitted():
        pytest.skip('this machine refuses SCHED_FIFO to this user (the refusal is tested '
                    'below)')
    r = rig(args=['-p', f'realtime_priority:={PRIORITY}'])
    policies = _policies_when_ready(r)
    log = r.ctl.log()
    assert f'SCHED_FIFO priority {PRIORITY}' in log, log
    assert policies[r.ctl.pid] == (os.SCHED_FIFO, PRIORITY), policies     # the control thread
    assert all(p == os.SCHED_FIFO for p, _ in policies.values()), policies
    below = [t for t, (_, prio) in policies.items() if prio == PRIORITY - 1]
    assert len(below) == 1, policies        # the thread taking accepted changes, one below
    assert sorted({prio for _, prio in policies.values()}) == [PRIORITY - 1, PRIORITY]
    # the parameter process stays on the default scheduler: its work never preempts the loop
    child = parameter_process(r.ctl.pid)
    assert len(child) == 1 and all(p == os.SCHED_OTHER for p, _ in
                                   thread_policies(child[0]).values()), child
    # the services still answer: a swap is accepted and goes live
    res = r.set_atomically([Parameter('active_profile', value='binomial')])
    assert res.successful, res.reason
    assert r.last_state().active_profile == 'binomial'
    # a replacement child (started from the FIFO thread) is on the default scheduler too, and
    # that thread is back one below
    os.kill(child[0], signal.SIGKILL)
    assert wait_for(lambda: 'offered again' in r.ctl.log(), 60.0), r.ctl.log()
    again = [k for k in parameter_process(r.ctl.pid) if k != child[0]]
    assert len(again) == 1 and all(p == os.SCHED_OTHER for p, _ in
                                   thread_policies(again[0]).values()), again
    now = thread_policies(r.ctl.pid)
    assert set(now.values()) == set(policies.values()), now
    assert [t for t, (_, prio) in now.items() if prio == PRIORITY - 1] == below, now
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
