# dob_tools/param_file.py - the sections of a ROS parameter file that apply to one node
"""Read a ROS 2 parameter file (``--params-file`` YAML) for one node, without rclpy.

A parameter file maps node keys to ``ros__parameters`` mappings::

    /**:                      # every node
      ros__parameters: {...}
    /dob_controller:          # one node (also written without the leading '/')
      ros__parameters: {...}

:func:`node_sections` returns the sections of one node in the order rclpy applies them (the
``/**`` wildcard first, then the node's own, so the node's win); :func:`flatten` turns nested
mappings into the dotted names of the parameters. Any problem is a :class:`ParamFileError`,
one line naming the file and the reason. A file is read only if it is a regular file of at most
4 MiB whose YAML has at most 200000 nodes with its aliases expanded
(:func:`dob_common.files.load_yaml`): a FIFO, a device or a directory is refused at once.
"""

import re

from dob_common.files import InputFileError, load_yaml
import yaml

__all__ = ['ParamFileError', 'flatten', 'node_sections', 'read_parameters']

WILDCARD = '/**'


class _Loader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that reads numbers as rcl's parameter parser does.

    PyYAML follows YAML 1.1, where ``1e3`` and ``1.0e300`` (no dot, or no exponent sign) are
    strings; rcl (``strtod``) reads them as doubles, so a file that a node loads fine would
    otherwise send a string to it.
    """


_Loader.add_implicit_resolver('tag:yaml.org,2002:float', re.compile(r"""^(?:
     [-+]?[0-9][0-9_]*\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+
    |[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""", re.X), list('-+0123456789.'))


class ParamFileError(ValueError):
    """A parameter file cannot be used: one line, ``<path>: <reason>``."""


def _node_key(key):
    """Return ``key`` as a fully qualified node key: ``'dob_controller'`` -> ``/dob_controller``.

    >>> _node_key('dob_controller'), _node_key('/**'), _node_key('**'), _node_key('/ns/n/')
    ('/dob_controller', '/**', '/**', '/ns/n')
    """
    return '/' + str(key).strip('/')


def node_sections(path, node):
    """Return the ``(key, ros__parameters)`` sections of ``path`` that apply to ``node``.

    Parameters
    ----------
    path : str
        The parameter file.
    node : str
        Fully qualified node name, with or without the leading ``/`` (``dob_controller``,
        ``/ns/dob_controller``); the keys ``/**`` and the node's, each with or without the
        leading ``/``, apply to it.

    Returns
    -------
    list of (str, dict)
        The wildcard sections first, then the node's, each in file order: later ones win.

    Raises
    ------
    ParamFileError
        Unreadable file, not YAML, not a mapping of node keys, a section of the node without a
        ``ros__parameters`` mapping, no section for the node.
    """
    try:
        doc = load_yaml(path, loader=_Loader)
    except InputFileError as err:
        raise ParamFileError(str(err)) from None
    if not isinstance(doc, dict):
        raise ParamFileError(f'{path}: not a ROS parameter file (no <node>: ros__parameters:)')
    full = _node_key(node)
    wildcard, own = [], []
    for key, section in doc.items():
        which = {WILDCARD: wildcard, full: own}.get(_node_key(key))
        if which is None:
            continue
        if not isinstance(section, dict) or not isinstance(section.get('ros__parameters'),
                                                           dict):
            raise ParamFileError(f'{path}: key {key!r} has no ros__parameters mapping')
        which.append((str(key), section['ros__parameters']))
    if not wildcard and not own:
        raise ParamFileError(f'{path}: no parameters for {full} or {WILDCARD} (keys: '
                             f'{", ".join(map(str, doc)) or "none"})')
    return wildcard + own


def flatten(tree, prefix='', out=None):
    """Return the nested mapping ``tree`` as ``{dotted name: value}`` (into ``out`` if given).

    >>> flatten({'joint1': {'kp': 1.0, 'q': {'num': [1.0]}}, 'rate_hz': 1000.0})
    {'joint1.kp': 1.0, 'joint1.q.num': [1.0], 'rate_hz': 1000.0}
    """
    out = {} if out is None else out
    for key, val in tree.items():
        name = f'{prefix}{key}'
        if isinstance(val, dict):
            flatten(val, name + '.', out)
        else:
            out[name] = val
    return out


def read_parameters(paths, node):
    """Return the parameters of ``node`` from layered parameter files (later files win).

    Parameters
    ----------
    paths : list of str
        Files, in the order given to the node (``--params-file`` after ``--params-file``).
    node : str
        Node name, as for :func:`node_sections`.

    Returns
    -------
    dict
        Flat ``name -> value`` (YAML values, not type-checked).

    Raises
    ------
    ParamFileError
        As :func:`node_sections`, for the first file that cannot be used.
    """
    out = {}
    for path in paths:
        for _, params in node_sections(path, node):
            flatten(params, out=out)
    return out
