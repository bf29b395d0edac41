"""Hostile files and arguments of every dob_tools CLI, run_experiments and the parameter files.

Each case checks the exit status, that the refusal is one line naming the file or key, and
that nothing was written or changed (read back). The bounds are the documented ones (design
spec, experiment file, dob_common.files). ROS-free: run_experiments is refused before it
starts any process.
"""

import errno
import json
import os
import random

from dob_common import files
from hostile import assert_refused, run_cli, tree_digest
import pytest
import yaml

pytestmark = pytest.mark.ros    # starts processes (CLIs, fresh interpreters)

HERE = os.path.dirname(os.path.abspath(__file__))
SPEC = os.path.join(HERE, '..', 'config', 'design', 'paper_design.yaml')
DESIGN = 'dob_tools.design.cli'
RUNNER = 'dob_tools.experiments.cli'


def _laughs(depth=9, key='lol'):
    """Return YAML text of an alias chain whose expansion holds 10**depth strings."""
    lines = [f'{key}0: &{key}0 [ha, ha, ha, ha, ha, ha, ha, ha, ha, ha]']
    lines += [f'{key}{i}: &{key}{i} [' + ', '.join([f'*{key}{i - 1}'] * 10) + ']'
              for i in range(1, depth)]
    return '\n'.join(lines) + '\n'


def _spec(tmp_path, mutate):
    raw = yaml.safe_load(open(SPEC))
    mutate(raw)
    path = tmp_path / 'spec.yaml'
    path.write_text(yaml.safe_dump(raw))
    return path


@pytest.mark.parametrize('mutate, key', [
    (lambda r: r['design']['grid'].update(points=100_000_000), 'design.grid.points'),
    (lambda r: r['joints']['joint1'].update(binomial_cutoff=1e12),
     'joints.joint1.binomial_cutoff'),
    (lambda r: r['joints']['joint1']['weights'].update(W_Q={'num': [1.0] * 1000, 'den': [1.0]}),
     'joints.joint1.weights.W_Q.num'),
    (lambda r: r['joints']['joint1']['plant'].update(J={'values': [1.0] * 5000}),
     'joints.joint1.plant.J'),
    (lambda r: r.update(joints={f'j{i}': r['joints']['joint1'] for i in range(100)}), 'joints'),
    (lambda r: r.update(source='x' * 100_000), 'source'),
], ids=['grid points', 'cutoff', 'coefficients', 'values', 'joints', 'source'])
def test_design_sizes_are_bounded_before_any_work(tmp_path, mutate, key):
    path = _spec(tmp_path, mutate)
    out = tmp_path / 'out'
    assert_refused(run_cli(DESIGN, [path, '--out-dir', out, '--quiet', '--no-plots']), 1,
                   f'{key}: ', path)
    assert not out.exists()


@pytest.mark.parametrize('kind', ['fifo', 'large', 'alias chain', 'recursive alias', 'device'])
def test_design_spec_files_that_are_refused_at_once(tmp_path, kind):
    path = tmp_path / 'spec.yaml'
    needle = {'fifo': 'a FIFO', 'large': 'larger than the limit', 'device': 'character device',
              'alias chain': 'aliases are expanded', 'recursive alias': 'recursive YAML alias'}
    if kind == 'fifo':
        os.mkfifo(path)
    elif kind == 'large':
        with open(path, 'wb') as f:
            f.truncate(100 * 1024 * 1024)       # 100 MB, sparse: refused by its size
    elif kind == 'alias chain':
        path.write_text(_laughs())
    elif kind == 'recursive alias':
        path.write_text('joints: &j {joint1: *j}\n')
    else:
        path = '/dev/zero'
    out = tmp_path / 'out'
    assert_refused(run_cli(DESIGN, [path, '--out-dir', out, '--quiet', '--no-plots'],
                           timeout=60), 1, needle[kind], path)
    assert not out.exists()


def _experiments(tmp_path, name='r1', description='a run', extra=''):
    params = tmp_path / 'p.yaml'
    if not params.exists():
        params.write_text('/**:\n  ros__parameters: {joints: [joint1]}\n')
    path = tmp_path / 'exp.yaml'
    path.write_text(f'format: dob_experiments/1\ndescription: {json.dumps(description)}\n'
                    f'{extra}runs:\n  - name: {json.dumps(name)}\n    profile: optimal\n'
                    f'    duration: 1.0\n    controller_params: [{params}]\n')
    return path


