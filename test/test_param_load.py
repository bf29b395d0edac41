"""``ros2 param load`` / ``dump`` and ``set_profile --params-file`` against a running controller.

ros2cli is not in the wheels: ``helpers/ros2param_mimic.py`` does what ros2param's ``load`` and
``dump`` verbs do (one ``SetParameters`` request with the file's parameters in file order; the
node applies them one at a time, each through its callbacks alone; ``ListParameters`` +
``GetParameters`` written as ``/node: ros__parameters:`` YAML), through the real services of a
controller process.
"""

import os
import subprocess

import pytest
from rclpy.parameter import Parameter
import yaml

from helpers import ros2param_mimic as ros2param
from helpers.controller_rig import PAPER_PARAMS
from ros_harness import installed_executable, NodeProcess, ros_env, WORKSPACE

pytestmark = pytest.mark.ros

DESIGN_SPEC = os.path.join(WORKSPACE, 'src', 'dob_tools', 'config', 'design',
                           'paper_design.yaml')
NODE = '/dob_controller'
#: fixed after start-up: a load of their unchanged value succeeds (zero 'failed' lines)
FIXED = {'joints', 'profiles', 'rate_hz', 'start_from_measured_torque', 'realtime_priority',
         'start_type_description_service', 'joint1.torque_limit', 'joint2.torque_limit',
         'joint1.disturbance_limit', 'joint2.disturbance_limit'}


