"""What ``ros2 launch`` makes of an XML launch file's nodes, without launch (not in the wheels).

Only the part of the launch XML format that this project's launch files use is mirrored, each
from the Jazzy source it follows:

- ``<arg name default>``: ``launch/actions/declare_launch_argument.py`` (``DeclareLaunchArgument``)
  - a value given on the command line (``name:=value``) wins over the default; an argument
  without either is an error.
- ``<let name value>``: ``launch/actions/set_launch_configuration.py``
  (``SetLaunchConfiguration``).
- ``$(var name)``: ``launch/substitutions/launch_configuration.py``; ``$(find-pkg-share pkg)``:
  ``launch_ros/substitutions/find_package.py`` (``FindPackageShare``: the package's share
  directory from the ament index).
- ``if`` / ``unless``: ``launch/conditions/if_condition.py`` and
  ``launch/conditions/evaluate_condition_expression.py`` (``true``/``1`` or ``false``/``0``,
  case-insensitive; anything else is an error).
- ``<node pkg exec name>`` with ``<param from>`` and ``<param name value>``:
  ``launch_ros/actions/node.py`` (``Node.parse_nested_parameters``: every ``from`` is a parameter
  file, in order, and all name/value pairs form **one** dict after them; ``Node.
  _perform_substitutions``: ``--ros-args -r __node:=NAME``, then ``--params-file FILE`` per
  entry, the dict written by ``_create_params_file_from_dict`` as
  ``{'/NAME': {'ros__parameters': dict}}``) and ``launch_ros/utilities/evaluate_parameters.py``
  (``evaluate_parameter_dict``: a substituted value is typed with ``yaml.safe_load``; an empty
  value (``None``) is a ``TypeError``). The executable is ``lib/<pkg>/<exec>`` of the package's
  prefix (``launch_ros/substitutions/executable_in_package.py``).
"""

import os
import re
import tempfile
import xml.etree.ElementTree as ET

import yaml

__all__ = ['LaunchError', 'LaunchNode', 'nodes_of']

_SUBST = re.compile(r'\$\(([a-z-]+)\s+([^)]*)\)')


class LaunchError(ValueError):
    """What ros2 launch would refuse."""


class LaunchNode:
    """One ``<node>`` as ``ros2 launch`` starts it."""

    def __init__(self, pkg, exe, name, param_files, params):
        self.pkg, self.exe, self.name = pkg, exe, name
        self.param_files = param_files      # the `param from` paths, in order
        self.params = params                # the name/value pairs, typed as launch_ros types them

    def executable(self):
        """Return ``<prefix of pkg>/lib/<pkg>/<exec>`` (what launch_ros runs)."""
        from ament_index_python.packages import get_package_prefix
        return os.path.join(get_package_prefix(self.pkg), 'lib', self.pkg, self.exe)

    def argv(self, tmpdir=None):
        """Return the command line launch_ros builds (writes the name/value params file)."""
        argv = [self.executable(), '--ros-args', '-r', f'__node:={self.name}']
        for path in self.param_files:
            argv += ['--params-file', path]
        if self.params:
            fd, path = tempfile.mkstemp(prefix='launch_params_', suffix='.yaml', dir=tmpdir)
            with os.fdopen(fd, 'w') as f:
                yaml.dump({f'/{self.name}': {'ros__parameters': self.params}}, f,
                          default_flow_style=False)
            argv += ['--params-file', path]
        return argv


def _substitute(text, config):
    def one(match):
        kind, arg = match.group(1), match.group(2).strip()
        if kind == 'var':
            if arg not in config:
                raise LaunchError(f'launch configuration {arg!r} does not exist')
            return config[arg]
        if kind == 'find-pkg-share':
            from ament_index_python.packages import get_package_share_directory
            return get_package_share_directory(arg)
        raise LaunchError(f'substitution $({kind} ...) is not mirrored here')
    return _SUBST.sub(one, text)


def _condition(element, config):
    for attr, want in (('if', True), ('unless', False)):
        if attr in element.attrib:
            value = _substitute(element.attrib[attr], config).strip().lower()
            if value not in ('true', '1', 'false', '0'):
                raise LaunchError(f'{attr}={value!r}: expected true/false/1/0')
            if (value in ('true', '1')) != want:
                return False
    return True


def nodes_of(path, arguments=None):
    """Return the :class:`LaunchNode` list ``ros2 launch path name:=value ...`` starts.

    Parameters
    ----------
    path : str
        The launch XML file.
    arguments : dict, optional
        Command-line launch arguments (``name:=value``), as strings.
    """
    given = dict(arguments or {})
    config = {}
    nodes = []
    root = ET.parse(path).getroot()
    if root.tag != 'launch':
        raise LaunchError(f'{path}: root tag is <{root.tag}>, not <launch>')
    for element in root:
        if not _condition(element, config):
            continue
        if element.tag == 'arg':
            name = element.attrib['name']
            if name in given:
                config[name] = given[name]
            elif 'default' in element.attrib:
                config[name] = _substitute(element.attrib['default'], config)
            else:
                raise LaunchError(f'required launch argument {name!r} was not provided')
        elif element.tag == 'let':
            config[element.attrib['name']] = _substitute(element.attrib['value'], config)
        elif element.tag == 'node':
            files, params = [], {}
            for param in element.findall('param'):
                if 'from' in param.attrib:
                    files.append(_substitute(param.attrib['from'], config))
                    continue
                value = yaml.safe_load(_substitute(param.attrib['value'], config))
                if value is None:
                    raise LaunchError(f'given unnormalized parameters {param.attrib["name"]!r}')
                params[param.attrib['name']] = value
            nodes.append(LaunchNode(_substitute(element.attrib['pkg'], config),
                                    _substitute(element.attrib['exec'], config),
                                    _substitute(element.attrib['name'], config), files, params))
        else:
            raise LaunchError(f'<{element.tag}> is not mirrored here')
    return nodes