def test_an_alias_chain_in_a_description_is_refused_by_list(tmp_path):
    path = _experiments(tmp_path)
    path.write_text(_laughs(key='d') + path.read_text().replace('description: "a run"',
                                                                'description: *d8'))
    out = tmp_path / 'out'
    assert_refused(run_cli(RUNNER, [path, '--list'], timeout=60), 2, 'aliases are expanded',
                   path)
    assert_refused(run_cli(RUNNER, [path, '--out', out], timeout=60), 2,
                   'aliases are expanded', path)
    assert not out.exists()


@pytest.mark.parametrize('name, needle', [
    ('experiments', 'taken by a file of the runner'),
    ('Report', 'taken by a file of the runner'),
    ('logs', 'taken by a file of the runner'),
    ('../escape', 'not a plain name'),
    ('a.json', 'not a plain name'),
    ('x' * 101, 'not a plain name'),
])
def test_run_names_that_collide_or_are_not_plain(tmp_path, name, needle):
    path = _experiments(tmp_path, name=name)
    assert_refused(run_cli(RUNNER, [path, '--list']), 2, needle, 'runs[0].name')


def test_a_long_description_is_refused(tmp_path):
    path = _experiments(tmp_path, description='x' * 5000)
    assert_refused(run_cli(RUNNER, [path, '--list']), 2, 'at most 4000 characters',
                   'description')


def test_an_out_with_results_is_kept_unless_overwrite(tmp_path):
    path = _experiments(tmp_path)
    out = tmp_path / 'results'
    (out / 'r1').mkdir(parents=True)
    (out / 'r1.json').write_text('{"status": "ok"}')
    (out / 'experiments.json').write_text('{"runs": []}')
    before = tree_digest(out)
    assert_refused(run_cli(RUNNER, [path, '--out', out]), 2, 'give --overwrite', out)
    assert tree_digest(out) == before


def test_an_out_that_cannot_be_created(tmp_path):
    path = _experiments(tmp_path)
    blocker = tmp_path / 'file'
    blocker.write_text('not a directory')
    assert_refused(run_cli(RUNNER, [path, '--out', blocker / 'sub']), 2, 'cannot create',
                   blocker / 'sub')
    assert_refused(run_cli(RUNNER, [path, '--out', blocker]), 2, 'not a directory', blocker)
    assert blocker.read_text() == 'not a directory'


@pytest.mark.parametrize('kind', ['random bytes', 'fifo', 'params fifo', 'large'])
def test_experiment_files_refused_at_once(tmp_path, kind):
    path = _experiments(tmp_path)
    names, needle = path, {'random bytes': 'not a text file', 'fifo': 'a FIFO',
                           'params fifo': 'a FIFO', 'large': 'larger than the limit'}[kind]
    if kind == 'random bytes':
        path.write_bytes(bytes(range(256)) * 40)
    elif kind == 'fifo':
        path.unlink()
        os.mkfifo(path)
    elif kind == 'params fifo':
        names = tmp_path / 'p.yaml'
        names.unlink()
        os.mkfifo(names)
    else:
        with open(path, 'r+b') as f:
            f.truncate(100 * 1024 * 1024)
    out = tmp_path / 'out'
    assert_refused(run_cli(RUNNER, [path, '--out', out], timeout=60), 2, needle, names)
    assert not out.exists()


def test_parameter_files_are_bounded_too(tmp_path):
    from dob_tools.param_file import ParamFileError, read_parameters
    path = tmp_path / 'params.yaml'
    path.write_text(_laughs() + '/**:\n  ros__parameters:\n    x: *lol8\n')
    with pytest.raises(ParamFileError, match='aliases are expanded') as err:
        read_parameters([str(path)], 'dob_controller')
    assert str(path) in str(err.value) and '\n' not in str(err.value)


