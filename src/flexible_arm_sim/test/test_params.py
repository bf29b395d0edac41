"""Tests of flexible_arm_sim.params: the paper's file, malformed files, core purity."""

import copy
from pathlib import Path
import subprocess
import sys

from dob_common.plant import model
import pytest
import yaml

from flexible_arm_sim.params import (arm_from_dict, default_config_path, load_arm_params,
                                     validate_arm_dict)


@pytest.fixture(scope='module')
def paper_dict():
    return yaml.safe_load(default_config_path().read_text())


def test_paper_file_has_table_values():
    arm = load_arm_params()
    l1, l2 = arm.links
    # Table A-1
    assert (l1.length, l1.com, l1.mass, l1.inertia_com) == (1.0, 0.5, 50.0, 10.0)
    assert (l2.rotor_mass, l2.rotor_inertia, l2.gear_ratio) == (5.0, 0.02, 100.0)
    assert arm.g == 9.8 and arm.payload == 0.0
    # Table C-I
    assert arm.K_f.tolist() == [12000.0, 12000.0]
    assert arm.B.tolist() == [40.0, 40.0] and arm.B_M.tolist() == [40.0, 40.0]
    assert arm.J_M.tolist() == [100.0, 100.0] and arm.J_n.tolist() == [200.0, 130.0]
    assert arm.joint_names == ('joint1', 'joint2')


@pytest.mark.parametrize('n', [1, 3, 6])
def test_joint_count_comes_from_data(paper_dict, n):
    data = copy.deepcopy(paper_dict)
    data['links'] = [data['links'][0]] * n
    data['joints'] = [dict(data['joints'][0], name=f'j{i}') for i in range(n)]
    arm = arm_from_dict(data)
    assert arm.n_joints == n and len(arm.links) == n
    with pytest.raises(ValueError, match='two-link'):
        model.coefficients(arm)          # the closed form of App. A is two-link only ...
    assert model.arm_model(arm).n_joints == n          # ... the stepped model is any n
    assert model.inertia(arm, [0.0] * n).shape == (n, n)


def _mutate(data, path, value):
    target = data
    for key in path[:-1]:
        target = target[key]
    if value is KeyError:
        del target[path[-1]]
    else:
        target[path[-1]] = value


@pytest.mark.parametrize('path, value, fragment', [
    (('links', 0, 'mass'), -1.0, 'links[0].mass: must be > 0'),
    (('links', 1, 'length'), 0.0, 'links[1].length: must be > 0'),
    (('joints', 0, 'K_f'), float('nan'), 'joints[0].K_f: must be a finite number'),
    (('joints', 1, 'J_M'), float('inf'), 'joints[1].J_M: must be a finite number'),
    (('joints', 0, 'B'), -0.1, 'joints[0].B: must be >= 0'),
    (('joints', 0, 'B_M'), 'forty', 'joints[0].B_M: must be a finite number'),
    (('joints', 1, 'J_n'), KeyError, 'joints[1].J_n: missing'),
    (('links', 0, 'com'), 2.0, 'exceeds links[0].length'),
    (('links', 0, 'colour'), 1.0, 'links[0].colour: unknown key'),
    (('gravity',), -9.8, 'gravity: must be >= 0'),
    (('payload',), True, 'payload: must be a finite number'),
    (('joints', 1, 'name'), 'joint1', 'names must be unique'),
    (('joints',), [], 'joints: must be a non-empty list'),
    (('extra',), 1, 'extra: unknown key'),
])
def test_malformed_file_raises_naming_file(tmp_path, paper_dict, path, value, fragment):
    data = copy.deepcopy(paper_dict)
    _mutate(data, path, value)
    assert any(fragment in r for r in validate_arm_dict(data)), validate_arm_dict(data)
    f = tmp_path / 'bad_arm.yaml'
    f.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError) as info:
        load_arm_params(f)
    assert str(f) in str(info.value) and fragment in str(info.value)


def test_mismatched_lengths(paper_dict):
    data = copy.deepcopy(paper_dict)
    data['joints'] = data['joints'][:1]
    assert any('links: 2 entries but joints has 1' in r for r in validate_arm_dict(data))


@pytest.mark.parametrize('text', ['links: [1, 2\n', '- 1\n- 2\n', ''])
def test_unparsable_or_wrong_shape_file(tmp_path, text):
    f = tmp_path / 'arm.yaml'
    f.write_text(text)
    with pytest.raises(ValueError, match=str(f)):
        load_arm_params(f)


def test_missing_file(tmp_path):
    f = tmp_path / 'nope.yaml'
    with pytest.raises(ValueError, match='cannot read'):
        load_arm_params(f)


@pytest.mark.ros
def test_core_modules_do_not_import_rclpy():
    code = ('import sys; import dob_common.plant.model, dob_common.plant.integrators, '
            'dob_common.signals.disturbance, flexible_arm_sim.params; '
            'assert "rclpy" not in sys.modules')
    pkg_dir = str(default_config_path().parent.parent)
    subprocess.run([sys.executable, '-c', code], check=True, cwd=pkg_dir)


