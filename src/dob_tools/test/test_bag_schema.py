"""ros2msg schema text built from the ament index: each dependency once, parsable by rosbags."""

import os
import subprocess
import sys

import pytest
from rosbags.typesys.msg import get_types_from_msg

from dob_tools.bag.schema import (
    message_definition, MessageNotFoundError, msg_dependencies, normalize_type, SEPARATOR)


def split_parts(text):
    """Return [(name, text)] of a schema: root first (name None), then each 'MSG:' part."""
    chunks = text.split(SEPARATOR + '\n')
    parts = [(None, chunks[0])]
    for chunk in chunks[1:]:
        header, _, body = chunk.partition('\n')
        assert header.startswith('MSG: ')
        parts.append((header[len('MSG: '):], body))
    return parts


# Expected dependency sets, read off the .msg files by hand (sensor_msgs/JointState, dob_msgs).
EXPECTED_DEPS = {
    'sensor_msgs/msg/JointState': {'std_msgs/Header', 'builtin_interfaces/Time'},
    'dob_msgs/msg/ControllerState': {'std_msgs/Header', 'builtin_interfaces/Time',
                                     'dob_msgs/JointControlState'},
    'dob_msgs/msg/SimulatorStatus': {'std_msgs/Header', 'builtin_interfaces/Time'},
    'dob_msgs/msg/QFilter': set(),
    'rosgraph_msgs/msg/Clock': {'builtin_interfaces/Time'},
}


@pytest.mark.parametrize('type_name', sorted(EXPECTED_DEPS))
def test_each_dependency_appears_exactly_once(type_name):
    text = message_definition(type_name)
    names = [name for name, _ in split_parts(text)[1:]]
    assert len(names) == len(set(names))
    assert set(names) == EXPECTED_DEPS[type_name]
    assert text.count('MSG: ') == len(names)
    for line in text.splitlines():
        if set(line) == {'='}:
            assert len(line) == 80


@pytest.mark.parametrize('type_name', sorted(EXPECTED_DEPS))
def test_every_part_parses_with_rosbags(type_name):
    parts = split_parts(message_definition(type_name))
    for name, body in parts:
        pkg, typ = normalize_type(name or type_name)
        full = f'{pkg}/msg/{typ}'
        types = get_types_from_msg(body, full)
        assert full in types
    # the whole text too, as rosbags reads a bag's schema
    whole = get_types_from_msg(message_definition(type_name), type_name)
    assert set(whole) == {type_name} | {'/msg/'.join(normalize_type(n))
                                        for n in EXPECTED_DEPS[type_name]}


def test_fields_match_the_generated_python_message():
    # independent source: the rosidl-generated Python class of the same installed interface
    from dob_msgs.msg import ControllerState, JointControlState
    from sensor_msgs.msg import JointState
    for cls, name in ((JointState, 'sensor_msgs/msg/JointState'),
                      (ControllerState, 'dob_msgs/msg/ControllerState'),
                      (JointControlState, 'dob_msgs/msg/JointControlState')):
        types = get_types_from_msg(message_definition(name), name)
        _, fields = types[name]
        assert [f[0] for f in fields] == list(cls.get_fields_and_field_types())


def test_unqualified_names_resolve():
    text = '\n'.join([
        '# comment line with pkg/Type inside',
        'Header header',
        'Foo foo  # same package',
        'Foo[] foos',
        'Bar[<=3] bars',
        'time stamp',
        'duration span',
        'geometry_msgs/msg/Point p',
        'geometry_msgs/Point q',
        'string<=10 bounded',
        'int32[4] fixed',
        'int32 CONSTANT=3',
        'string TEXT="a # not a comment"',
    ])
    assert msg_dependencies(text, 'mypkg') == [
        'std_msgs/Header', 'mypkg/Foo', 'mypkg/Bar', 'builtin_interfaces/Time',
        'builtin_interfaces/Duration', 'geometry_msgs/Point']


def test_missing_type_names_the_file():
    with pytest.raises(MessageNotFoundError, match='share/no_such_pkg/msg/Nope.msg'):
        message_definition('no_such_pkg/msg/Nope')


def test_explicit_prefixes(tmp_path):
    msg_dir = tmp_path / 'share' / 'my_pkg' / 'msg'
    msg_dir.mkdir(parents=True)
    (msg_dir / 'Outer.msg').write_text('Inner a\nInner b\nInner[] c')
    (msg_dir / 'Inner.msg').write_text('float64 x')
    text = message_definition('my_pkg/msg/Outer', prefixes=[str(tmp_path)])
    assert text == 'Inner a\nInner b\nInner[] c\n' + SEPARATOR + '\nMSG: my_pkg/Inner\nfloat64 x\n'


@pytest.mark.ros
def test_bag_package_does_not_import_rclpy():
    code = ('import sys, dob_tools.bag, dob_tools.bag.recover; '
            'assert "rclpy" not in sys.modules, "rclpy imported"')
    subprocess.run([sys.executable, '-c', code], check=True,
                   cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
