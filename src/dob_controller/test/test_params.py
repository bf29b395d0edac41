"""Tests of dob_controller.params: schema table, validators, builders, the paper YAML."""

import os
import subprocess
import sys

from dob_common.control_law import ControlLaw
import numpy as np
import pytest
import yaml

from dob_controller.law import apply_params, control_law_from_params, filters_from_params
from dob_controller.params import (DOUBLE, DOUBLE_ARRAY, expand_schema, INTEGER, SCHEMA,
                                   schema_markdown)
from dob_controller.validation import complete_request, validate_params

PKG = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
YAML_PATH = os.path.join(PKG, 'config', 'paper_dob.yaml')
Q1 = ([8.2, 28.8476, 48.2734], [1.0, 8.2, 28.8476, 48.2734])     # eq. (25)
Q2 = ([6.2, 16.6408, 21.2412], [1.0, 6.2, 16.6408, 21.2412])     # eq. (26)


def load_yaml():
    with open(YAML_PATH) as f:
        return yaml.safe_load(f)['/**']['ros__parameters']


def make_params(n):
    """Return a complete parameter dict for ``n`` joints from the paper's two joints, cycled."""
    joints = [f'j{i}' for i in range(n)]
    p = {'joints': joints, 'rate_hz': 1000.0, 'dob_enabled': True,
         'active_profile': 'optimal', 'profiles': ['optimal'],
         'profile.optimal.description': 'eqs. (25)-(26)'}
    for i, j in enumerate(joints):
        num, den = (Q1, Q2)[i % 2]
        p.update({f'{j}.kp': (1200.0, 1800.0)[i % 2], f'{j}.kd': (1000.0, 900.0)[i % 2],
                  f'{j}.nominal_inertia': (200.0, 130.0)[i % 2], f'{j}.nominal_damping': 80.0,
                  f'{j}.q_num': num, f'{j}.q_den': den, f'{j}.torque_limit': 3000.0,
                  f'{j}.disturbance_limit': 2000.0, f'{j}.reference.type': 'sine',
                  f'{j}.reference.amplitude': 1.0, f'{j}.reference.frequency': 0.4,
                  f'profile.optimal.{j}.q_num': num, f'profile.optimal.{j}.q_den': den})
    return p


class TestSchema:

    @pytest.mark.parametrize('n', [1, 2, 6])
    def test_expansion_counts_and_unique_names(self, n):
        joints = [f'j{i}' for i in range(n)]
        specs = expand_schema(joints, ['a', 'b'])
        names = [s.name for s in specs]
        assert len(names) == len(set(names))
        per_joint = sum('{joint}' in s.name for s in SCHEMA)
        assert len(names) == (len(SCHEMA) - per_joint) + per_joint * n + 2 * (1 + 2 * n)
        assert 'profile.b.j0.q_den' in names and f'j{n - 1}.reference.type' in names
        assert not any('{' in nm for nm in names)

    def test_structure_is_read_only_and_gains_live(self):
        ro = {s.name for s in expand_schema(['a'], ['p']) if s.read_only}
        assert ro == {'joints', 'rate_hz', 'profiles', 'a.torque_limit', 'a.disturbance_limit',
                      'start_from_measured_torque', 'realtime_priority'}

    def test_ranges_only_on_scalars(self):
        for s in SCHEMA:
            if s.lo is not None:
                assert s.type in (DOUBLE, INTEGER) and s.lo <= (
                    s.default if s.default is not None else s.lo) <= s.hi
            if s.type == DOUBLE_ARRAY:
                assert s.lo is None and s.default is None

    def test_readme_table_is_the_generated_one(self):
        from dob_common.params import readme_table
        with open(os.path.join(PKG, 'README.md'), encoding='utf-8') as f:
            readme = f.read()
        assert readme_table(readme, 'dob_controller') == schema_markdown(), \
            'README table differs from SCHEMA: run scripts/update_param_tables.py'

    def test_markdown_table_has_a_row_per_spec(self):
        assert len(schema_markdown().splitlines()) == len(expand_schema(['{joint}'],
                                                                        ['{profile}'])) + 2