def _design(out, *extra):
    res = subprocess.run([installed_executable('dob_tools', 'design_qfilter'), DESIGN_SPEC,
                          '--out-dir', str(out), '--no-plots', '--quiet'] + list(extra),
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr
    return out / 'dob_params.yaml'


@pytest.fixture(scope='module')
def designed(tmp_path_factory):
    """The designer's parameter file (design_qfilter on the paper's spec) and its content."""
    path = _design(tmp_path_factory.mktemp('design'))
    return str(path), yaml.safe_load(path.read_text())['/**']['ros__parameters']


@pytest.fixture(scope='module')
def designed_for_node(tmp_path_factory):
    """The designer's file written for the node (``--node /dob_controller``)."""
    path = _design(tmp_path_factory.mktemp('design_node'), '--node', NODE)
    return str(path), yaml.safe_load(path.read_text())[NODE]['ros__parameters']


def live(r):
    """Return ``{joint: (q_num, q_den)}`` and active_profile, read through the services."""
    values = r.snapshot()
    return ({j: (values[f'{j}.q_num'], values[f'{j}.q_den']) for j in values['joints']},
            values['active_profile'])


def profile(content, name):
    return {j: (content['profile'][name][j]['q_num'], content['profile'][name][j]['q_den'])
            for j in content['joints']}


def paper():
    with open(PAPER_PARAMS) as f:
        p = yaml.safe_load(f)['/**']['ros__parameters']
    return {j: (p[f'profile.optimal.{j}.q_num'], p[f'profile.optimal.{j}.q_den'])
            for j in p['joints']}


@pytest.mark.parametrize('node_key', [False, True])
def test_param_load_of_the_designers_yaml_into_a_running_loop(rig, designed, designed_for_node,
                                                              node_key):
    """Loaded one parameter at a time into a running lockstep loop: one swap, designed filters."""
    path, content = designed_for_node if node_key else designed
    sim = NodeProcess([installed_executable('flexible_arm_sim', 'sim_node'), '--ros-args',
                       '-p', 'timing_mode:=lockstep', '-p', 'rate_hz:=500.0',
                       '-p', 'lockstep_timeout:=10.0'], name='sim')
    r = rig()
    r.wait_ready()
    assert r.spin(60.0, lambda: r.states and r.states[-1].header.stamp.sec >= 1), \
        r.ctl.log() + sim.log()
    swaps = r.states[-1].filter_swaps
    # `ros2 param load /dob_controller FILE`, as the README writes it: Jazzy applies the
    # default /** key and a key written with --node /dob_controller alike
    node, path, wildcard = ros2param.load_argv([NODE, path])
    results, lines = ros2param.load(r.node, r.executor, node, path, use_wildcard=wildcard)
    assert [n for n, _, _ in results] == list(
        ros2param.parameter_dict_from_yaml_file(path, wildcard))  # one request, file order
    assert all(ok for _, ok, _ in results), lines       # zero 'failed' lines
    assert FIXED & {n for n, _, _ in results} >= {'joints', 'profiles'}
    filters, active = live(r)
    assert filters == profile(content, 'optimal') and active == 'optimal'
    # the states received lag the loop (a loaded test process drains a deep queue), so the
    # last one here may predate the request: wait for the swap itself, then 1 s of simulated
    # time more, so that a second swap (a half-updated filter made live) would show
    assert r.spin(60.0, lambda: r.states[-1].filter_swaps > swaps), \
        (r.states[-1].filter_swaps, swaps, r.ctl.log())
    t = r.states[-1].header.stamp.sec
    assert r.spin(60.0, lambda: r.states[-1].header.stamp.sec >= t + 1)
    state = r.states[-1]
    # never a half-updated filter live: the whole file made exactly one swap
    assert state.filter_swaps == swaps + 1, (state.filter_swaps, swaps)
    assert state.active_profile == 'optimal' and list(state.staged_filters) == []
    assert max(abs(j.error) for j in state.joints) < 0.2
    assert r.ctl.stop() == 0 and sim.stop() == 0


def test_param_load_of_the_shipped_config_into_a_designed_controller(rig, designed):
    path, content = designed
    r = rig(params=[PAPER_PARAMS, path], rate=None)      # at the file's rate_hz
    r.wait_ready()
    assert r.send_good()
    assert live(r) == (profile(content, 'optimal'), 'optimal')
    swaps = r.last_state().filter_swaps
    results, lines = ros2param.load(r.node, r.executor, NODE, PAPER_PARAMS, use_wildcard=True)
    assert all(ok for _, ok, _ in results), lines       # zero 'failed' lines
    assert live(r) == (paper(), 'optimal')
    state = r.last_state()
    assert state.filter_swaps == swaps + 1 and list(state.staged_filters) == []
    assert r.ctl.stop() == 0


def test_dump_loads_back_as_params_file_and_through_param_load(rig, designed, tmp_path):
    path, _ = designed
    r = rig(params=[PAPER_PARAMS, path], rate=None)
    r.wait_ready()
    dump_a = ros2param.dump(r.node, r.executor, NODE, tmp_path / 'dump.yaml')
    assert list(yaml.safe_load(dump_a)) == [NODE]
    assert r.ctl.stop() == 0
    # the dump as --params-file: same parameters
    r2 = rig(params=str(tmp_path / 'dump.yaml'), rate=None)
    r2.wait_ready()
    assert ros2param.dump_dict(r2.node, r2.executor, NODE) == yaml.safe_load(dump_a)
    assert r2.send_good()
    swaps = r2.last_state().filter_swaps
    before = r2.snapshot()
    # the dump through ros2 param load (its key is the node's own)
    results, lines = ros2param.load(r2.node, r2.executor, NODE, str(tmp_path / 'dump.yaml'))
    assert all(ok for _, ok, _ in results), lines       # zero 'failed' lines
    assert FIXED <= {n for n, _, _ in results}
    assert r2.snapshot() == before
    assert r2.last_state().filter_swaps == swaps
    assert r2.ctl.stop() == 0


def test_set_profile_params_file_accepts_designer_shipped_and_dump(rig, designed, tmp_path):
    path, content = designed
    r = rig(rate=None)
    r.wait_ready()
    ros2param.dump(r.node, r.executor, NODE, tmp_path / 'dump.yaml')
    exe = installed_executable('dob_tools', 'set_profile')
    for file, want in ((path, profile(content, 'optimal')), (PAPER_PARAMS, paper()),
                       (path, profile(content, 'optimal')),
                       (str(tmp_path / 'dump.yaml'), paper())):
        res = subprocess.run([exe, '--params-file', file], capture_output=True, text=True,
                             timeout=120, env=ros_env())
        assert res.returncode == 0, res.stdout + res.stderr
        assert live(r) == (want, 'optimal'), file
    assert r.send_good()
    assert list(r.last_state().staged_filters) == []
    assert r.ctl.stop() == 0


def test_param_load_of_a_bad_file_changes_nothing(rig, tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/dob_controller:\n  ros__parameters:\n'
                   '    joint1:\n      q_num: abc\n      kp: 1.0e300\n'
                   '    profile:\n      optimal:\n        joint2:\n'
                   '          q_num: [1.0e+9]\n          q_den: [1.0, 1.0e+9]\n'
                   '    state_timeout: -1.0\n    nonexistent: 1.0\n')
    r = rig()
    r.wait_ready()
    assert r.send_good()
    before = r.snapshot()
    swaps = r.last_state().filter_swaps
    results, lines = ros2param.load(r.node, r.executor, NODE, str(bad))
    reasons = dict((n, reason) for n, ok, reason in results if not ok)
    assert set(reasons) == {'joint1.q_num', 'joint1.kp', 'profile.optimal.joint2.q_den',
                            'state_timeout', 'nonexistent'}, lines
    assert 'nonexistent' in reasons['nonexistent']
    assert 'faster than the control rate' in reasons['profile.optimal.joint2.q_den']
    # the numerator half alone was staged (accepted, not live): in the active profile, so in
    # the live parameter too; the filter running is still the old one
    after = r.snapshot()
    staged = ('profile.optimal.joint2.q_num', 'joint2.q_num')
    assert all(after[k] == [1.0e9] for k in staged)
    assert {k: v for k, v in after.items() if k not in staged} == \
        {k: v for k, v in before.items() if k not in staged}
    state = r.last_state()
    assert state.filter_swaps == swaps and 'joint2' in state.staged_filters
    res = r.set_atomically([Parameter('profile.optimal.joint2.q_num',
                                      value=before['profile.optimal.joint2.q_num'])])
    assert res.successful, res.reason
    assert r.snapshot() == before
    state = r.last_state()
    assert state.filter_swaps == swaps and list(state.staged_filters) == []
    assert r.ctl.stop() == 0
