"""Shared helpers of the hostile-input tests: CLIs as processes, tree digests, damaged bags."""

import hashlib
import os
import subprocess
import sys

from dob_tools.bag.writer import BagWriter, qos_dict

T0 = 1_700_000_000_000_000_000
PERIOD = 1_000_000
QOS = [qos_dict(history='unknown', depth=0)]
STRING_TYPE = 'std_msgs/msg/String'


def run_cli(module, argv, timeout=120):
    """Run ``module.main(argv)`` in a fresh interpreter; return ``(status, stdout, stderr)``.

    The timeout turns a CLI that blocks (a FIFO read, a runaway expansion) into a failure
    instead of a hung test run.
    """
    code = f'import sys; from {module} import main; sys.exit(main(sys.argv[1:]))'
    res = subprocess.run([sys.executable, '-c', code] + [str(a) for a in argv],
                         capture_output=True, text=True, timeout=timeout)
    return res.returncode, res.stdout, res.stderr


def assert_refused(result, status, needle, names):
    """Assert the exit status, no traceback, and one stderr line with ``needle`` and ``names``."""
    code, out, err = result
    assert code == status, (code, out[-2000:], err[-2000:])
    assert 'Traceback' not in err, err
    lines = [line for line in err.splitlines() if needle in line]
    assert lines, (needle, err)
    assert str(names) in lines[0], (names, lines[0])


def tree_digest(path):
    """Return ``{relative path: sha256}`` of every file under ``path`` (``{}`` if absent)."""
    out = {}
    for root, _, files in os.walk(path):
        for name in files:
            full = os.path.join(root, name)
            if os.path.islink(full) or not os.path.isfile(full):
                out[os.path.relpath(full, path)] = 'not a regular file'
                continue
            with open(full, 'rb') as f:
                out[os.path.relpath(full, path)] = hashlib.sha256(f.read()).hexdigest()
    return out


def string_cdr(i):
    """Return the CDR bytes of ``std_msgs/String(data=str(i))`` (no rclpy needed)."""
    text = str(i).encode() + b'\0'
    return b'\x00\x01\x00\x00' + len(text).to_bytes(4, 'little') + text


def string_bag(path, n=2575, chunk_size=4000, close=True, complete='true'):
    """Write a bag of ``n`` numbered String messages in many small chunks; return its file."""
    writer = BagWriter(path, chunk_size=chunk_size)
    writer.add_topic('/s', STRING_TYPE, QOS)
    for i in range(n):
        writer.write('/s', string_cdr(i), T0 + i * PERIOD)
    writer.set_custom_data('dob_recorder.loss', '{"/s": {"lost": 0, "dds": 0, "sequence": 0, '
                           '"queue": 0}}')
    writer.set_custom_data('dob_recorder.complete', complete)
    if close:
        writer.close()
    else:
        writer.flush()
        writer.abort()
    return os.path.join(path, f'{os.path.basename(path)}_0.mcap')


def chunks(mcap_path):
    """Return the chunk indexes (offset, length) of a closed MCAP file, in file order."""
    from mcap.reader import make_reader
    with open(mcap_path, 'rb') as f:
        summary = make_reader(f).get_summary()
    return sorted((c.chunk_start_offset, c.chunk_length) for c in summary.chunk_indexes)


def overwrite_mid_chunk(mcap_path, which=None, nbytes=64):
    """Overwrite ``nbytes`` in the middle of one chunk (default the middle one); its index."""
    found = chunks(mcap_path)
    k = len(found) // 2 if which is None else which
    offset, length = found[k]
    with open(mcap_path, 'r+b') as f:
        f.seek(offset + length // 2)
        f.write(b'\xa5' * nbytes)
    return k


def texts(bag_dir):
    """Return the String payloads of a bag's messages as ints, in log-time order."""
    from dob_tools.bag.reader import open_bag
    return [int(data[8:-1]) for _, _, _, data in open_bag(bag_dir).messages()]
