"""Hostile bags: damaged, torn, escaping and non-regular inputs of dob_bag, identify, analysis.

Each case checks the exit status, that the refusal is one line naming the file or key, and
that nothing was changed or destroyed (the bag's files read back byte for byte). ROS-free.
"""

import json
import os

from hostile import (assert_refused, chunks, overwrite_mid_chunk, PERIOD, run_cli, string_bag,
                     T0, texts, tree_digest)
import pytest

pytestmark = pytest.mark.ros    # starts processes (CLIs, fresh interpreters)

BAG_CLI = 'dob_tools.bag.cli'
IDENT_CLI = 'dob_tools.identify.cli'
ANALYSIS_CLI = 'dob_tools.analysis.cli'


def _chunk_messages(mcap_path, k):
    """Messages of chunk ``k`` by its index's time range (the bag holds one every PERIOD)."""
    from mcap.reader import make_reader
    with open(mcap_path, 'rb') as f:
        idx = sorted(make_reader(f).get_summary().chunk_indexes,
                     key=lambda c: c.chunk_start_offset)[k]
    first = (idx.message_start_time - T0) // PERIOD
    last = (idx.message_end_time - T0) // PERIOD
    return list(range(first, last + 1))


@pytest.fixture
def damaged(tmp_path):
    """Return a closed, complete bag with 64 bytes overwritten in its middle chunk."""
    bag = tmp_path / 'run'
    mcap = string_bag(str(bag))
    k = overwrite_mid_chunk(mcap)
    return bag, mcap, _chunk_messages(mcap, k)


def test_info_checks_chunk_crcs_of_a_closed_bag(damaged):
    bag, mcap, lost = damaged
    before = tree_digest(bag)
    result = run_cli(BAG_CLI, ['info', bag])
    assert_refused(result, 1, 'damaged bag', mcap)
    assert 'closed normally' not in result[1] and 'DAMAGED' in result[1]
    assert f'{len(lost)} messages' in result[2]
    assert tree_digest(bag) == before


def test_recover_keeps_every_intact_chunk_and_the_original(damaged):
    bag, mcap, lost = damaged
    before = tree_digest(bag)
    result = run_cli(BAG_CLI, ['recover', bag])
    assert_refused(result, 1, 'NOT recovered in place', bag)
    assert tree_digest(bag) == before                   # the original, byte for byte
    salvaged = texts(f'{bag}.recovered')
    assert salvaged == [i for i in range(2575) if i not in lost]    # also after the bad chunk
    assert max(salvaged) == 2574 and 0 < len(lost) < 2575
    again = run_cli(BAG_CLI, ['recover', bag])          # never overwrites an earlier salvage
    assert_refused(again, 1, 'exists already', f'{bag}.recovered')
    assert tree_digest(bag) == before


