"""``DOB_DDS_LOOPBACK=1`` binds loopback only: the sockets of nodes under the shipped profile.

The simulator and the controller start as the test harness starts every node
(:func:`ros_harness.ros_env`), with the opt-in ``DOB_DDS_LOOPBACK=1`` (LOCALHOST through
``dob_common/fastdds_loopback.xml``, :func:`dob_common.dds.loopback_env`); once the
controller's state has crossed DDS into this process (plain LOCALHOST: the two kinds meet),
every UDP socket those processes hold is read from ``/proc/<pid>/fd`` and ``/proc/net/udp{,6}``
(and checked against ``ss -uapn`` where ``ss`` is installed): each must be bound to 127.0.0.1.
A control run of a plain rclpy node under rmw's own LOCALHOST shows that the check sees
non-loopback sockets where they exist (rmw_fastrtps binds 0.0.0.0 and every interface).
"""

import ipaddress
import os
import shutil
import socket
import subprocess
import sys

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy

from ros_harness import installed_executable, NodeProcess, wait_for, WORKSPACE

pytestmark = pytest.mark.ros

PAPER_PARAMS = os.path.join(WORKSPACE, 'src', 'dob_controller', 'config', 'paper_dob.yaml')


def _udp_table():
    """Return ``{socket inode: (address, port)}`` of every UDP socket of this host."""
    out = {}
    for name, size in (('/proc/net/udp', 4), ('/proc/net/udp6', 16)):
        try:
            with open(name) as f:
                rows = f.read().splitlines()[1:]
        except OSError:
            continue
        for row in rows:
            cols = row.split()
            hex_addr, hex_port = cols[1].split(':')
            raw = bytes.fromhex(hex_addr)
            # the kernel prints each 32-bit word in host (little-endian) order
            raw = b''.join(raw[i:i + 4][::-1] for i in range(0, size, 4))
            out[int(cols[9])] = (str(ipaddress.ip_address(raw)), int(hex_port, 16))
    return out


def udp_sockets(pid):
    """Return the ``(address, port)`` of every UDP socket process ``pid`` holds."""
    table, found = _udp_table(), []
    for fd in os.listdir(f'/proc/{pid}/fd'):
        try:
            target = os.readlink(f'/proc/{pid}/fd/{fd}')
        except OSError:
            continue
        if target.startswith('socket:['):
            inode = int(target[8:-1])
            if inode in table:
                found.append(table[inode])
    return sorted(found)


def _ss_sockets(pid):
    res = subprocess.run(['ss', '-uapnH'], capture_output=True, text=True, timeout=30)
    assert res.returncode == 0, res.stderr
    return sorted(line.split()[3] for line in res.stdout.splitlines()
                  if f'pid={pid},' in line)


def _loopback(address):
    return ipaddress.ip_address(address.split('%')[0]).is_loopback


def _has_other_interface():
    return any(name != 'lo' for _, name in socket.if_nameindex())


def test_nodes_with_the_loopback_profile_bind_loopback_only(rclpy_context, monkeypatch):
    monkeypatch.setenv('DOB_DDS_LOOPBACK', '1')        # read by ros_harness.ros_env
    sim = NodeProcess([installed_executable('flexible_arm_sim', 'sim_node'), '--ros-args',
                       '-p', 'timing_mode:=lockstep', '-p', 'lockstep_timeout:=10.0'],
                      name='sim')
    ctl = NodeProcess([installed_executable('dob_controller', 'controller_node'),
                       '--ros-args', '--params-file', PAPER_PARAMS], name='controller')
    from dob_msgs.msg import ControllerState
    node = rclpy.create_node('loopback_probe', context=rclpy_context)
    states = []
    node.create_subscription(ControllerState, '/dob_controller/controller_state',
                             states.append, QoSProfile(depth=10,
                                                       reliability=ReliabilityPolicy.RELIABLE))
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)

    def spin():
        executor.spin_once(timeout_sec=0.05)
        return len(states) >= 5
    assert wait_for(spin, 120.0, period=0.0), (sim.log()[-2000:], ctl.log()[-2000:])
    pids = {'sim': sim.pid, 'controller': ctl.pid}
    for name, pid in pids.items():
        sockets = udp_sockets(pid)
        assert sockets, f'{name}: no UDP socket at all (is it a DDS participant?)'
        outside = [s for s in sockets if not _loopback(s[0])]
        assert not outside, f'{name} binds outside loopback: {outside} (all: {sockets})'
        if shutil.which('ss'):
            listed = _ss_sockets(pid)
            assert listed and all(a.startswith(('127.', '[::1]')) for a in listed), listed
    executor.shutdown()
    node.destroy_node()
    assert ctl.stop() == 0 and sim.stop() == 0


def test_the_check_sees_sockets_outside_loopback_without_the_profile():
    """Control: rmw's own LOCALHOST (no profile) binds 0.0.0.0 / the interface addresses."""
    if not _has_other_interface():
        pytest.skip('this host has no interface but loopback')
    env = {k: v for k, v in os.environ.items()
           if k not in ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE',
                        'DOB_DDS_LOOPBACK')}
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    code = ('import rclpy, sys; rclpy.init(); n = rclpy.create_node("plain_localhost"); '
            'print("up", flush=True); sys.stdin.readline()')
    proc = subprocess.Popen([sys.executable, '-c', code], env=env, stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == 'up'
        assert wait_for(lambda: udp_sockets(proc.pid), 30.0)
        sockets = udp_sockets(proc.pid)
        assert [s for s in sockets if not _loopback(s[0])], sockets
    finally:
        proc.stdin.close()
        assert proc.wait(30) == 0
