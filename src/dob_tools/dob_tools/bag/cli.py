# dob_tools/bag/cli.py - ``dob_bag``: info, play, recover for rosbag2-compatible bags.
"""``dob_bag info|play|recover``: the rosbag2 basics where ``ros2 bag`` is not installed.

- ``dob_bag info BAG``: files, size, storage, duration, start/end, per-topic type, count and
  QoS, the recorder's loss report (``dob_tools.bag.loss``) and the file's integrity: every
  chunk's CRC is checked, and a damaged or torn file is reported (status 1), never "closed
  normally";
- ``dob_bag play BAG [--topics T ...] [--rate R] [--clock HZ] [--delay S]
  [--wait-for-subscribers S]``: republish (see :mod:`dob_tools.bag.play`);
- ``dob_bag recover BAG ...``: make a killed recording complete (see :mod:`dob_tools.bag.recover`);
- ``dob_bag ready TOPIC ... [--timeout S] [--recorder NODE]``: wait until a running recorder has
  matched every publisher of these topics (:func:`dob_tools.bag.readiness.wait_recorder_ready`),
  for shell scripts that must not start a loop before the recorder holds it.

Bad input (missing bag, not a bag, corrupt file, bad arguments) ends with one line naming the
file and the reason and a non-zero status (1 for a bad bag, 2 for bad arguments).
"""

import sys
import time

from dob_common.spinning import ArgumentParser

from dob_tools.bag.loss import BagLossError, read_loss
from dob_tools.bag.reader import BagError, check_integrity, open_bag

__all__ = ['info_text', 'main']


def _size(n):
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if n < 1024 or unit == 'GiB':
            return f'{n:.1f} {unit}' if unit != 'B' else f'{n} B'
        n /= 1024.0
    return f'{n} B'


