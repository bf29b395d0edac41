"""The bounded reader and the atomic writer: refusals by name, bounds before work, no debris."""

import os
import time

import pytest
import yaml

from dob_common.files import InputFileError, load_yaml, read_regular, write_atomic


def _chain(depth):
    lines = ['l0: &l0 [a, a, a, a, a, a, a, a, a, a]']
    lines += [f'l{i}: &l{i} [' + ', '.join([f'*l{i - 1}'] * 10) + ']' for i in range(1, depth)]
    return '\n'.join(lines) + '\n'


@pytest.mark.parametrize('make, needle', [
    (lambda d: os.mkfifo(d / 'x') or d / 'x', 'is a FIFO'),
    (lambda d: d, 'is a directory'),
    (lambda d: '/dev/null', 'is a character device'),
    (lambda d: d / 'missing', 'no such file'),
])
def test_what_is_not_a_regular_file_is_refused_by_name(tmp_path, make, needle):
    path = make(tmp_path)
    with pytest.raises(InputFileError) as err:
        read_regular(str(path), 1000)
    assert str(path) in str(err.value) and needle in str(err.value)


def test_the_size_is_checked_before_reading(tmp_path):
    big = tmp_path / 'big.yaml'
    with open(big, 'wb') as f:
        f.truncate(10**9)                       # sparse: a read would take seconds
    t0 = time.perf_counter()
    with pytest.raises(InputFileError, match='larger than the limit of 4.0 MiB'):
        load_yaml(str(big))
    assert time.perf_counter() - t0 < 5.0
    small = tmp_path / 'small'
    small.write_bytes(b'x' * 11)
    assert read_regular(str(small), 11) == 'x' * 11
    with pytest.raises(InputFileError, match='larger than the limit of 10 bytes'):
        read_regular(str(small), 10)


def test_alias_expansion_is_counted_before_construction(tmp_path):
    path = tmp_path / 'a.yaml'
    path.write_text(_chain(4))                  # 10**4 strings: within the bound
    assert len(load_yaml(str(path))['l3']) == 10
    assert load_yaml(str(path)) == yaml.safe_load(path.read_text())
    with pytest.raises(InputFileError, match='more than 5000 YAML nodes'):
        load_yaml(str(path), max_nodes=5000)
    path.write_text(_chain(9))                  # 10**9 strings
    with pytest.raises(InputFileError, match='aliases are expanded'):
        load_yaml(str(path))


@pytest.mark.parametrize('text, needle', [
    ('a: &a [1, *a]\n', 'recursive YAML alias'),
    ('a: &a {b: *a}\n', 'recursive YAML alias'),
    ('[' * 20000 + ']' * 20000, 'nested too deeply'),
    ('a: [1, 2\n', 'not valid YAML (line'),
])
def test_recursive_deep_and_broken_yaml(tmp_path, text, needle):
    path = tmp_path / 'r.yaml'
    path.write_text(text)
    with pytest.raises(InputFileError) as err:
        load_yaml(str(path))
    assert needle in str(err.value) and str(path) in str(err.value)
    assert '\n' not in str(err.value)


def test_not_utf8_is_one_line(tmp_path):
    path = tmp_path / 'b.yaml'
    path.write_bytes(b'a: \xff\xfe\n')
    with pytest.raises(InputFileError, match=r'not a text file \(not UTF-8 at byte 3\)'):
        load_yaml(str(path))


def test_write_atomic_replaces_whole_and_leaves_no_temporary(tmp_path):
    target = tmp_path / 'out.json'
    write_atomic(str(target), 'first')
    write_atomic(str(target), b'second')
    assert target.read_text() == 'second' and os.listdir(tmp_path) == ['out.json']
    with pytest.raises(OSError):
        write_atomic(str(tmp_path / 'missing' / 'x.json'), 'x')
    assert os.listdir(tmp_path) == ['out.json']
