"""The set-up script: which ROS it chooses, and that this machine's build uses the venv wheels."""

import os
import subprocess

import pytest

from ros_harness import WORKSPACE

pytestmark = pytest.mark.ros      # starts processes (git, bash, python)


SETUP = os.path.join(WORKSPACE, 'scripts', 'setup_env.sh')
LIB = os.path.join(WORKSPACE, 'scripts', 'lib', 'ros_env.sh')


def _decide(env_overrides, drop=('ROS_DISTRO',)):
    env = {k: v for k, v in os.environ.items() if k not in drop}
    env.update(env_overrides)
    return subprocess.run(['bash', SETUP, '--decide-only'], env=env, capture_output=True,
                          text=True, timeout=30)


def test_without_system_ros_chooses_wheels(tmp_path):
    res = _decide({'DOB_ROS_SETUP': str(tmp_path / 'missing' / 'setup.bash')})
    assert res.returncode == 0
    assert res.stdout.split()[0] == 'wheels'


def test_system_setup_bash_is_preferred_to_wheels(tmp_path):
    setup = tmp_path / 'setup.bash'
    setup.write_text('export DOB_FAKE_ROS_SOURCED=yes\n')
    res = _decide({'DOB_ROS_SETUP': str(setup)})
    assert res.returncode == 0
    assert res.stdout.split()[:2] == ['system', str(setup)]


def test_sourced_jazzy_wins(tmp_path):
    setup = tmp_path / 'setup.bash'
    setup.write_text('')
    res = _decide({'ROS_DISTRO': 'jazzy', 'DOB_ROS_SETUP': str(setup)}, drop=())
    assert res.stdout.split()[0] == 'sourced'


def test_other_sourced_distro_is_refused():
    res = _decide({'ROS_DISTRO': 'humble'}, drop=())
    assert res.returncode != 0
    assert 'humble' in res.stderr and 'Jazzy' in res.stderr


def test_force_wheels_overrides_system(tmp_path):
    setup = tmp_path / 'setup.bash'
    setup.write_text('')
    res = _decide({'DOB_ROS_SETUP': str(setup), 'DOB_FORCE_WHEELS': '1'})
    assert res.stdout.split()[0] == 'wheels'


def test_activate_sources_the_system_setup_file(tmp_path):
    """In system mode dob_activate really sources the chosen setup.bash before the venv."""
    setup = tmp_path / 'setup.bash'
    setup.write_text('export DOB_FAKE_ROS_SOURCED=yes\n')
    env = {k: v for k, v in os.environ.items() if k != 'ROS_DISTRO'}
    env['DOB_ROS_SETUP'] = str(setup)
    script = f'set -eu; . {LIB}; dob_activate; echo "$DOB_FAKE_ROS_SOURCED $VIRTUAL_ENV"'
    res = subprocess.run(['bash', '-c', script], env=env, capture_output=True, text=True,
                         timeout=30)
    assert res.returncode == 0, res.stderr
    sourced, venv = res.stdout.split()
    assert sourced == 'yes'
    assert venv == os.path.join(WORKSPACE, '.venv')


@pytest.mark.skipif(os.path.exists('/opt/ros/jazzy/setup.bash'),
                    reason='this machine has an apt ROS 2 Jazzy; the wheel build is not used')
def test_this_build_runs_on_the_venv_wheels():
    """Without /opt/ros/jazzy, rclpy and the built dob_msgs come from the venv and install/."""
    code = ('import rclpy, dob_msgs.msg, sensor_msgs.msg; '
            'print(rclpy.__file__); print(dob_msgs.msg.__file__)')
    res = subprocess.run(['python', '-c', code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    rclpy_file, msgs_file = res.stdout.split()
    assert rclpy_file.startswith(os.path.join(WORKSPACE, '.venv'))
    assert msgs_file.startswith(os.path.join(WORKSPACE, 'install'))


ENV_SH = os.path.join(WORKSPACE, 'scripts', 'env.sh')


def _source_env(overrides, drop=()):
    """Source scripts/env.sh in a fresh bash; return its ROS_DOMAIN_ID and discovery range."""
    env = {k: v for k, v in os.environ.items()
           if k not in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE') + tuple(drop)}
    env.update(overrides)
    script = (f'. {ENV_SH} >/dev/null; echo "domain=${{ROS_DOMAIN_ID-unset}} '
              f'range=${{ROS_AUTOMATIC_DISCOVERY_RANGE-unset}}"')
    res = subprocess.run(['bash', '-c', script], env=env, capture_output=True, text=True,
                         timeout=60)
    assert res.returncode == 0, res.stderr
    return res.stdout.split()


def test_env_sh_gives_every_shell_the_same_domain():
    """Two shells that source env.sh see each other's nodes: no per-shell ROS_DOMAIN_ID."""
    first, second = _source_env({}), _source_env({})
    assert first == second == ['domain=unset', 'range=unset']


def test_env_sh_keeps_the_users_domain_and_discovery_range():
    for rng in ('SUBNET', 'LOCALHOST', 'OFF'):
        assert _source_env({'ROS_DOMAIN_ID': '42', 'ROS_AUTOMATIC_DISCOVERY_RANGE': rng}) == [
            'domain=42', f'range={rng}']


def test_isolation_is_explicit_for_tests():
    """dob_ros_isolation (run_tests.sh): LOCALHOST bound to loopback, a given domain kept.

    With Fast DDS, LOCALHOST becomes the shipped loopback profile under the range SYSTEM_DEFAULT
    (the same environment as dob_common.dds.loopback_env); ``DOB_DDS_LOOPBACK=0`` and another
    RMW keep plain LOCALHOST.
    """
    from dob_common.dds import loopback_env
    env = {k: v for k, v in os.environ.items()
           if k not in ('ROS_DISTRO', 'RMW_IMPLEMENTATION', 'FASTRTPS_DEFAULT_PROFILES_FILE',
                        'FASTDDS_DEFAULT_PROFILES_FILE', 'DOB_DDS_LOOPBACK')}
    env.update({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_DOMAIN_ID': '7'})
    script = (f'. {LIB}; dob_ros_isolation; echo "$ROS_DOMAIN_ID '
              '$ROS_AUTOMATIC_DISCOVERY_RANGE ${FASTRTPS_DEFAULT_PROFILES_FILE-unset}"')

    def isolated(**extra):
        res = subprocess.run(['bash', '-c', script], env=dict(env, **extra),
                             capture_output=True, text=True, timeout=30)
        return res.stdout.split()
    shipped = os.path.join(WORKSPACE, 'src', 'dob_common', 'dob_common', 'fastdds_loopback.xml')
    domain, rng, profile = isolated()
    assert (domain, rng) == ('7', 'SYSTEM_DEFAULT') and os.path.samefile(profile, shipped)
    want = loopback_env({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'})
    assert want['ROS_AUTOMATIC_DISCOVERY_RANGE'] == rng
    with open(want['FASTRTPS_DEFAULT_PROFILES_FILE'], 'rb') as a, open(shipped, 'rb') as b:
        assert a.read() == b.read()           # the installed copy (or the source) of the file
    assert isolated(DOB_DDS_LOOPBACK='0') == ['7', 'LOCALHOST', 'unset']
    assert isolated(RMW_IMPLEMENTATION='rmw_cyclonedds_cpp') == ['7', 'LOCALHOST', 'unset']
