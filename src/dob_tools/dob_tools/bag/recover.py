# dob_tools/bag/recover.py - make a bag whose writer was killed readable again (ROS-free).
"""Recover a bag whose writer died before :meth:`BagWriter.close` (SIGKILL, power loss).

Such an MCAP file has no summary and no footer, which indexed readers (rosbags, rosbag2) refuse.
Its data section is still a sequence of complete records up to the last flush, possibly followed
by one torn record. :func:`recover_bag` reads records in order with mcap's stream reader (chunk
CRCs checked), stops at the first incomplete or corrupt record, and rewrites the file as a
complete bag (same schemas, channels, QoS metadata, messages in file order) plus a fresh
``metadata.yaml`` - what ``ros2 bag reindex`` does for rosbag2's own bags.

Usage: ``python -m dob_tools.bag.recover <bag_dir>``
"""

import argparse
import os
import sys

from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
import yaml

from dob_tools.bag.writer import BagWriter

__all__ = ['find_mcap', 'read_salvageable', 'recover_bag']


def read_salvageable(mcap_path):
    """Return the complete records of an MCAP file, stopping at the first torn one.

    Parameters
    ----------
    mcap_path : str
        An MCAP file, complete or cut off.

    Returns
    -------
    schemas : dict
        ``{id: mcap.records.Schema}``.
    channels : dict
        ``{id: mcap.records.Channel}`` in file order.
    messages : list of mcap.records.Message
        In file order.
    complete : bool
        True if the footer was reached (the file was closed properly).

    """
    schemas, channels, messages = {}, {}, []
    complete = False
    with open(mcap_path, 'rb') as f:
        reader = StreamReader(f, validate_crcs=True)
        try:
            for record in reader.records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels.setdefault(record.id, record)
                elif isinstance(record, Message):
                    messages.append(record)
            complete = True
        except Exception:       # noqa: B902 - any torn or corrupt record ends the readable part
            # a chunk is yielded only once it was read whole and its CRC checked, so what was
            # collected is exactly the complete part of the file
            pass
    return schemas, channels, messages, complete


def find_mcap(bag_dir):
    """Return the file name of a bag's MCAP file.

    Parameters
    ----------
    bag_dir : str
        Bag directory.

    Returns
    -------
    str
        The first of ``relative_file_paths`` in ``metadata.yaml`` if that parses and the file
        exists, else the only ``*.mcap`` file of the directory.

    Raises
    ------
    FileNotFoundError
        If there is no such file, or several ``*.mcap`` and no usable ``metadata.yaml``.

    """
    try:
        with open(os.path.join(bag_dir, 'metadata.yaml'), encoding='utf-8') as f:
            info = yaml.safe_load(f)['rosbag2_bagfile_information']
        name = os.path.basename(info['relative_file_paths'][0])
        if os.path.isfile(os.path.join(bag_dir, name)):
            return name
    except (OSError, yaml.YAMLError, KeyError, IndexError, TypeError):
        pass
    found = sorted(n for n in os.listdir(bag_dir) if n.endswith('.mcap'))
    if len(found) != 1:
        raise FileNotFoundError(f'{bag_dir}: expected one .mcap file, found {found}')
    return found[0]


def recover_bag(bag_dir, keep_original=False):
    """Rewrite a bag's MCAP file as a complete file and rewrite ``metadata.yaml``.

    Parameters
    ----------
    bag_dir : str
        Bag directory written by :class:`~dob_tools.bag.writer.BagWriter`.
    keep_original : bool, optional
        Keep the cut-off file as ``<file>.mcap.orig``.

    Returns
    -------
    dict
        ``{topic: messages recovered}``.

    Raises
    ------
    FileNotFoundError
        If the bag has no MCAP file (see :func:`find_mcap`).

    """
    bag_dir = os.path.abspath(bag_dir)
    file_name = find_mcap(bag_dir)
    mcap_path = os.path.join(bag_dir, file_name)
    meta_path = os.path.join(bag_dir, 'metadata.yaml')
    schemas, channels, messages, _ = read_salvageable(mcap_path)
    orig = mcap_path + '.orig'
    os.replace(mcap_path, orig)
    if os.path.exists(meta_path):
        os.replace(meta_path, meta_path + '.orig')
    writer = BagWriter(bag_dir, file_name=file_name)
    topic_of = {}
    for cid, channel in channels.items():
        schema = schemas.get(channel.schema_id)
        if schema is None:
            continue
        qos_text = channel.metadata.get('offered_qos_profiles', '')
        qos = yaml.safe_load(qos_text) if qos_text else []
        writer.add_topic(channel.topic, schema.name, qos or [],
                         type_hash=channel.metadata.get('topic_type_hash', ''),
                         schema_text=schema.data.decode('utf-8'))
        topic_of[cid] = channel.topic
    for msg in messages:
        if msg.channel_id in topic_of:
            writer.write(topic_of[msg.channel_id], msg.data, msg.log_time, msg.publish_time,
                         msg.sequence)
    writer.close()
    counts = writer.topic_counts()
    if os.path.exists(meta_path + '.orig'):
        os.remove(meta_path + '.orig')
    if not keep_original:
        os.remove(orig)
    return counts


def main(argv=None):
    """Recover the bag directories given on the command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('bags', nargs='+', help='bag directories')
    parser.add_argument('--keep-original', action='store_true',
                        help='keep the cut-off file as <bag>_0.mcap.orig')
    args = parser.parse_args(argv)
    for bag in args.bags:
        counts = recover_bag(bag, keep_original=args.keep_original)
        print(f'{bag}: {sum(counts.values())} messages', *(f'  {t}: {n}' for t, n in
                                                           sorted(counts.items())), sep='\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
