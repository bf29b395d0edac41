"""The designer's YAML writer takes its names and types from the controller's table."""

from dob_controller import params as P
from dob_controller import validation
import pytest
import yaml

from dob_tools.design import param_yaml

JOINTS = [{'name': 'joint1', 'kp': 1200, 'kd': 1000.0, 'J_n': 200.0, 'B_n': 80.0},
          {'name': 'j2', 'kp': 1800.0, 'kd': 900.0, 'J_n': 130.0, 'B_n': 80.0}]
PROFILES = {'optimal': {'description': 'eqs. (25)-(26)',
                        'joint1': {'num': [8.2, 28.8476, 48.2734],
                                   'den': [1.0, 8.2, 28.8476, 48.2734]},
                        'j2': {'num': [6.2, 16.6408, 21.2412],
                               'den': [1.0, 6.2, 16.6408, 21.2412]}},
            'binomial': {'description': 'true',      # a YAML word: must stay a string
                         'joint1': {'num': [1.0], 'den': [0.1, 1.0]},
                         'j2': {'num': [1.0], 'den': [0.1, 1.0]}}}


def _flat(tree, prefix=''):
    out = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            out.update(_flat(value, f'{prefix}{key}.'))
        else:
            out[f'{prefix}{key}'] = value
    return out


def test_every_written_name_is_a_table_row_of_its_type():
    text = param_yaml.params_yaml(JOINTS, PROFILES)
    flat = _flat(yaml.safe_load(text)['/**']['ros__parameters'])
    specs = {s.name: s for s in P.expand_schema(['joint1', 'j2'], list(PROFILES))}
    assert set(flat) <= set(specs)
    for name, value in flat.items():
        assert validation._check_type(specs[name], value) is None, (name, value)
    assert flat['profile.binomial.description'] == 'true'
    assert isinstance(flat['joint1.kp'], float)
    values = {**P.defaults(specs.values()), **flat}
    assert validation.validate_params(values) == []


def test_a_name_the_table_does_not_have_is_refused(monkeypatch):
    monkeypatch.setattr(param_yaml, '_JOINT_ROWS',
                        param_yaml._JOINT_ROWS + (('kp', '{joint}.p_gain'),))
    with pytest.raises(ValueError, match='joint1.p_gain is not a parameter of dob_controller'):
        param_yaml.params_yaml(JOINTS, PROFILES)
