# dob_common/files.py - the one bounded reader and atomic writer of every CLI's files (ROS-free).
"""Read input files with a bound checked before any work; write results that never lie.

- :func:`check_regular` refuses at once, by name, what is not a regular file (a FIFO, a device,
  a directory, a socket) and a file larger than the bound, from ``os.stat`` alone;
- :func:`read_regular` opens with ``O_NONBLOCK`` (a FIFO swapped in after the check cannot
  block), checks the open file again (``fstat``) and reads at most the bound;
- :func:`load_yaml` does that, then composes the YAML and counts its nodes *as the aliases
  expand* (an alias counts its whole target again) before constructing anything, so an alias
  chain ("billion laughs") or a recursive alias is refused in milliseconds;
- :func:`check_output_dir` refuses, before any work, an output folder that cannot be made or
  written (a regular file on its path, a read-only file system), creating nothing;
- :func:`write_atomic` writes a temporary file in the same directory, fsyncs it and renames it
  over the target, so a full or read-only disk leaves the old file or none, never a truncated
  one.

Every refusal is an :class:`InputFileError` (a ``ValueError``) whose text is one line naming
the file and the reason.
"""

import contextlib
import os
import stat
import tempfile

__all__ = ['InputFileError', 'MAX_YAML_BYTES', 'MAX_YAML_NODES', 'check_output_dir',
           'check_regular', 'load_yaml', 'parse_yaml', 'read_regular', 'write_atomic']

MAX_YAML_BYTES = 4 * 1024 * 1024    # a spec, experiment, parameter or metadata file
MAX_YAML_NODES = 200_000            # YAML nodes after alias expansion

_KINDS = ((stat.S_ISDIR, 'a directory'), (stat.S_ISFIFO, 'a FIFO'),
          (stat.S_ISCHR, 'a character device'), (stat.S_ISBLK, 'a block device'),
          (stat.S_ISSOCK, 'a socket'))


class InputFileError(ValueError):
    """An input file refused before or while reading it: one line naming the file."""


def _mib(n):
    return f'{n / 1048576:.1f} MiB' if n >= 1048576 else f'{n} bytes'


def _check_stat(path, st, max_bytes):
    if not stat.S_ISREG(st.st_mode):
        kind = next((name for test, name in _KINDS if test(st.st_mode)), 'not a regular file')
        raise InputFileError(f'{path}: cannot read: is {kind}, not a regular file')
    if max_bytes is not None and st.st_size > max_bytes:
        raise InputFileError(f'{path}: {_mib(st.st_size)}, larger than the limit of '
                             f'{_mib(max_bytes)}; refused')


def check_regular(path, max_bytes=None):
    """Return ``os.stat(path)`` if it is a regular file of at most ``max_bytes``.

    Raises
    ------
    InputFileError
        Missing, unreadable, not a regular file, or too large.

    """
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise InputFileError(f'{path}: cannot read: no such file') from None
    except OSError as err:
        raise InputFileError(f'{path}: cannot read: {err.strerror or err}') from None
    _check_stat(path, st, max_bytes)
    return st


def read_regular(path, max_bytes, text=True):
    """Return the content of a regular file of at most ``max_bytes`` (str if ``text``)."""
    check_regular(path, max_bytes)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, 'O_NOCTTY', 0))
    except OSError as err:
        raise InputFileError(f'{path}: cannot read: {err.strerror or err}') from None
    try:
        _check_stat(path, os.fstat(fd), max_bytes)
        chunks, left = [], max_bytes + 1
        while left > 0:
            block = os.read(fd, min(left, 1 << 20))
            if not block:
                break
            chunks.append(block)
            left -= len(block)
    except OSError as err:
        raise InputFileError(f'{path}: cannot read: {err.strerror or err}') from None
    finally:
        os.close(fd)
    data = b''.join(chunks)
    if len(data) > max_bytes:
        raise InputFileError(f'{path}: grew beyond the limit of {_mib(max_bytes)} while '
                             'being read; refused')
    if not text:
        return data
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError as err:
        raise InputFileError(f'{path}: not a text file (not UTF-8 at byte {err.start})') \
            from None