def test_recover_of_a_torn_tail_keeps_the_original_file(tmp_path):
    bag = tmp_path / 'torn'
    mcap = string_bag(str(bag), close=False, complete='false')
    offset, length = chunks(string_bag(str(tmp_path / 'ref')))[-1]
    with open(mcap, 'ab') as f:                         # a chunk cut off by the kill
        with open(tmp_path / 'ref' / 'ref_0.mcap', 'rb') as ref:
            ref.seek(offset)
            f.write(ref.read(length // 2))
    original = open(mcap, 'rb').read()
    code, out, err = run_cli(BAG_CLI, ['recover', bag])
    assert code == 0 and 'Traceback' not in err, err
    assert 'original kept as' in out and 'torn record' in out
    assert open(f'{mcap}.orig', 'rb').read() == original
    assert texts(bag) == list(range(2575))


@pytest.mark.parametrize('entry', ['../../../../etc/passwd', '/etc/passwd', 'link_0.mcap'])
def test_storage_paths_stay_inside_the_bag(tmp_path, entry):
    bag = tmp_path / 'esc'
    string_bag(str(bag))
    os.symlink('/etc/passwd', bag / 'link_0.mcap')
    meta = (bag / 'metadata.yaml').read_text().replace('esc_0.mcap', entry)
    (bag / 'metadata.yaml').write_text(meta)
    before = tree_digest(bag)
    result = run_cli(BAG_CLI, ['info', bag])
    assert_refused(result, 1, 'leaves the bag directory', 'metadata.yaml')
    assert entry in result[2] and 'root:' not in result[1] + result[2]
    assert tree_digest(bag) == before


@pytest.mark.parametrize('command', ['info', 'recover', 'play'])
def test_a_fifo_as_bag_is_refused_at_once(tmp_path, command):
    fifo = tmp_path / 'pipe.mcap'
    os.mkfifo(fifo)
    assert_refused(run_cli(BAG_CLI, [command, fifo], timeout=60), 1, 'a FIFO', fifo)


def test_a_fifo_or_device_as_metadata_is_refused_at_once(tmp_path):
    bag = tmp_path / 'm'
    string_bag(str(bag))
    os.remove(bag / 'metadata.yaml')
    os.mkfifo(bag / 'metadata.yaml')
    assert_refused(run_cli(BAG_CLI, ['info', bag], timeout=60), 1, 'a FIFO', 'metadata.yaml')
    assert_refused(run_cli(BAG_CLI, ['info', '/dev/zero'], timeout=60), 1,
                   'character device', '/dev/zero')


def test_an_alias_chain_in_metadata_is_refused(tmp_path):
    bag = tmp_path / 'lol'
    string_bag(str(bag))
    laughs = 'a0: &a0 [x, x, x, x, x, x, x, x, x, x]\n' + ''.join(
        f'a{i}: &a{i} [' + ', '.join([f'*a{i - 1}'] * 10) + ']\n' for i in range(1, 9))
    with open(bag / 'metadata.yaml', 'a') as f:
        f.write(laughs.replace('\na', '\n  a').replace('a0:', '  a0:', 1))
    before = tree_digest(bag)
    assert_refused(run_cli(BAG_CLI, ['info', bag], timeout=60), 1, 'aliases are expanded',
                   'metadata.yaml')
    assert tree_digest(bag) == before


def test_custom_data_that_is_not_a_mapping(tmp_path):
    bag = tmp_path / 'cd'
    string_bag(str(bag))
    text = (bag / 'metadata.yaml').read_text()
    start = text.index('  custom_data:')
    (bag / 'metadata.yaml').write_text(text[:start] + '  custom_data: [1, 2]\n')
    assert_refused(run_cli(BAG_CLI, ['info', bag]), 1, 'custom_data is not a mapping',
                   'metadata.yaml')


def _sidecar_of(bag):
    """Write the sidecar beside ``bag``: one excited joint, as run_experiments writes it."""
    from dob_tools.identify.runs import write_sidecar
    return write_sidecar(bag, {'joints': ['shoulder'], 'shoulder.kp': 1.0, 'shoulder.kd': 1.0,
                               'shoulder.nominal_inertia': 1.0,
                               'shoulder.nominal_damping': 1.0, 'shoulder.q_num': [1.0],
                               'shoulder.q_den': [1.0, 1.0],
                               'shoulder.excitation.type': 'multisine',
                               'shoulder.excitation.period': 10.0}, {'payload': 0.0})


@pytest.mark.parametrize('kind', ['crc', 'torn', 'random', 'escape'])
def test_identify_refuses_four_kinds_of_corrupt_bag(tmp_path, kind):
    bag = tmp_path / 'ident'
    mcap = string_bag(str(bag))
    needle, names = 'damaged bag', bag
    if kind == 'crc':
        overwrite_mid_chunk(mcap)
    elif kind == 'torn':
        with open(mcap, 'r+b') as f:
            f.truncate(os.path.getsize(mcap) * 2 // 3)
        needle, names = 'incomplete MCAP file', mcap
    elif kind == 'random':
        with open(mcap, 'wb') as f:
            f.write(os.urandom(5000))
        needle, names = 'not an MCAP file', mcap
    else:
        meta = (bag / 'metadata.yaml').read_text().replace('ident_0.mcap', '../../x.mcap')
        (bag / 'metadata.yaml').write_text(meta)
        needle, names = 'leaves the bag directory', 'metadata.yaml'
    before = tree_digest(bag)
    out = tmp_path / 'out'
    _sidecar_of(bag)
    assert_refused(run_cli(IDENT_CLI, [bag, '--out', out]), 1, needle, names)
    assert tree_digest(bag) == before and not out.exists()


def test_identify_refuses_a_fifo_as_sidecar(tmp_path):
    bag = tmp_path / 'ident'
    string_bag(str(bag))
    fifo = tmp_path / 'ident.json'
    os.mkfifo(fifo)
    assert_refused(run_cli(IDENT_CLI, [bag, '--out', tmp_path / 'out'], timeout=60), 1,
                   'a FIFO', fifo)
    assert not (tmp_path / 'out').exists()


def _sidecar(out, name):
    car = {'format': 'dob_experiment_sidecar/1', 'name': name, 'status': 'ok', 'figure': None,
           'run': {'name': name, 'profile': 'optimal', 'duration': 1.0, 'metrics': []}}
    (out / f'{name}.json').write_text(json.dumps(car))


def test_analysis_names_the_bag_of_a_torn_run(tmp_path):
    out = tmp_path / 'results'
    mcap = string_bag(str(out / 'r1'))
    with open(mcap, 'r+b') as f:
        f.truncate(os.path.getsize(mcap) // 2)
    _sidecar(out, 'r1')
    before = tree_digest(out)
    code, stdout, err = run_cli(ANALYSIS_CLI, [out, '--out', tmp_path / 'report'])
    assert code != 0 and 'Traceback' not in err, err
    line = next(li for li in err.splitlines() if li.startswith('analyse_experiments: r1:'))
    assert str(out / 'r1') in line
    assert tree_digest(out) == before


def test_analysis_refuses_a_fifo_sidecar_and_a_bag_as_report_dir(tmp_path):
    out = tmp_path / 'results'
    out.mkdir()
    os.mkfifo(out / 'r1.json')
    (out / 'r1').mkdir()
    assert_refused(run_cli(ANALYSIS_CLI, [out], timeout=60), 2, 'a FIFO', out / 'r1.json')
    other = tmp_path / 'other'
    string_bag(str(other / 'report'))
    _sidecar(other, 'report')
    before = tree_digest(other)
    assert_refused(run_cli(ANALYSIS_CLI, [other]), 2, 'is a bag directory', other / 'report')
    assert tree_digest(other) == before


def test_an_alias_chain_in_a_channels_qos_text_is_not_expanded(tmp_path):
    from mcap.writer import Writer
    laughs = 'a0: &a0 [x, x, x, x, x, x, x, x, x, x]\n' + ''.join(
        f'a{i}: &a{i} [' + ', '.join([f'*a{i - 1}'] * 10) + ']\n' for i in range(1, 9))
    path = tmp_path / 'qos.mcap'
    with open(path, 'wb') as f:
        writer = Writer(f)
        writer.start(profile='ros2')
        sid = writer.register_schema('std_msgs/msg/String', 'ros2msg', b'string data')
        cid = writer.register_channel('/s', 'cdr', sid, {'offered_qos_profiles': laughs})
        writer.add_message(cid, T0, b'\x00\x01\x00\x00\x02\x00\x00\x00a\x00', T0)
        writer.finish()
    code, out, err = run_cli(BAG_CLI, ['info', path], timeout=60)
    assert code == 0 and 'Traceback' not in err, err
    assert 'Topic: /s | Type: std_msgs/msg/String | Count: 1' in out and 'QoS: -' in out
