# dob_tools/set_profile.py - switch or load Q-filters on a running controller, atomically
"""Change a running controller's Q-filters through its parameter services (no ros2cli needed).

Examples::

    set_profile --profile optimal                     # active_profile := optimal, now
    set_profile --profile optimal --at-time 15.0      # ... sent when /clock reaches 15 s
    set_profile --profile optimal --switch-at 15.0    # sent now, live at the state of 15 s
    set_profile --params-file design/dob_params.yaml  # load a designed YAML atomically
    set_profile --get                                 # print the live filters

Each request is one ``set_parameters_atomically`` call: the controller validates it as a whole
and applies it bumplessly or refuses it with the reason, which is printed (exit status 1).
``--at-time`` waits for the simulated time, then sends the request (a live request, as on a
real arm: it goes live when it reaches the loop); ``--switch-at`` sends it at once with the
controller's ``switch_at``, which holds it back to the first state stamped at or after that
time (the same instant in every run).

``--params-file`` takes any ROS parameter file of the controller: the designer's (``/**``
key), ``config/paper_dob.yaml``, a ``ros2 param dump`` (``/dob_controller`` key); the ``/**``
section and the section of the node (with or without the leading ``/``) are merged, the node's
winning. The controller accepts its fixed parameters (``joints``, ``rate_hz``, ``profiles``,
limits) at their running values and refuses a different one by name (it can only change with a
restart). A bad argument, file or answer ends with one line on stderr
and a non-zero status: 2 for usage, files and communication, 1 for a refusal. SIGINT or SIGTERM
at any moment (also while it waits) ends it at once with 130 or 143: the change was not made,
or its outcome is unknown (:func:`dob_common.spinning.run_tool`).
"""

import argparse
import math
import sys
import time

from dob_common.spinning import ArgumentParser, run_tool

from dob_tools.param_file import ParamFileError, read_parameters

__all__ = ['main']


class _Fail(Exception):
    """One-line failure: message and exit status."""

    def __init__(self, message, status=2):
        super().__init__(message)
        self.status = status


def _spin_until(node, future, timeout):
    import rclpy
    deadline = time.monotonic() + timeout
    while not future.done() and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    if not future.done():
        raise _Fail('set_profile: no answer from the controller')
    return future.result()


def _wait_clock(node, t_target, timeout):
    import rclpy
    from rosgraph_msgs.msg import Clock
    now = [None]

    def on_clock(msg):
        now[0] = msg.clock.sec + 1e-9 * msg.clock.nanosec

    sub = node.create_subscription(Clock, '/clock', on_clock, 10)
    deadline = time.monotonic() + timeout
    while (now[0] is None or now[0] < t_target) and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.01)
    node.destroy_subscription(sub)
    return now[0]


def file_parameters(path, node_name):
    """Return the parameters of ``path`` for ``node_name`` (:mod:`dob_tools.param_file`).

    Returns
    -------
    list of rclpy.parameter.Parameter

    Raises
    ------
    _Fail
        Unreadable file, not YAML, not a ROS parameter file, no section for the node, a
        value that is no parameter value.
    """
    from rclpy.parameter import Parameter
    try:
        values = read_parameters([path], node_name)
    except ParamFileError as err:
        raise _Fail(f'set_profile: {err}') from None
    out = []
    for name, value in values.items():
        try:
            out.append(Parameter(name, value=value))
        except (TypeError, ValueError) as err:
            raise _Fail(f'set_profile: {path}: key {name}: not a parameter value '
                        f'({err})') from None
    return out


def _python(value):
    from rclpy.parameter import parameter_value_to_python
    return parameter_value_to_python(value)


def _positive(text):
    value = float(text)
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f'must be a finite number > 0, got {text!r}')
    return value


def _time(text):
    value = float(text)
    if not (math.isfinite(value) and value >= 0.0):
        raise argparse.ArgumentTypeError(f'must be a finite time >= 0 s, got {text!r}')
    return value


def main(argv=None):
    """Run the command line; return the exit status (signals: :func:`run_tool`)."""
    return run_tool(_main, argv)


def _main(argv):
    parser = ArgumentParser(prog='set_profile', description=__doc__.split('\n')[0])
    parser.add_argument('--node', default='/dob_controller', help='controller node name')
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument('--profile', help='profile to activate (e.g. binomial, optimal)')
    group.add_argument('--params-file', help='parameter YAML to load atomically')
    group.add_argument('--get', action='store_true', help='print the live filters')
    when = parser.add_mutually_exclusive_group()
    when.add_argument('--at-time', type=_time, default=None,
                      help='wait until /clock reaches this simulated time [s], then send')
    when.add_argument('--switch-at', type=_time, default=None,
                      help="send now with the controller's switch_at: live at the first "
                      'state stamped at or after this time [s]')
    parser.add_argument('--timeout', type=_positive, default=30.0, help='[s] for each wait')
    args, ros_args = parser.parse_known_args(argv if argv is not None else sys.argv[1:])
    try:
        return _run(args, ros_args)
    except _Fail as err:
        print(str(err), file=sys.stderr)
        return err.status


def _run(args, ros_args):
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from rclpy.signals import SignalHandlerOptions
    if args.params_file is not None:
        file_parameters(args.params_file, args.node)        # a bad file fails before ROS
    try:
        rclpy.init(args=['set_profile'] + ros_args,
                   signal_handler_options=SignalHandlerOptions.NO)   # ours: run_tool's
    except Exception as err:  # noqa: B902 - rclpy raises its own RCLError for bad ROS args
        raise _Fail(f'set_profile: bad ROS arguments {ros_args}: {err}') from None
    node = rclpy.create_node('set_profile')
    try:
        client = AsyncParameterClient(node, args.node)
        if not client.wait_for_services(timeout_sec=args.timeout):
            raise _Fail(f'set_profile: no parameter services of {args.node}')
        if args.get:
            names = _spin_until(node, client.list_parameters(), args.timeout).result.names
            names = ['active_profile'] + sorted(
                n for n in names if n.endswith(('.q_num', '.q_den'))
                and not n.startswith('profile.'))
            values = _spin_until(node, client.get_parameters(names), args.timeout).values
            for name, value in zip(names, values):
                print(f'{name}: {_python(value)}')
            return 0
        if args.at_time is not None:
            t = _wait_clock(node, args.at_time, args.timeout + args.at_time * 10)
            print(f'set_profile: /clock at {t} s', flush=True)
        if args.profile is not None:
            request = [Parameter('active_profile', value=args.profile)]
        else:
            request = file_parameters(args.params_file, args.node)
            if not request:
                raise _Fail(f'set_profile: {args.params_file} holds no parameters')
        if args.switch_at is not None:
            request.insert(0, Parameter('switch_at', value=float(args.switch_at)))
        result = _spin_until(node, client.set_parameters_atomically(request),
                             args.timeout).result
        if not result.successful:
            raise _Fail(f'set_profile: refused: {result.reason}', status=1)
        what = ('active_profile = ' + args.profile if args.profile
                else f'{args.params_file} ({len(request)} parameters)')
        if args.switch_at is not None:
            what += f', live from the state stamped {args.switch_at:g} s'
        print(f'set_profile: {args.node} accepted {what}'
              + (f' ({result.reason})' if result.reason else ''))
        return 0
    except ExternalShutdownException:
        return 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
