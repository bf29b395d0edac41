"""dob_tools.param_file: the sections of a parameter file for one node, and its refusals."""

import pytest

from dob_tools.param_file import node_sections, ParamFileError, read_parameters


def _file(tmp_path, text, name='p.yaml', binary=False):
    path = tmp_path / name
    if binary:
        path.write_bytes(text)
    else:
        path.write_text(text)
    return str(path)


def test_wildcard_first_then_the_node_whatever_the_file_order(tmp_path):
    path = _file(tmp_path, 'dob_controller:\n  ros__parameters:\n    a: 1.0\n    j:\n'
                 '      kp: 2.0\n/other:\n  ros__parameters:\n    a: 9.0\n'
                 '"**":\n  ros__parameters:\n    a: 0.0\n    b: .nan\n')
    keys = [k for k, _ in node_sections(path, '/dob_controller')]
    assert keys == ['**', 'dob_controller']          # /other does not apply
    values = read_parameters([path], 'dob_controller')
    assert values['a'] == 1.0 and values['j.kp'] == 2.0    # the node's own section wins
    assert values['b'] != values['b']    # values are passed on as YAML gives them (NaN too)


def test_numbers_are_typed_as_ros_types_them(tmp_path):
    """The rcl parser reads ``1e3`` and ``1.0e300`` as doubles; YAML 1.1 as strings."""
    path = _file(tmp_path, '/**:\n  ros__parameters:\n    a: 1e3\n    b: 1.0e300\n'
                 '    c: -2.5E-3\n    d: 7\n    e: [1.0, 2e1]\n    f: 1e3x\n    g: .inf\n')
    values = read_parameters([path], 'n')
    assert values == {'a': 1000.0, 'b': 1.0e300, 'c': -2.5e-3, 'd': 7, 'e': [1.0, 20.0],
                      'f': '1e3x', 'g': float('inf')}
    assert isinstance(values['d'], int) and isinstance(values['a'], float)


def test_later_files_win(tmp_path):
    first = _file(tmp_path, '/**:\n  ros__parameters:\n    a: 1.0\n    c: 3.0\n', 'a.yaml')
    second = _file(tmp_path, '/dob_controller:\n  ros__parameters:\n    a: 1.0e300\n',
                   'b.yaml')
    assert read_parameters([first, second], '/dob_controller') == {'a': 1.0e300, 'c': 3.0}


@pytest.mark.parametrize('text, binary, words', [
    (None, False, 'cannot read'),
    (b'\xff\xfe\x00\x81binary', True, 'not a text file'),
    ('/**:\n  ros__parameters: [unclosed\n', False, 'not valid YAML (line'),
    ('- just\n- a list\n', False, 'not a ROS parameter file'),
    ('', False, 'not a ROS parameter file'),
    ('/dob_controller:\n  params: {a: 1}\n', False, "'/dob_controller' has no ros__parameters"),
    ('/dob_controller:\n  ros__parameters: 5\n', False, 'has no ros__parameters'),
    ('/other:\n  ros__parameters: {a: 1}\n', False, 'no parameters for /dob_controller'),
])
def test_refusals_are_one_line_naming_the_file(tmp_path, text, binary, words):
    if text is None:
        path = str(tmp_path / 'missing.yaml')
    else:
        path = _file(tmp_path, text, binary=binary)
    with pytest.raises(ParamFileError) as err:
        node_sections(path, 'dob_controller')
    message = str(err.value)
    assert message.startswith(path + ':') and words in message, message
    assert '\n' not in message