def _expanded_size(root, limit, path):
    """Return the node count of ``root`` with every alias expanded, refusing above ``limit``."""
    import yaml
    sizes, active = {}, set()
    stack = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        if done:
            active.discard(key)
            children = _children(node, yaml)
            sizes[key] = 1 + sum(sizes[id(c)] for c in children)
            if sizes[key] > limit:
                raise InputFileError(
                    f'{path}: more than {limit} YAML nodes once its aliases are expanded '
                    '(an alias chain?); refused')
            continue
        if key in sizes:
            continue
        if key in active:
            raise InputFileError(f'{path}: recursive YAML alias (line '
                                 f'{node.start_mark.line + 1}); refused')
        active.add(key)
        stack.append((node, True))
        for child in _children(node, yaml):
            if id(child) in active:
                raise InputFileError(f'{path}: recursive YAML alias (line '
                                     f'{child.start_mark.line + 1}); refused')
            if id(child) not in sizes:
                stack.append((child, False))
    return sizes[id(root)]


def _children(node, yaml):
    if isinstance(node, yaml.SequenceNode):
        return node.value
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    return []


def load_yaml(path, max_bytes=MAX_YAML_BYTES, max_nodes=MAX_YAML_NODES, loader=None):
    """Return the one YAML document of a regular file, bounded in bytes and expanded nodes.

    Parameters
    ----------
    path : str
        The file.
    max_bytes : int, optional
        Size bound, checked with ``os.stat`` before opening.
    max_nodes : int, optional
        Bound on the nodes of the document with every alias expanded, checked on the composed
        node graph before any Python object is constructed.
    loader : type, optional
        A ``yaml.SafeLoader`` subclass (default ``yaml.SafeLoader``).

    Raises
    ------
    InputFileError
        Not a regular file, too large, not UTF-8, not YAML, too many nodes, recursive alias.

    """
    return parse_yaml(read_regular(path, max_bytes), path, max_nodes, loader)


def parse_yaml(text, where, max_nodes=MAX_YAML_NODES, loader=None):
    """Return the one YAML document of ``text``, its expanded node count bounded first.

    For YAML that arrives inside another file (a bag's channel metadata); ``where`` names it
    in the refusal (:class:`InputFileError`, as :func:`load_yaml`).
    """
    import yaml
    inst = (loader or yaml.SafeLoader)(text)
    try:
        node = inst.get_single_node()
        if node is None:
            return None
        _expanded_size(node, max_nodes, where)
        return inst.construct_document(node)
    except yaml.YAMLError as err:
        mark = getattr(err, 'problem_mark', None)
        at = f' (line {mark.line + 1})' if mark is not None else ''
        why = getattr(err, 'problem', None) or ' '.join(str(err).split())
        raise InputFileError(f'{where}: not valid YAML{at}: {why}') from None
    except RecursionError:
        raise InputFileError(f'{where}: YAML nested too deeply; refused') from None
    finally:
        inst.dispose()


def check_output_dir(path):
    """Refuse an output folder ``path`` that could not be created or written; create nothing.

    Raises
    ------
    InputFileError
        A part of the path is not a directory, or the nearest existing folder is not writable
        (a read-only file system, no permission).

    """
    here = os.path.abspath(path)
    while not os.path.lexists(here):
        here = os.path.dirname(here)
    if not os.path.isdir(here):
        raise InputFileError(f'{path}: cannot write: {here} is not a directory')
    if not os.access(here, os.W_OK | os.X_OK):
        raise InputFileError(f'{path}: cannot write: {here} is not writable')


def write_atomic(path, data, mode=0o644):
    """Write ``data`` (str or bytes) to ``path`` all or nothing (temp file, fsync, rename).

    Raises
    ------
    OSError
        As raised (disk full, read-only); the target is then unchanged and no temporary file
        is left.

    """
    folder = os.path.dirname(os.path.abspath(path))
    raw = data.encode('utf-8') if isinstance(data, str) else data
    fd, tmp = tempfile.mkstemp(prefix=f'.{os.path.basename(path)}.', suffix='.tmp', dir=folder)
    try:
        with os.fdopen(fd, 'wb') as f:
            f.write(raw)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    dfd = os.open(folder, os.O_RDONLY)
    try:
        with contextlib.suppress(OSError):      # some file systems cannot fsync a directory
            os.fsync(dfd)
    finally:
        os.close(dfd)
