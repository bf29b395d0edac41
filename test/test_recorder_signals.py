"""SIGINT / SIGTERM while 1 kHz traffic flows: exit 0, no traceback, every received message kept.

The recorder runs as its installed executable (also as a background job that inherited an
ignored SIGINT), a numbered publisher feeds it at 1 kHz and is still publishing when the signal
arrives. The bag must be complete (rosbags opens it) and hold a gap-free prefix 0..k-1 of what
was published, and the recorder's own count of received messages must equal k.
"""

import re
import signal
import sys

import pytest

from helpers.recorder_test_tools import frames, numbered, start_recorder
from ros_harness import wait_for

pytestmark = [pytest.mark.ros, pytest.mark.slow]

IGNORE_SIGINT = [sys.executable, '-c',
                 'import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_IGN); '
                 'os.execv(sys.argv[1], sys.argv[1:])']


def recorded(rec):
    found = re.findall(r'/numbered (\d+) \(', rec.log())
    return int(found[-1]) if found else 0


def stop_while_publishing(tmp_path, sig, prefix=()):
    bag = tmp_path / 'bag'
    rec = start_recorder(bag, 'topics:=[/numbered]', 'progress_period:=0.2',
                         argv_prefix=prefix)
    pub = numbered('/numbered', 1000, 120000)
    assert wait_for(lambda: recorded(rec) >= 500, 30.0), rec.log() + pub.log()
    assert pub.alive()                          # traffic still flowing at the signal
    code = rec.stop(sig)
    log = rec.log()
    assert code == 0, log
    assert 'Traceback' not in log and 'Error' not in log, log
    got = frames(bag, '/numbered')              # complete: rosbags opens it
    assert len(got) >= 500
    assert got == [str(i) for i in range(len(got))]
    assert re.search(rf'closed .*: {len(got)} messages, 0 lost', log), log
    return got


@pytest.mark.parametrize('trial', range(3))
def test_sigint_while_traffic_flows(tmp_path, trial):
    stop_while_publishing(tmp_path, signal.SIGINT)


@pytest.mark.parametrize('trial', range(2))
def test_sigterm_while_traffic_flows(tmp_path, trial):
    stop_while_publishing(tmp_path, signal.SIGTERM)


def test_sigint_reaches_a_background_job_that_inherited_sigint_ignored(tmp_path):
    stop_while_publishing(tmp_path, signal.SIGINT, prefix=IGNORE_SIGINT)


def test_sigint_before_any_topic_leaves_a_complete_empty_bag(tmp_path):
    from dob_tools.bag.reader import open_bag
    bag = tmp_path / 'early'
    rec = start_recorder(bag, 'topics:=[/nobody_publishes_this]')
    assert rec.stop(signal.SIGINT) == 0, rec.log()
    assert 'Traceback' not in rec.log()
    assert open_bag(bag).message_count == 0