class TestPaperYaml:

    def test_paper_yaml_is_valid(self):
        assert validate_params(load_yaml()) == []

    def test_paper_yaml_floats_have_decimal_points(self):
        # rclpy types parameters from YAML: 1200 would be an INTEGER and refused as DOUBLE.
        p = load_yaml()
        for s in expand_schema(p['joints'], p['profiles']):
            if s.type == DOUBLE and (s.name in p or s.default is None):
                assert isinstance(p[s.name], float), s.name
            if s.type == DOUBLE_ARRAY:
                assert all(isinstance(v, float) for v in p[s.name]), s.name

    def test_paper_yaml_values(self):
        p = load_yaml()
        assert (p['joint1.kp'], p['joint1.kd'], p['joint2.kp'], p['joint2.kd']) == \
            (1200.0, 1000.0, 1800.0, 900.0)                        # Table B-I
        assert (p['joint1.nominal_inertia'], p['joint2.nominal_inertia']) == (200.0, 130.0)
        assert (p['joint1.q_num'], p['joint1.q_den']) == Q1       # eq. (25)
        assert (p['joint2.q_num'], p['joint2.q_den']) == Q2       # eq. (26)
        for j, wc in (('joint1', 8.2 / 3.0), ('joint2', 6.2 / 3.0)):
            np.testing.assert_allclose(p[f'profile.binomial.{j}.q_den'],
                                       [1.0, 3 * wc, 3 * wc ** 2, wc ** 3], rtol=1e-14)
        assert p['joint1.reference.amplitude'] == 1.0 and p['joint1.reference.frequency'] == 0.4

    def test_paper_yaml_builds_a_control_law(self):
        law = control_law_from_params(load_yaml())
        assert isinstance(law, ControlLaw) and law.n_joints == 2
        assert law.dob.dt == pytest.approx(1e-3)

    def test_paper_yaml_loads_with_rclpy(self):
        rclpy_parameter = pytest.importorskip('rclpy.parameter')
        d = rclpy_parameter.parameter_dict_from_yaml_file(YAML_PATH, use_wildcard=True)
        values = {k: rclpy_parameter.Parameter.from_parameter_msg(v).value
                  for k, v in d.items()}
        assert type(values['joint1.q_num']).__name__ == 'array'   # array.array('d')
        assert validate_params(values) == []
        assert control_law_from_params(values).n_joints == 2


