"""Workspace tests: shared fixtures (see ros_harness.py)."""

import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from ros_harness import (closed_after, domain_id, next_domain, NodeProcess,  # noqa: E402
                         ros_env)

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_LOCALHOST_ONLY', None)
os.environ['ROS_DOMAIN_ID'] = str(domain_id())
os.environ.update(ros_env())        # LOCALHOST bound to loopback, also for rclpy in here


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """Attach the logs of every process the test started when it fails."""
    outcome = yield
    report = outcome.get_result()
    if report.when == 'call' and report.failed:
        for proc in NodeProcess.registry:
            report.sections.append((f'process {proc.name} (pid {proc.pid})', proc.log()))


@pytest.fixture(autouse=True)
def _stop_processes():
    """Give each test a fresh ROS domain; stop, by PID, every process it started."""
    next_domain()
    start = len(NodeProcess.registry)
    yield
    for proc in NodeProcess.registry[start:]:
        proc.close()
    del NodeProcess.registry[start:]


@pytest.fixture
def rclpy_context():
    """An rclpy context on this run's domain, shut down after the test."""
    import rclpy
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=domain_id())
    yield ctx
    rclpy.try_shutdown(context=ctx)


@pytest.fixture
def rig(rclpy_context):
    """Return a maker of controller rigs (:class:`helpers.controller_rig.Rig`), closed after.

    ``rig(**kwargs)`` starts a controller process with ``Rig(rclpy_context, **kwargs)``; every
    rig made in the test is closed (its process stopped by PID) when the test ends.
    """
    from helpers.controller_rig import Rig
    yield from closed_after(lambda **kwargs: Rig(rclpy_context, **kwargs))
