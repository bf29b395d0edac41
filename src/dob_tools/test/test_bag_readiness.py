"""Readiness rule of dob_tools.bag.readiness (pure part) and its ROS-free import."""

import subprocess
import sys
from types import SimpleNamespace

import pytest

from dob_tools.bag.readiness import missing_topics


def _status(**matched):
    return SimpleNamespace(topics=[SimpleNamespace(name='/' + k, matched_publishers=v)
                                   for k, v in matched.items()])


def test_ready_only_when_every_graph_publisher_is_matched():
    assert missing_topics({'/a': 1, '/b': 2}, _status(a=1, b=2)) == []
    assert missing_topics({'/a': 1}, _status(a=3)) == []
    assert missing_topics({'/a': 1, '/b': 2}, _status(a=1, b=1)) == [
        '/b (recorder matched 1 of 2 publishers)']
    assert missing_topics({'/a': 0}, _status(a=0)) == ['/a (no publisher in the ROS graph)']
    assert missing_topics({'/a': 1}, None) == ['/a (no recorder status yet)']
    assert missing_topics({'/c': 1}, _status(a=1)) == [
        '/c (not recorded yet, 1 publisher(s) in the graph)']


@pytest.mark.ros
def test_import_does_not_import_rclpy():
    code = 'import sys, dob_tools.bag.readiness; sys.exit("rclpy" in sys.modules)'
    assert subprocess.run([sys.executable, '-c', code]).returncode == 0