# ---- the node parameter table ---------------------------------------------------------------

from flexible_arm_sim.params import (check_value, NODE_SCHEMA, NODE_SPECS, node_defaults,  # noqa
                                     node_schema_markdown, validate_node_params)


def test_defaults_are_valid_and_every_row_has_a_range_or_choices():
    assert validate_node_params(node_defaults(), 2) == []
    for spec in NODE_SCHEMA:
        if spec.type in ('double', 'integer', 'double_array', 'integer_array'):
            assert spec.lo is not None and spec.hi is not None, spec.name
        if spec.name in ('timing_mode', 'disturbance.side', 'disturbance.type'):
            assert spec.choices, spec.name
        assert spec.description


def test_readme_table_is_the_generated_one():
    from dob_common.params import readme_table
    readme = (Path(__file__).resolve().parents[1] / 'README.md').read_text()
    assert readme_table(readme, 'flexible_arm_sim') == node_schema_markdown(), \
        'README table differs from NODE_SCHEMA: run scripts/update_param_tables.py'


def test_command_echo_readme_table_is_the_generated_one():
    pytest.importorskip('rclpy')
    from dob_common.params import markdown, readme_table
    from flexible_arm_sim.command_echo import SCHEMA
    readme = (Path(__file__).resolve().parents[1] / 'README.md').read_text()
    assert readme_table(readme, 'command_echo') == markdown(SCHEMA)


def test_initial_positions_default_follows_the_joint_count():
    for n in (1, 2, 3):
        assert validate_node_params({'initial_positions': []}, n) == []
        assert validate_node_params({'initial_positions': [0.1] * n}, n) == []
        assert any('needs' in r for r in validate_node_params(
            {'initial_positions': [0.1] * (n + 1)}, n))


@pytest.mark.parametrize('name, value, fragment', [
    ('payload', -5.0, 'outside [-1, 1e+06]'),
    ('payload', -0.5, 'must be -1 or in [0, 100]'),
    ('payload', 1e30, 'outside'),
    ('payload', 150.0, 'payload_limit'),
    ('payload', float('nan'), 'must be finite'),
    ('payload', 'abc', 'must be a number'),
    ('payload', True, 'must be a number'),
    ('payload', [1.0], 'must be a number'),
    ('lockstep_timeout', -1.0, 'outside'),
    ('command_timeout', float('inf'), 'must be finite'),
    ('command_timeout', 0.0015, 'shorter than one period'),
    ('rate_hz', 0.0, 'outside'),
    ('substeps', 2.5, 'must be an integer'),
    ('timing_mode', 'fast', 'one of realtime|lockstep'),
    ('initial_positions', [0.0], 'needs 2 values'),
    ('initial_positions', [0.0, float('nan')], 'initial_positions[1] must be finite'),
    ('initial_positions', 'zero', 'must be a list'),
    ('disturbance.amplitude', [1e300], 'outside'),
    ('disturbance_limit', -1.0, 'outside'),
    ('sensing.delay_samples', -1, 'outside'),
    ('sensing.velocity_noise_std', float('nan'), 'must be finite'),
    ('exit_at_end', 1, 'must be a bool'),
    ('no_such_parameter', 1.0, 'unknown parameter'),
])
def test_validator_refuses_with_the_reason(name, value, fragment):
    values = {'rate_hz': 500.0}          # (a rate at which 1.5 ms is shorter than a period)
    values[name] = value
    reasons = validate_node_params(values, 2)
    assert any(fragment in r and name.split('[')[0] in r for r in reasons), reasons


def test_disturbance_columns_are_checked_together():
    base = {'disturbance.joint': [0, 1], 'disturbance.type': ['step', 'sinusoid'],
            'disturbance.amplitude': [1.0, 1.0], 'disturbance.t0': [0.5, 0.0],
            'disturbance.frequency': [0.0, 0.5], 'disturbance.phase': [0.0, 0.0]}
    assert validate_node_params(base, 2) == []
    for change, fragment in [
            ({'disturbance.joint': [0, 2]}, 'not a joint index'),
            ({'disturbance.t0': [0.5]}, 'has 1 entries'),
            ({'disturbance.amplitude': [6000.0, 6000.0], 'disturbance.joint': [1, 1]},
             'exceeds disturbance_limit'),
            ({'disturbance.frequency': [0.0, 4000.0]}, 'Nyquist'),
            ({'disturbance.type': ['step', 'ramp']}, 'one of none|step|sinusoid')]:
        reasons = validate_node_params(dict(base, **change), 2)
        assert any(fragment in r for r in reasons), (change, reasons)


def test_validator_has_no_side_effects():
    values = node_defaults()
    before = repr(values)
    validate_node_params(dict(values, payload=-5.0), 2)
    validate_node_params(values, 2)
    assert repr(values) == before and repr(node_defaults()) == before


def test_check_value_accepts_the_edges_of_the_range():
    spec = NODE_SPECS['payload_limit']
    assert check_value(spec, spec.lo) is None and check_value(spec, spec.hi) is None
    assert check_value(spec, spec.hi * (1 + 1e-12)) is not None
