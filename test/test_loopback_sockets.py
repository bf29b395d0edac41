"""LOCALHOST binds loopback only: the sockets of nodes under the shipped Fast DDS profile.

The simulator and the controller start as the test harness starts every node
(:func:`ros_harness.ros_env`: LOCALHOST through ``dob_common/fastdds_loopback.xml``,
:func:`dob_common.dds.loopback_env`), and so does this process's rclpy (``conftest.py``); once
the controller's state has crossed DDS into this process, every UDP socket those processes hold
is read from ``/proc/<pid>/fd`` and ``/proc/net/udp{,6}`` (and checked against ``ss -uapn`` where
``ss`` is installed): each must be bound to 127.0.0.1. A control: a participant under rmw's own
LOCALHOST (``DOB_DDS_LOOPBACK=0``) and one under the profile hear each other (a user's plain
LOCALHOST tools still see the workspace's nodes), and the check sees the plain one's sockets
outside loopback where the host has another interface (rmw_fastrtps binds 0.0.0.0 and every
interface).
"""

import ipaddress
import os
import shutil
import socket
import subprocess

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy

from ros_harness import installed_executable, NodeProcess, wait_for, WORKSPACE

pytestmark = pytest.mark.ros

PAPER_PARAMS = os.path.join(WORKSPACE, 'src', 'dob_controller', 'config', 'paper_dob.yaml')
PEER = os.path.join(os.path.dirname(__file__), 'helpers', 'discovery_peer.py')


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


def test_nodes_under_localhost_bind_loopback_only(rclpy_context):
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
    pids = {'sim': sim.pid, 'controller': ctl.pid, 'this test': os.getpid()}
    for name, pid in pids.items():
        sockets = udp_sockets(pid)
        assert sockets, f'{name}: no UDP socket at all (is it a DDS participant?)'
        outside = [s for s in sockets if not _loopback(s[0])]
        assert not outside, f'{name} binds outside loopback: {outside} (all: {sockets})'
        if shutil.which('ss') and name != 'this test':
            listed = _ss_sockets(pid)
            assert listed and all(a.startswith(('127.', '[::1]')) for a in listed), listed
    executor.shutdown()
    node.destroy_node()
    assert ctl.stop() == 0 and sim.stop() == 0


def _heard(proc):
    return next((line for line in proc.log().splitlines() if line.startswith('heard ')), None)


def test_plain_localhost_meets_the_profile_and_the_check_sees_its_other_sockets():
    """Control: rmw's own LOCALHOST (no profile) meets the profile's participants, and it binds
    0.0.0.0 / the interface addresses where the host has another interface."""
    peers = {'profiled': NodeProcess.python(PEER, ['profiled', '2', '60'], 'profiled'),
             'plain': NodeProcess.python(PEER, ['plain', '2', '60'], 'plain',
                                         env={'DOB_DDS_LOOPBACK': '0'})}
    assert wait_for(lambda: all(_heard(p) for p in peers.values()), 120.0, period=0.2), \
        {n: p.log()[-300:] for n, p in peers.items()}
    for name, other in (('profiled', 'plain'), ('plain', 'profiled')):
        assert _heard(peers[name]).startswith(f"heard 1 of 1: ['{other}']"), _heard(peers[name])
    profiled, plain = (udp_sockets(peers[n].pid) for n in ('profiled', 'plain'))
    assert profiled and all(_loopback(s[0]) for s in profiled), profiled
    if _has_other_interface():
        assert [s for s in plain if not _loopback(s[0])], plain
    assert all(p.stop() == 0 for p in peers.values())