def _time(ns):
    if not ns:
        return '-'
    return (time.strftime('%b %d %Y %H:%M:%S', time.gmtime(ns // 10**9))
            + f'.{ns % 10**9 // 10**6:03d} UTC ({ns / 1e9:.9f})')


def _qos_short(profiles):
    if not profiles:
        return '-'
    out = sorted({f'{p.get("reliability", "?")}/{p.get("durability", "?")}' for p in profiles})
    return ', '.join(out) + f' ({len(profiles)} publisher(s))'


def info_text(path):
    """Return the ``dob_bag info`` report of a bag as text (raises BagError / BagLossError)."""
    return _info_report(path)[0]


def _info_report(path):
    """Return (report text, integrity problems or '')."""
    bag = open_bag(path)
    loss = read_loss(bag)
    damage = check_integrity(bag)
    lines = [
        f'Files:             {", ".join(bag.files)}',
        f'Bag size:          {_size(bag.size_bytes)}',
        f'Storage id:        {bag.storage}',
        f'ROS distro:        {bag.ros_distro or "-"}',
        f'Duration:          {bag.duration_ns / 1e9:.9f} s',
        f'Start:             {_time(bag.start_ns)}',
        f'End:               {_time(bag.end_ns)}',
        f'Messages:          {bag.message_count}',
        'Topic information:',
    ]
    for t in bag.topics.values():
        lost = f' | Lost: {loss.lost(t.name)}' if loss.known else ''
        lines.append(f'  Topic: {t.name} | Type: {t.type} | Count: {t.count}{lost} | '
                     f'Serialization Format: {t.serialization_format} | '
                     f'QoS: {_qos_short(t.qos)}')
    lines.append('Integrity:         ' + (f'DAMAGED: {damage}' if damage else
                                          'every chunk read, CRCs correct'))
    if not loss.known:
        lines.append('Loss report:       none (not recorded by dob_tools recorder_node): '
                     'loss unknown')
    else:
        state = {True: 'closed normally', False: 'NOT closed normally',
                 None: 'unknown'}[loss.complete]
        if damage:
            state = 'DAMAGED after it was written (see Integrity)'
        lines.append(f'Loss report:       {loss.total} message(s) lost; recording {state}'
                     + (f'; recovered: {loss.recovered}' if loss.recovered else ''))
        for name, counts in loss.topics.items():
            if int(counts.get('lost', 0)):
                lines.append(f'  {name}: {counts}')
        lines.append(f'  detection: {loss.detection}')
    return '\n'.join(lines), damage


def _info(args):
    status = 0
    for path in args.bags:
        try:
            text, damage = _info_report(path)
            print(text, flush=True)
            if damage:
                print(f'error: {path}: damaged bag: {damage} - run: dob_bag recover {path} '
                      '(it keeps the original)', file=sys.stderr, flush=True)
                status = 1
        except (BagError, BagLossError) as err:
            print(f'error: {err}', file=sys.stderr, flush=True)
            status = 1
    return status


def _play(args):
    from dob_tools.bag.play import play
    if not args.rate > 0.0:
        print(f'dob_bag play: error: --rate must be > 0, got {args.rate}', file=sys.stderr)
        return 2
    if args.clock is not None and not args.clock > 0.0:
        print(f'dob_bag play: error: --clock must be > 0 Hz, got {args.clock}', file=sys.stderr)
        return 2
    try:
        play(args.bag, topics=args.topics, rate=args.rate, clock_hz=args.clock,
             delay=args.delay, wait_for_subscribers=args.wait_for_subscribers,
             out=lambda text: print(text, flush=True))
    except BagError as err:
        print(f'error: {err}', file=sys.stderr, flush=True)
        return 1
    return 0


def _ready(args):
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from dob_tools.bag.readiness import wait_recorder_ready
    if not args.timeout > 0.0:
        print(f'dob_bag ready: error: --timeout must be > 0, got {args.timeout}',
              file=sys.stderr)
        return 2
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node('dob_bag_ready')
        try:
            wait_recorder_ready(node, args.topics, args.timeout, recorder=args.recorder)
        except TimeoutError as err:
            print(f'error: {err}', file=sys.stderr, flush=True)
            return 1
        print(f'recorder {args.recorder} ready: ' + ', '.join(args.topics), flush=True)
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
    return 0


def _recover(args):
    from dob_tools.bag.recover import recover_bag
    status = 0
    for bag in args.bags:
        try:
            result = recover_bag(bag, keep_original=args.keep_original)
        except BagError as err:
            print(f'error: {err}', file=sys.stderr, flush=True)
            status = 1
            continue
        if result.out_dir:
            print(f'error: {bag}: {result.describe()}', file=sys.stderr, flush=True)
            status = 1
            continue
        print(f'{bag}: {result.describe()}', *(f'  {t}: {n}' for t, n in
                                               sorted(result.counts.items())), sep='\n',
              flush=True)
    return status


def main(argv=None):
    """Run ``dob_bag``; return the exit status."""
    parser = ArgumentParser(prog='dob_bag', description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest='command', metavar='{info,play,recover,ready}',
                                parser_class=ArgumentParser)
    p_info = sub.add_parser('info', help='topics, types, counts, duration, loss report')
    p_info.add_argument('bags', nargs='+', help='bag directories or .mcap files')
    p_play = sub.add_parser('play', help='republish a bag')
    p_play.add_argument('bag', help='bag directory or .mcap file')
    p_play.add_argument('--topics', nargs='+', help='only these topics')
    p_play.add_argument('--rate', type=float, default=1.0, help='speed factor (default 1)')
    p_play.add_argument('--clock', type=float, metavar='HZ', nargs='?', const=40.0,
                        help='publish /clock with the bag time (default 40 Hz)')
    p_play.add_argument('--delay', type=float, default=0.0,
                        help='seconds to wait after creating the publishers')
    p_play.add_argument('--wait-for-subscribers', type=float, default=0.0, metavar='S',
                        help='wait up to S s until every topic has a subscriber')
    p_ready = sub.add_parser('ready', help='wait until a recorder matched every publisher')
    p_ready.add_argument('topics', nargs='+', help='topics that must be recorded')
    p_ready.add_argument('--timeout', type=float, default=30.0, help='seconds (default 30)')
    p_ready.add_argument('--recorder', default='/dob_recorder',
                         help='recorder node name (default /dob_recorder)')
    p_rec = sub.add_parser('recover', help='make a killed recording complete')
    p_rec.add_argument('bags', nargs='+', help='bag directories (or their .mcap files)')
    p_rec.add_argument('--keep-original', action='store_true',
                       help='keep the cut-off file as <bag>_0.mcap.orig (hard link)')
    args = parser.parse_args(argv)
    if args.command is None:
        parser.error('a command is required: info, play, recover or ready')
    try:
        if args.command == 'info':
            return _info(args)
        if args.command == 'play':
            return _play(args)
        if args.command == 'ready':
            return _ready(args)
        return _recover(args)
    except BrokenPipeError:
        return 1


if __name__ == '__main__':
    sys.exit(main())
