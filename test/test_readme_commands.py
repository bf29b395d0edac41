"""Every ``ros2`` command of the READMEs and docs/ is one that Jazzy's CLI accepts.

ros2cli, ros2launch and rosbag2 are not in the PyPI wheels, so each verb the docs use is
rebuilt here as the argparse parser of its Jazzy source (ros2cli 0.32, rosbag2 0.26, launch_ros
0.26; file and function named at each), and every command line of the docs must parse. What
the command names must exist too: the executable, the launch file and its arguments, the node,
the parameter (from the node's own table).
"""

import argparse
import glob
import os
import re
import shlex
import xml.etree.ElementTree as ET

from ament_index_python.packages import get_package_prefix, get_package_share_directory
import pytest
from ros_harness import WORKSPACE

DOCS = sorted(glob.glob(os.path.join(WORKSPACE, 'README.md'))
              + glob.glob(os.path.join(WORKSPACE, 'src', '*', 'README.md'))
              + glob.glob(os.path.join(WORKSPACE, 'docs', '*.md')))


class _Refused(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise _Refused(message)


def _strategy(parser):
    # ros2cli/ros2cli/node/strategy.py: add_arguments
    parser.add_argument('--spin-time', type=float)
    parser.add_argument('-s', '--use-sim-time', action='store_true')
    parser.add_argument('--no-daemon', action='store_true')


def _param_verbs(sub):
    # ros2param/ros2param/verb/set.py: SetVerb.add_arguments (Jazzy: one name, one value)
    p = sub.add_parser('set')
    _strategy(p)
    p.add_argument('node_name')
    p.add_argument('--include-hidden-nodes', action='store_true')
    p.add_argument('parameter_name')
    p.add_argument('value')
    # ros2param/ros2param/verb/get.py: GetVerb.add_arguments
    p = sub.add_parser('get')
    _strategy(p)
    p.add_argument('node_name')
    p.add_argument('--include-hidden-nodes', action='store_true')
    p.add_argument('parameter_name')
    p.add_argument('--hide-type', action='store_true')
    # ros2param/ros2param/verb/load.py: LoadVerb.add_arguments (Jazzy: --no-use-wildcard;
    # main passes use_wildcard=not args.no_use_wildcard to api.load_parameter_file)
    p = sub.add_parser('load')
    _strategy(p)
    p.add_argument('node_name')
    p.add_argument('--include-hidden-nodes', action='store_true')
    p.add_argument('parameter_file')
    p.add_argument('--no-use-wildcard', action='store_true')
    # ros2param/ros2param/verb/dump.py: DumpVerb.add_arguments (prints to stdout;
    # --output-dir and --print deprecated)
    p = sub.add_parser('dump')
    _strategy(p)
    p.add_argument('node_name')
    p.add_argument('--include-hidden-nodes', action='store_true')
    p.add_argument('--output-dir')
    p.add_argument('--print', action='store_true')
    # ros2param/ros2param/verb/describe.py: DescribeVerb.add_arguments
    p = sub.add_parser('describe')
    _strategy(p)
    p.add_argument('node_name')
    p.add_argument('--include-hidden-nodes', action='store_true')
    p.add_argument('parameter_names', nargs='+')
    # ros2param/ros2param/verb/list.py: ListVerb.add_arguments
    p = sub.add_parser('list')
    _strategy(p)
    p.add_argument('node_name', nargs='?')
    p.add_argument('--include-hidden-nodes', action='store_true')
    p.add_argument('--param-prefixes', nargs='+', default=[])
    p.add_argument('--param-type', action='store_true')
    p.add_argument('--filter')


def parser():
    """Return the ``ros2`` parser of the verbs the docs use."""
    top = _Parser(prog='ros2')
    cmds = top.add_subparsers(dest='command', required=True, parser_class=_Parser)
    # ros2run/ros2run/command/run.py: RunCommand.add_arguments
    p = cmds.add_parser('run')
    p.add_argument('--prefix')
    p.add_argument('package_name')
    p.add_argument('executable_name')
    p.add_argument('argv', nargs=argparse.REMAINDER)
    # ros2launch/ros2launch/command/launch.py: LaunchCommand.add_arguments
    p = cmds.add_parser('launch')
    p.add_argument('-n', '--noninteractive', action='store_true')
    p.add_argument('-d', '--debug', action='store_true')
    p.add_argument('-p', '--print', '--print-description', action='store_true')
    p.add_argument('-s', '--show-args', '--show-arguments', action='store_true')
    p.add_argument('-a', '--show-all-subprocesses-output', action='store_true')
    p.add_argument('--launch-prefix')
    p.add_argument('--launch-prefix-filter')
    p.add_argument('package_name')
    p.add_argument('launch_file_name')
    p.add_argument('launch_arguments', nargs='*')
    p = cmds.add_parser('param')
    _param_verbs(p.add_subparsers(dest='verb', required=True, parser_class=_Parser))
    # ros2topic/ros2topic/verb/echo.py: EchoVerb.add_arguments (the options listed here)
    p = cmds.add_parser('topic')
    topic = p.add_subparsers(dest='verb', required=True, parser_class=_Parser)
    e = topic.add_parser('echo')
    _strategy(e)
    e.add_argument('topic_name')
    e.add_argument('message_type', nargs='?')
    for flag in ('--csv', '--no-arr', '--no-str', '--flow-style', '--no-lost-messages',
                 '--raw', '--once', '--include-message-info'):
        e.add_argument(flag, action='store_true')
    e.add_argument('-f', '--full-length', action='store_true')
    e.add_argument('-l', '--truncate-length', type=int)
    e.add_argument('--field')
    e.add_argument('--qos-profile')
    e.add_argument('--qos-depth', type=int)
    e.add_argument('--qos-reliability')
    e.add_argument('--qos-durability')
    # ros2node/ros2node/verb/info.py: InfoVerb.add_arguments
    p = cmds.add_parser('node')
    node = p.add_subparsers(dest='verb', required=True, parser_class=_Parser)
    i = node.add_parser('info')
    _strategy(i)
    i.add_argument('node_name')
    i.add_argument('--include-hidden', action='store_true')
    # rosbag2/ros2bag/ros2bag/verb/record.py: RecordVerb.add_arguments (the options listed)
    p = cmds.add_parser('bag')
    bag = p.add_subparsers(dest='verb', required=True, parser_class=_Parser)
    r = bag.add_parser('record')
    r.add_argument('topics', nargs='*')
    r.add_argument('-a', '--all', action='store_true')
    r.add_argument('--all-topics', action='store_true')
    r.add_argument('-e', '--regex')
    r.add_argument('-x', '--exclude-regex')
    r.add_argument('-o', '--output')
    r.add_argument('-s', '--storage')
    r.add_argument('-d', '--max-bag-duration', type=int)
    r.add_argument('-b', '--max-bag-size', type=int)
    r.add_argument('--use-sim-time', action='store_true')
    # ros2bag/verb/info.py, play.py, reindex.py: one bag path
    for verb in ('info', 'play', 'reindex'):
        bag.add_parser(verb).add_argument('bag_path')
    return top


def _node_tables():
    from dob_controller import params as controller
    from dob_tools.bag import recorder as recorder_node
    from flexible_arm_sim import params as sim
    return {'/dob_controller': [s.name for s in controller.SCHEMA + controller.PROFILE_SCHEMA],
            '/flexible_arm_sim': [s.name for s in sim.NODE_SCHEMA],
            '/dob_recorder': [s.name for s in recorder_node.SCHEMA]}


def _declared(node, name):
    if name == 'use_sim_time':
        return True
    for row in _node_tables()[node]:
        pattern = re.escape(row).replace(r'\{joint\}', r'[A-Za-z_]\w*').replace(
            r'\{profile\}', r'[A-Za-z_]\w*')
        if re.fullmatch(pattern, name) or re.fullmatch(r'profile\.\w+\.' + pattern, name):
            return True
    return False


_SPAN = re.compile(r'`(ros2 [^`]+)`')


def commands():
    """Return ``[(doc:line, command)]`` of every ros2 command in the docs' code."""
    out = []
    for doc in DOCS:
        rel = os.path.relpath(doc, WORKSPACE)
        block = False
        with open(doc, encoding='utf-8') as f:
            lines = f.read().split('\n')
        for n, line in enumerate(lines, 1):
            if line.startswith('```'):
                block = not block
                continue
            if block:
                text = line.split(' #')[0].strip()
                if text.startswith('ros2 '):
                    out.append((f'{rel}:{n}', text))
                continue
            for span in _SPAN.findall(line):
                # prose that names a verb ("ros2 run ...", "ros2 bag info/play") is no command
                words = span.split()
                if ('...' in span or '|' in span or '<' in span or len(words) < 4
                        or any('/' in w for w in words[1:3])):
                    continue
                out.append((f'{rel}:{n}', span))
    return out


COMMANDS = commands()


def test_the_docs_have_commands():
    verbs = {c.split()[1] for _, c in COMMANDS}
    assert {'launch', 'param', 'topic', 'bag'} <= verbs, verbs


@pytest.mark.parametrize('where, command', COMMANDS, ids=[w for w, _ in COMMANDS])
def test_command_parses_and_names_what_exists(where, command):
    argv = shlex.split(command.split(' > ')[0])[1:]
    try:
        args = parser().parse_args(argv)
    except _Refused as err:
        pytest.fail(f'{where}: `{command}`: ros2: error: {err}')
    if args.command == 'run':
        path = os.path.join(get_package_prefix(args.package_name), 'lib', args.package_name,
                            args.executable_name)
        assert os.access(path, os.X_OK), f'{where}: no executable {path}'
    elif args.command == 'launch':
        path = os.path.join(get_package_share_directory(args.package_name), 'launch',
                            args.launch_file_name)
        assert os.path.isfile(path), f'{where}: no launch file {path}'
        declared = {a.attrib['name'] for a in ET.parse(path).getroot().iter('arg')}
        given = {a.split(':=')[0] for a in args.launch_arguments}
        assert all(':=' in a for a in args.launch_arguments), where
        assert given <= declared, f'{where}: undeclared launch arguments {given - declared}'
    elif args.command == 'param':
        assert args.node_name in _node_tables(), f'{where}: unknown node {args.node_name}'
        names = ([args.parameter_name] if args.verb in ('set', 'get') else
                 args.parameter_names if args.verb == 'describe' else [])
        for name in names:
            assert _declared(args.node_name, name), f'{where}: {args.node_name} has no {name}'


def test_the_parser_refuses_what_jazzy_refuses():
    for argv in (['param', 'load', '--use-wildcard', '/dob_controller', 'f.yaml'],
                 ['param', 'set', '/dob_controller', 'active_profile'],
                 ['launch', 'dob_tools'.replace('dob_tools', '')],
                 ['bag', 'record', '--storage-id']):
        with pytest.raises(_Refused):
            parser().parse_args(argv)
    args = parser().parse_args(['param', 'load', '/dob_controller', 'f.yaml'])
    assert not args.no_use_wildcard             # Jazzy: the /** entries are applied


def test_an_undeclared_parameter_is_seen():
    assert _declared('/dob_controller', 'joint1.q_num')
    assert _declared('/dob_controller', 'profile.optimal.joint2.q_den')
    assert not _declared('/dob_controller', 'joint1.q_numerator')


def test_the_param_mimic_loads_as_jazzy_does():
    from helpers import ros2param_mimic as ros2param
    assert ros2param.load_argv(['/dob_controller', 'f.yaml']) == ('/dob_controller', 'f.yaml',
                                                                  True)
    assert ros2param.load_argv(['/dob_controller', 'f.yaml', '--no-use-wildcard'])[2] is False
    lines = ['Set parameter joint1.kp successful', 'Set parameter joints failed: read-only']
    assert ros2param.streams(lines) == {'stdout': lines[:1], 'stderr': lines[1:]}
