# dob_tools/set_profile.py - switch or load Q-filters on a running controller, atomically
"""Change a running controller's Q-filters through its parameter services (no ros2cli needed).

Examples::

    set_profile --profile optimal                     # active_profile := optimal, now
    set_profile --profile optimal --at-time 15.0      # ... when /clock reaches 15 s
    set_profile --params-file design/controller.yaml  # load a designed YAML atomically
    set_profile --get                                 # print the live filters

Each request is one ``set_parameters_atomically`` call: the controller validates it as a whole
and applies it bumplessly or refuses it with the reason, which is printed (exit status 1).
"""

import argparse
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rosgraph_msgs.msg import Clock

__all__ = ['main']


def _spin_until(node, future, timeout):
    deadline = time.monotonic() + timeout
    while not future.done() and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    return future.done()


def _wait_clock(node, t_target, timeout):
    now = [None]

    def on_clock(msg):
        now[0] = msg.clock.sec + 1e-9 * msg.clock.nanosec

    sub = node.create_subscription(Clock, '/clock', on_clock, 10)
    deadline = time.monotonic() + timeout
    while (now[0] is None or now[0] < t_target) and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.01)
    node.destroy_subscription(sub)
    return now[0]


def main(argv=None):
    """Run the command line; return the exit status."""
    parser = argparse.ArgumentParser(prog='set_profile', description=__doc__.split('\n')[0])
    parser.add_argument('--node', default='/dob_controller', help='controller node name')
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument('--profile', help='profile to activate (e.g. binomial, optimal)')
    group.add_argument('--params-file', help='parameter YAML to load atomically')
    group.add_argument('--get', action='store_true', help='print the live filters')
    parser.add_argument('--at-time', type=float, default=None,
                        help='wait until /clock reaches this simulated time [s]')
    parser.add_argument('--timeout', type=float, default=30.0, help='[s] for each wait')
    args, ros_args = parser.parse_known_args(argv if argv is not None else sys.argv[1:])
    rclpy.init(args=['set_profile'] + ros_args)
    node = rclpy.create_node('set_profile')
    try:
        client = AsyncParameterClient(node, args.node)
        if not client.wait_for_services(timeout_sec=args.timeout):
            print(f'set_profile: no parameter services of {args.node}', file=sys.stderr)
            return 2
        if args.get:
            fut = client.list_parameters()
            _spin_until(node, fut, args.timeout)
            names = [n for n in fut.result().result.names
                     if n.endswith(('.q_num', '.q_den')) and not n.startswith('profile.')]
            names = ['active_profile'] + sorted(names)
            fut = client.get_parameters(names)
            _spin_until(node, fut, args.timeout)
            for name, value in zip(names, fut.result().values):
                print(f'{name}: {parameter_value_to_python(value)}')
            return 0
        if args.at_time is not None:
            t = _wait_clock(node, args.at_time, args.timeout + args.at_time * 10)
            print(f'set_profile: /clock at {t} s', flush=True)
        if args.profile is not None:
            fut = client.set_parameters_atomically([Parameter('active_profile',
                                                              value=args.profile)])
        else:
            fut = client.load_parameter_file_atomically(args.params_file)
        if not _spin_until(node, fut, args.timeout):
            print('set_profile: no answer from the controller', file=sys.stderr)
            return 2
        result = fut.result().result
        if not result.successful:
            print(f'set_profile: refused: {result.reason}', file=sys.stderr)
            return 1
        print(f'set_profile: {args.node} accepted '
              f'{"active_profile = " + args.profile if args.profile else args.params_file}')
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
