"""``ros2 param load`` and ``ros2 param dump`` as ros2cli does them (ros2cli is not in the wheels).

Followed source (ros2/ros2cli 0.32, Jazzy):

- ``ros2param/verb/load.py`` (``LoadVerb``): ``node_name parameter_file
  [--no-use-wildcard]``; ``main`` calls ``ros2param.api.load_parameter_file(node, node_name,
  parameter_file, use_wildcard=not args.no_use_wildcard)``: ``AsyncParameterClient(node,
  node_name)``, wait for its services, ``client.load_parameter_file(parameter_file,
  use_wildcard)`` - which is ``rclpy.parameter.parameter_dict_from_yaml_file(file,
  use_wildcard)`` (the ``/**`` key unless ``--no-use-wildcard``, the node's own key always)
  sent as **one** ``SetParameters`` request with every parameter in file order - then one
  ``Set parameter X successful[: reason]`` line on stdout, or ``Set parameter X failed[:
  reason]`` on stderr, per parameter. The node's rclpy parameter service applies the request
  one parameter at a time (``set_parameters_atomically([param])``).
- ``ros2param/verb/dump.py``: ``ListParameters`` (no prefixes), the names sorted, one
  ``GetParameters`` call for all of them, each value nested on ``.`` (``insert_dict``) under
  ``{full node name: {'ros__parameters': ...}}`` and written with
  ``yaml.dump(..., default_flow_style=False)``.
"""

import time

from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.parameter import parameter_dict_from_yaml_file, parameter_value_to_python
from rclpy.parameter import PARAMETER_SEPARATOR_STRING
from rclpy.parameter_client import AsyncParameterClient
import yaml

__all__ = ['load', 'load_argv', 'streams', 'dump', 'dump_dict']


def _spin_until(executor, future, timeout):
    deadline = time.monotonic() + timeout
    while not future.done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    if not future.done():
        raise TimeoutError('no answer from the parameter services')
    return future.result()


def load_argv(argv):
    """Return ``(node_name, parameter_file, use_wildcard)`` of ``ros2 param load`` ``argv``.

    >>> load_argv(['/dob_controller', 'f.yaml'])
    ('/dob_controller', 'f.yaml', True)
    >>> load_argv(['/dob_controller', 'f.yaml', '--no-use-wildcard'])
    ('/dob_controller', 'f.yaml', False)
    """
    import argparse
    parser = argparse.ArgumentParser(prog='ros2 param load')
    parser.add_argument('node_name')
    parser.add_argument('--include-hidden-nodes', action='store_true')
    parser.add_argument('parameter_file')
    parser.add_argument('--no-use-wildcard', action='store_true')
    args = parser.parse_args(argv)
    return args.node_name, args.parameter_file, not args.no_use_wildcard


def streams(lines):
    """Split ``load``'s lines as ros2param prints them: ``{'stdout': [...], 'stderr': [...]}``."""
    out = {'stdout': [], 'stderr': []}
    for line in lines:
        failed = line.split(':', 1)[0].endswith(' failed')
        out['stderr' if failed else 'stdout'].append(line)
    return out


def load(node, executor, node_name, parameter_file, use_wildcard=True, timeout=30.0):
    """Do ``ros2 param load node_name parameter_file`` (``use_wildcard=False``: its option).

    Returns
    -------
    list of (str, bool, str)
        ``(name, successful, reason)`` per parameter, in the order sent.
    lines : list of str
        What ros2param prints.
    """
    client = AsyncParameterClient(node, node_name)
    if not client.wait_for_services(timeout_sec=timeout):
        raise RuntimeError('Could not reach parameter services')
    future = client.load_parameter_file(parameter_file, use_wildcard)
    parameters = list(parameter_dict_from_yaml_file(parameter_file, use_wildcard).values())
    response = _spin_until(executor, future, timeout)
    assert len(response.results) == len(parameters), 'Not all parameters set'
    out, lines = [], []
    for param, result in zip(parameters, response.results):
        verb = 'successful' if result.successful else 'failed'
        lines.append(f'Set parameter {param.name} {verb}'
                     + (f': {result.reason}' if result.reason else ''))
        out.append((param.name, result.successful, result.reason))
    return out, lines


def _insert_dict(dictionary, key, value):
    split = key.split(PARAMETER_SEPARATOR_STRING, 1)
    if len(split) > 1:
        if split[0] not in dictionary:
            dictionary[split[0]] = {}
        _insert_dict(dictionary[split[0]], split[1], value)
    else:
        dictionary[key] = value


def dump_dict(node, executor, node_name, timeout=30.0):
    """Return what ``ros2 param dump node_name`` writes, as the dict it dumps."""
    lister = node.create_client(ListParameters, f'{node_name}/list_parameters')
    getter = node.create_client(GetParameters, f'{node_name}/get_parameters')
    try:
        if not (lister.wait_for_service(timeout_sec=timeout)
                and getter.wait_for_service(timeout_sec=timeout)):
            raise RuntimeError('Wait for service timed out')
        names = _spin_until(executor, lister.call_async(ListParameters.Request()),
                            timeout).result.names
        names = sorted(names)
        values = _spin_until(executor, getter.call_async(GetParameters.Request(names=names)),
                             timeout).values
    finally:
        node.destroy_client(lister)
        node.destroy_client(getter)
    output = {node_name: {'ros__parameters': {}}}
    for name, pval in zip(names, values):
        _insert_dict(output[node_name]['ros__parameters'], name,
                     parameter_value_to_python(pval))
    return output


def dump(node, executor, node_name, path, timeout=30.0):
    """Write ``ros2 param dump node_name > path``; return the text."""
    text = yaml.dump(dump_dict(node, executor, node_name, timeout), default_flow_style=False)
    with open(path, 'w') as f:
        f.write(text)
    return text