class TestValidate:

    @pytest.mark.parametrize('n', [1, 2, 6])
    def test_complete_dict_is_valid_and_builds(self, n):
        p = make_params(n)
        assert validate_params(p) == []
        law = control_law_from_params(p)
        tau, diag = law.update(0.0, *(np.zeros(n),) * 4)
        assert tau.shape == (n,) and diag.d_hat.shape == (n,)

    @pytest.mark.parametrize('key, value, words', [
        ('j0.q_den', [1.0, -8.2, 28.8476, 48.2734], 'j0.q_num/j0.q_den: unstable'),
        ('j1.q_num', [1.0, 8.2, 28.8476, 48.2734], 'j1.q_num/j1.q_den: improper'),
        ('j0.q_num', [8.2, float('nan'), 48.2734], 'j0.q_num must be finite'),
        ('j0.q_num', [8.2, 28.8476, 40.0], 'DC gain'),
        ('j0.q_num', [], 'j0.q_num must not be empty'),
        ('j0.kp', float('nan'), 'j0.kp must be finite'),
        ('j0.kp', -1.0, 'j0.kp = -1.0 outside'),
        ('j0.kd', '1000', 'j0.kd must be a number'),
        ('rate_hz', 0.0, 'rate_hz = 0.0 outside'),
        ('dob_enabled', 'yes', 'dob_enabled must be a bool'),
        ('active_profile', 'fast', "active_profile 'fast' is not in profiles"),
        ('j1.reference.type', 'ramp', 'j1.reference type'),
        ('j1.reference.frequency', -0.4, 'j1.reference.frequency = -0.4 outside'),
        ('j0.disturbance_limit', 5000.0, 'j0.disturbance_limit = 5000.0 exceeds'),
        ('profile.optimal.j1.q_den', [1.0, 1.0], 'profile.optimal.j1.q_num/q_den'),
        ('joints', ['j0', 'j0'], 'joints must be unique'),
        ('joints', [], 'joints must not be empty'),
        ('joints', ['a.b'], 'identifiers'),
    ])
    def test_rejects_with_reason_naming_parameter(self, key, value, words):
        p = make_params(2)
        p[key] = value
        reasons = validate_params(p)
        assert any(words in r for r in reasons), reasons
        with pytest.raises(ValueError, match='.'):
            control_law_from_params(p)

    @pytest.mark.parametrize('n', [1, 2, 6])
    def test_missing_per_joint_filter_and_wrong_length_joint_list(self, n):
        p = make_params(n)
        del p[f'j{n - 1}.q_den']
        assert f'j{n - 1}.q_den is missing' in validate_params(p)
        p = make_params(n)
        p['joints'] = p['joints'] + ['extra']      # one more joint than the arrays describe
        reasons = validate_params(p)
        assert 'extra.q_num is missing' in reasons and 'extra.kp' not in ' '.join(reasons)

    def test_live_filter_must_match_active_profile(self):
        p = make_params(2)
        p['j0.q_num'], p['j0.q_den'] = Q2
        assert any('differs from profile.optimal.j0.q_num' in r for r in validate_params(p))
        p['active_profile'] = ''
        assert validate_params(p) == []


class TestRequests:

    def test_profile_switch_pulls_in_coefficients(self):
        cur = load_yaml()
        req = complete_request(cur, {'active_profile': 'binomial'})
        assert req['joint2.q_den'] == cur['profile.binomial.joint2.q_den']
        assert validate_params({**cur, **req}) == []

    def test_custom_live_filter_clears_active_profile(self):
        cur = load_yaml()
        req = complete_request(cur, {'joint1.q_num': [3.0, 3.0, 1.0],
                                     'joint1.q_den': [1.0, 3.0, 3.0, 1.0]})
        assert req['active_profile'] == ''
        assert validate_params({**cur, **req}) == []

    def test_editing_active_profile_updates_live_filter(self):
        cur = load_yaml()
        req = complete_request(cur, {'profile.optimal.joint1.q_num': [3.0, 3.0, 1.0],
                                     'profile.optimal.joint1.q_den': [1.0, 3.0, 3.0, 1.0]})
        assert req['joint1.q_num'] == [3.0, 3.0, 1.0] and 'active_profile' not in req
        assert validate_params({**cur, **req}) == []

    def test_apply_params_swaps_filters_bumplessly_at_next_tick(self):
        cur = load_yaml()
        law = control_law_from_params(cur)
        z = np.zeros(2)
        for k in range(500):
            law.update(k * 1e-3, z + 0.01, z, z + 0.011, z + 0.02)
        new = {**cur, **complete_request(cur, {'active_profile': 'binomial'}),
               'joint1.kp': 1000.0, 'dob_enabled': False}
        assert validate_params(new) == []
        apply_params(law, new)
        assert law.dob.filters != tuple(filters_from_params(new))    # pending until a tick
        law.update(0.5, z + 0.01, z, z + 0.011, z + 0.02)
        assert law.dob.filters == tuple(filters_from_params(new))
        assert law.kp[0] == 1000.0 and not law.dob_enabled


@pytest.mark.ros
@pytest.mark.parametrize('module', ['dob_common.qfilter', 'dob_common.dob',
                                    'dob_common.signals.reference', 'dob_controller.params',
                                    'dob_common.paper'])
def test_core_module_does_not_import_rclpy(module):
    code = (f'import sys; sys.path.insert(0, {PKG!r}); import {module}; '
            "assert 'rclpy' not in sys.modules")
    subprocess.run([sys.executable, '-c', code], check=True)