def test_write_atomic_on_a_full_disk_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    target = tmp_path / 'experiments.json'
    target.write_text('{"old": true}')

    def full(_fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(files.os, 'fsync', full)
    with pytest.raises(OSError) as err:
        files.write_atomic(str(target), '{"new": true}')
    assert err.value.errno == errno.ENOSPC
    assert target.read_text() == '{"old": true}' and os.listdir(tmp_path) == [target.name]


# ---- every file argument of every CLI: a FIFO, a directory, random bytes, an empty file,
# ---- a missing file; then every output argument that cannot be written -------------------

ANALYSIS, BAG, IDENTIFY = 'dob_tools.analysis.cli', 'dob_tools.bag.cli', 'dob_tools.identify.cli'
REPORT, DEPLOY = 'dob_tools.identify.report', 'dob_tools.identify.deploy'
SET_PROFILE, CERTIFY = 'dob_tools.set_profile', 'dob_tools.certify.cli'
SEARCH = 'dob_tools.certify.search'
PAPER_PARAMS = os.path.join(HERE, '..', '..', 'dob_controller', 'config', 'paper_dob.yaml')
KINDS = ('fifo', 'directory', 'random bytes', 'empty', 'missing')
NEEDLES = {'fifo': 'a FIFO', 'directory': 'a directory', 'missing': 'no such file'}
NO_TEXT = 'not a text file'
_Q = ['--quiet', '--no-plots']

# name: (module, status, file name, argv(path, out, tmp_path), needles other than NEEDLES)
ARGUMENTS = {
    'design_qfilter SPEC': (DESIGN, 1, 'spec.yaml', lambda p, o, t: [p, '--out-dir', o] + _Q,
                            {'random bytes': NO_TEXT, 'empty': 'expected a mapping'}),
    'design_qfilter --certify WORKSPACE': (
        DESIGN, 1, 'ws.yaml', lambda p, o, t: [SPEC, '--certify', p, '--out-dir', o] + _Q,
        {'random bytes': NO_TEXT, 'empty': 'not a workspace'}),
    'design_qfilter --arm ARM': (
        DESIGN, 1, 'arm.yaml',
        lambda p, o, t: [SPEC, '--certify', '--arm', p, '--out-dir', o] + _Q,
        {'random bytes': NO_TEXT, 'empty': 'top level must be a mapping'}),
    'analyse_experiments BAGS_DIR': (
        ANALYSIS, 2, 'bags', lambda p, o, t: [p, '--out', o],
        {'fifo': 'not a directory', 'directory': 'no experiment',
         'random bytes': 'not a directory', 'empty': 'not a directory',
         'missing': 'no such directory'}),
    'analyse_experiments --certificate': (
        ANALYSIS, 2, 'cert.json', lambda p, o, t: [t, '--certificate', p, '--out', o],
        {'random bytes': NO_TEXT, 'empty': 'not JSON'}),
    'run_experiments FILE': (RUNNER, 2, 'exp.yaml', lambda p, o, t: [p, '--out', o],
                             {'random bytes': NO_TEXT, 'empty': 'top level must be a mapping'}),
    'dob_bag info BAG': (BAG, 1, 'b_0.mcap', lambda p, o, t: ['info', p],
                         {'directory': 'not a bag', 'random bytes': 'not an MCAP file',
                          'empty': 'not an MCAP file'}),
    'dob_bag recover BAG': (BAG, 1, 'b_0.mcap', lambda p, o, t: ['recover', p],
                            {'directory': 'expected one .mcap file',
                             'random bytes': 'not an MCAP file', 'empty': 'not an MCAP file'}),
    'identify_joints BAG (its sidecar BAG.json)': (
        IDENTIFY, 1, 'bag.json', lambda p, o, t: [str(p)[:-len('.json')], '--out', o],
        {'random bytes': NO_TEXT, 'empty': 'not JSON'}),
    'set_profile --params-file': (
        SET_PROFILE, 2, 'p.yaml', lambda p, o, t: ['--params-file', p, '--timeout', '3'],
        {'random bytes': NO_TEXT, 'empty': 'not a ROS parameter file'}),
    'identify report identification.json': (
        REPORT, 1, 'identification.json', lambda p, o, t: ['--identified', p.parent, '--out', o],
        {'random bytes': NO_TEXT, 'empty': 'not JSON'}),
    'identify report frfs.npz': (
        REPORT, 1, 'frfs.npz', lambda p, o, t: ['--identified', p.parent, '--out', o],
        {'random bytes': 'not an npz archive', 'empty': 'not an npz archive'}),
    'identify deploy SPEC': (DEPLOY, 1, 'spec.yaml', lambda p, o, t: [p, o],
                             {'random bytes': NO_TEXT, 'empty': 'no joints in the spec'}),
    'certify PARAMS': (CERTIFY, 2, 'p.yaml', lambda p, o, t: [p, '--model', '--json', o],
                       {'random bytes': NO_TEXT, 'empty': 'not a ROS parameter file'}),
    'certify --arm ARM': (
        CERTIFY, 2, 'arm.yaml', lambda p, o, t: [PAPER_PARAMS, '--model', '--arm', p, '--json', o],
        {'random bytes': NO_TEXT, 'empty': 'top level must be a mapping'}),
    'certify --model WORKSPACE': (
        CERTIFY, 2, 'ws.yaml', lambda p, o, t: [PAPER_PARAMS, '--model', p, '--json', o],
        {'random bytes': NO_TEXT, 'empty': 'not a workspace'}),
    'certify_search PARAMS': (
        SEARCH, 2, 'p.yaml', lambda p, o, t: [p, '--levels', '0', '--scales', '1', '--json', o],
        {'random bytes': NO_TEXT, 'empty': 'not a ROS parameter file'}),
    'certify_search --spec SPEC': (
        SEARCH, 2, 'spec.yaml',
        lambda p, o, t: [PAPER_PARAMS, '--spec', p, '--levels', '0', '--scales', '1', '--json', o],
        {'random bytes': NO_TEXT, 'empty': 'expected a mapping'}),
    'identify report --search': (
        REPORT, 1, 'search.json', lambda p, o, t: ['--identified', t, '--search', p, '--out', o],
        {'random bytes': NO_TEXT, 'empty': 'not JSON'}),
}


def _hostile(folder, name, kind):
    """Make ``folder/name`` a FIFO, a directory, random bytes, an empty file, or nothing."""
    folder.mkdir(exist_ok=True)
    path = folder / name
    if name == 'frfs.npz':            # beside a well-formed record: the archive is read next
        (folder / 'identification.json').write_text('{"joints": [], "fits": []}')
    if kind == 'fifo':
        os.mkfifo(path)
    elif kind == 'directory':
        path.mkdir()
    elif kind == 'random bytes':
        path.write_bytes(random.Random(23).randbytes(4096))
    elif kind == 'empty':
        path.write_bytes(b'')
    return path


@pytest.mark.parametrize('kind', KINDS)
@pytest.mark.parametrize('argument', list(ARGUMENTS))
def test_every_file_argument_refuses_what_it_cannot_read(tmp_path, argument, kind):
    """One line naming the file and the reason, non-zero status, no hang, nothing written."""
    module, status, name, argv, needles = ARGUMENTS[argument]
    path = _hostile(tmp_path / 'in', name, kind)
    out = tmp_path / 'out'
    before = tree_digest(tmp_path)
    result = run_cli(module, argv(path, out, tmp_path), timeout=60)
    assert_refused(result, status, dict(NEEDLES, **needles)[kind], path)
    assert len(result[2].strip().splitlines()) == 1, result[2]
    assert tree_digest(tmp_path) == before and not out.exists()


OUTPUTS = {
    'design_qfilter --out-dir': (DESIGN, 1, lambda o, t: [SPEC, '--out-dir', o] + _Q,
                                 'is not a directory'),
    'identify_joints --out': (
        IDENTIFY, 1, lambda o, t: [t / 'bag', '--out', o],
        'is not a directory'),
    'identify report --out': (REPORT, 1, lambda o, t: ['--identified', t, '--out', o],
                              'is not a directory'),
    'identify deploy OUT': (DEPLOY, 1, lambda o, t: [SPEC, o / 'nominal.yaml'], 'cannot write'),
    'certify --json': (CERTIFY, 2, lambda o, t: [PAPER_PARAMS, '--model', '--json', o / 'c.json'],
                       'no folder'),
    'certify_search --out': (SEARCH, 2, lambda o, t: [PAPER_PARAMS, '--out', o / 'c.yaml'],
                             'no folder'),
    'certify_search --json': (SEARCH, 2, lambda o, t: [PAPER_PARAMS, '--json', o / 'c.json'],
                              'no folder'),
    'run_experiments --out': (RUNNER, 2, lambda o, t: [_experiments(t), '--out', o],
                              'cannot create'),
    'analyse_experiments --out': (ANALYSIS, 2, lambda o, t: [t, '--out', o],
                                  'is not a directory'),
}


@pytest.mark.parametrize('argument', list(OUTPUTS))
def test_every_output_argument_that_cannot_be_written_is_refused_before_any_work(tmp_path,
                                                                                 argument):
    """An output below a regular file (unwritable for root too): one line, nothing written."""
    module, status, argv, needle = OUTPUTS[argument]
    blocker = tmp_path / 'file'
    blocker.write_text('not a directory')
    args = argv(blocker / 'sub', tmp_path)
    before = tree_digest(tmp_path)
    result = run_cli(module, args, timeout=60)
    assert_refused(result, status, needle, blocker)
    assert tree_digest(tmp_path) == before


def test_zz_counts_by_input_path():
    """The closing-note figures of this matrix: cases per input path."""
    print(f'\nfile arguments: {len(ARGUMENTS)} x {len(KINDS)} kinds = '
          f'{len(ARGUMENTS) * len(KINDS)} cases; output arguments: {len(OUTPUTS)}')
    assert len(ARGUMENTS) * len(KINDS) + len(OUTPUTS) >= 40
