# dob_tools/bag/schema.py - ros2msg schema text of a message type, from the ament index.
"""Build the ``ros2msg`` schema text rosbag2 stores for a message type.

The text is the type's ``.msg`` file followed, for every type it depends on (each exactly once,
depth first in order of first use), by a line of 80 ``=``, a line ``MSG: pkg/Type`` and that
type's ``.msg`` file. The files are looked up as ``share/<pkg>/msg/<Type>.msg`` under each prefix
of ``AMENT_PREFIX_PATH``, as rosbag2's local message definition source does.

Hand-written on purpose (10.7): ``rosbags.typesys.generate_msgdef`` regenerates the text from
parsed types (comments and original layout lost) and only for types registered in its store,
which would have to be parsed from these same files first; ``mcap_ros2.writer`` takes the text
as given. This module gives rosbag2's exact text for any installed type; ``rosbags`` parses it
back (tested in ``test_bag_schema.py``).
"""

import os
import re

__all__ = ['MessageNotFoundError', 'SEPARATOR', 'find_msg_file', 'message_definition',
           'msg_dependencies', 'normalize_type']

SEPARATOR = '=' * 80

# Field types that are not messages (ROS 2 primitives, plus the ROS 1 aliases the parsers accept).
_PRIMITIVES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string', 'wstring'))
# Unqualified names that do not live in the current package.
_ALIASES = {
    'Header': 'std_msgs/Header',
    'time': 'builtin_interfaces/Time',
    'duration': 'builtin_interfaces/Duration',
}


class MessageNotFoundError(LookupError):
    """No ``share/<pkg>/msg/<Type>.msg`` for a type under any ament prefix."""


def normalize_type(type_name):
    """Return ``('pkg', 'Type')`` for ``'pkg/msg/Type'`` or ``'pkg/Type'``.

    Parameters
    ----------
    type_name : str
        Message type name.

    Returns
    -------
    tuple of str
        Package and type name.

    Raises
    ------
    ValueError
        If the name has neither form.

    Examples
    --------
    >>> normalize_type('sensor_msgs/msg/JointState')
    ('sensor_msgs', 'JointState')

    """
    parts = type_name.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise ValueError(f'not a message type name: {type_name!r} (expected pkg/msg/Type)')


def _prefixes(prefixes):
    if prefixes is None:
        prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    return list(prefixes)


def find_msg_file(type_name, prefixes=None):
    """Return the path of a type's ``.msg`` file (first ament prefix that has it).

    Parameters
    ----------
    type_name : str
        ``'pkg/msg/Type'`` or ``'pkg/Type'``.
    prefixes : list of str, optional
        Install prefixes to search; default ``AMENT_PREFIX_PATH``.

    Returns
    -------
    str
        Path of ``<prefix>/share/<pkg>/msg/<Type>.msg``.

    Raises
    ------
    MessageNotFoundError
        If no prefix has the file.

    """
    pkg, name = normalize_type(type_name)
    searched = _prefixes(prefixes)
    for prefix in searched:
        path = os.path.join(prefix, 'share', pkg, 'msg', name + '.msg')
        if os.path.isfile(path):
            return path
    raise MessageNotFoundError(
        f'{pkg}/msg/{name}: no share/{pkg}/msg/{name}.msg under {searched or "(no prefixes)"}')


def _field_type(line):
    """Return the type token of a field or constant line, or None for blank/comment lines."""
    line = line.strip()
    if not line or line.startswith('#'):
        return None
    token = line.split()[0]
    token = re.sub(r'\[[^\]]*\]$', '', token)     # T[], T[3], T[<=3]
    return re.sub(r'<=\d+$', '', token)           # string<=10


def msg_dependencies(text, package):
    r"""Return the message types a ``.msg`` text uses directly, as ``'pkg/Type'``, in order.

    Parameters
    ----------
    text : str
        Contents of a ``.msg`` file.
    package : str
        Package of that file: unqualified type names resolve to it (``Header`` and the ROS 1
        ``time``/``duration`` resolve to ``std_msgs``/``builtin_interfaces``).

    Returns
    -------
    list of str
        Each dependency once, in order of first use.

    Examples
    --------
    >>> msg_dependencies('std_msgs/Header header\nJointControlState[] joints', 'dob_msgs')
    ['std_msgs/Header', 'dob_msgs/JointControlState']

    """
    deps = []
    for line in text.splitlines():
        token = _field_type(line)
        if token is None or token in _PRIMITIVES:
            continue
        if token in _ALIASES:
            dep = _ALIASES[token]
        elif '/' in token:
            dep = '/'.join(normalize_type(token))
        else:
            dep = f'{package}/{token}'
        if dep not in deps:
            deps.append(dep)
    return deps


def _read(type_name, prefixes):
    with open(find_msg_file(type_name, prefixes), encoding='utf-8') as f:
        return f.read()


def message_definition(type_name, prefixes=None):
    """Return the ``ros2msg`` schema text of a type, with every dependency exactly once.

    Parameters
    ----------
    type_name : str
        ``'pkg/msg/Type'`` (or ``'pkg/Type'``).
    prefixes : list of str, optional
        Install prefixes to search; default ``AMENT_PREFIX_PATH``.

    Returns
    -------
    str
        The type's ``.msg`` text, then for each dependency ``SEPARATOR``, ``MSG: pkg/Type`` and
        its ``.msg`` text; every part ends with a newline.

    Raises
    ------
    MessageNotFoundError
        If the type or one of its dependencies has no ``.msg`` file.

    """
    pkg, name = normalize_type(type_name)
    root = f'{pkg}/{name}'
    texts = {root: _read(root, prefixes)}
    order = []

    def visit(type_key):
        dep_pkg = type_key.split('/')[0]
        for dep in msg_dependencies(texts[type_key], dep_pkg):
            if dep == root or dep in texts:
                continue
            texts[dep] = _read(dep, prefixes)
            order.append(dep)
            visit(dep)

    visit(root)
    parts = [_ended(texts[root])]
    for dep in order:
        parts.append(f'{SEPARATOR}\nMSG: {dep}\n{_ended(texts[dep])}')
    return ''.join(parts)


def _ended(text):
    return text if text.endswith('\n') else text + '\n'
