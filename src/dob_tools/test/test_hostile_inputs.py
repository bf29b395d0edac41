"""Hostile files and arguments of design_qfilter, run_experiments and the parameter files.

Each case checks the exit status, that the refusal is one line naming the file or key, and
that nothing was written or changed (read back). The bounds are the documented ones (design
spec, experiment file, dob_common.files). ROS-free: run_experiments is refused before it
starts any process.
"""

import errno
import json
import os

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
