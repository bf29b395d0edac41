"""LOCALHOST discovery of Fast DDS: many participants on one domain and one host meet.

Under ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` one might expect participants to find each
other only through the ports of participant ids 0..3 (Fast DDS's default initial peers), so that
five or more processes on one domain would not all meet. These tests try it with real
processes: nine at once, and new processes joining after the first ones (which held the low
participant ids) have ended. The
tests and the experiment runner still give each test / run a domain of its own - to keep other
people's processes on the same machine out, not because of a discovery limit.
"""

import os
import time

import pytest

from ros_harness import NodeProcess, wait_for

pytestmark = pytest.mark.ros

PEER = os.path.join(os.path.dirname(__file__), 'helpers', 'discovery_peer.py')


def _start(names, expected):
    return {n: NodeProcess.python(PEER, [n, str(expected), '60'], n) for n in names}


def _heard(proc):
    for line in proc.log().splitlines():
        if line.startswith('heard '):
            return line
    return None


def _assert_all_heard(procs, others):
    assert wait_for(lambda: all(_heard(p) for p in procs.values()), 120.0, period=0.2), \
        {n: p.log()[-300:] for n, p in procs.items()}
    for name, proc in procs.items():
        line = _heard(proc)
        want = sorted(o for o in others if o != name)
        assert line.startswith(f'heard {len(want)} of {len(want)}:'), f'{name}: {line}'
        for other in want:
            assert f"'{other}'" in line.split(';')[0], f'{name} did not hear {other}: {line}'


@pytest.mark.slow
def test_nine_processes_on_one_domain_all_meet():
    names = [f'peer{i}' for i in range(9)]
    _assert_all_heard(_start(names, len(names)), names)


@pytest.mark.slow
def test_late_processes_meet_after_the_first_ones_left():
    """The first four (participant ids 0..3) end; two survivors and three newcomers all meet."""
    first = _start([f'old{i}' for i in range(6)], 6)
    _assert_all_heard(first, list(first))
    for name in ('old0', 'old1', 'old2', 'old3'):
        assert first[name].stop() == 0
    time.sleep(1.0)
    survivors = {n: first[n] for n in ('old4', 'old5')}
    new = _start([f'new{i}' for i in range(3)], 5)
    _assert_all_heard(new, list(new) + list(survivors))
