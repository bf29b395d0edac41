"""The ``certify`` command line: verdicts of the paper's filter pairs, files, bad input.

The verdicts are checked against the closed-loop eigenvalues of the loop assembled here from
the simulator's one-period step (test_certify_loop) only where the numbers matter; the rest is
what a user sees: exit status, the last line, the JSON (read back with json), the PNG (read
back with matplotlib).
"""

import json
import math
import os

from dob_common import paper
import matplotlib.image
import pytest

from dob_tools.certify.cli import main
from dob_tools.certify.inputs import default_workspace_path, MAX_CONDITIONS

HERE = os.path.dirname(os.path.abspath(__file__))
PARAMS = os.path.join(HERE, '..', '..', '..', 'dob_controller', 'config', 'paper_dob.yaml')
IDENTIFIED = {'q1': [0.0], 'q2': [0.0, math.pi / 2, math.pi], 'payload': [0.0, 10.0, 20.0]}


def _write(path, text):
    path.write_text(text, encoding='utf-8')
    return str(path)


def _workspace(tmp_path, data, name='ws.yaml'):
    lines = [f'{k}: {v}' for k, v in data.items()]
    return _write(tmp_path / name, '\n'.join(lines) + '\n')


def _run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def test_binomial_pair_passes_on_the_default_workspace(tmp_path, capsys):
    js, png = tmp_path / 'c.json', tmp_path / 'c.png'
    rc, out, err = _run(capsys, PARAMS, '--profile', 'binomial', '--model', '--json', js,
                        '--plot', png)
    assert rc == 0, out + err
    assert out.strip().splitlines()[-1].startswith('CERTIFIED')
    rec = json.loads(js.read_text())
    assert rec['certified'] is True and rec['form'] == 'model'
    assert len(rec['conditions']) == 18
    assert rec['workspace'] == str(default_workspace_path())
    for c in rec['conditions']:
        assert set(c) >= {'payload', 'q1', 'q2', 'unstable_poles', 'alpha', 'alpha_frequency',
                          'verdict'}
        assert c['verdict'] == 'pass' and c['unstable_poles'] == 0 and c['alpha'] >= 0.15
    # the margin is decided at 4-6 rad/s, least at the heaviest link (20 kg, q2 near 0)
    worst = min(rec['conditions'], key=lambda c: c['alpha'])
    assert worst['payload'] == 20.0 and worst['q2'] < 1.0
    assert 4.0 < worst['alpha_frequency'] < 6.0
    img = matplotlib.image.imread(str(png))
    assert img.shape[0] > 300 and img.shape[1] > 600


def test_optimal_pair_fails_naming_20_kg_q2_0(tmp_path, capsys):
    ws = _workspace(tmp_path, IDENTIFIED)
    js = tmp_path / 'o.json'
    rc, out, err = _run(capsys, PARAMS, '--profile', 'optimal', '--model', ws, '--json', js)
    assert rc == 1, out + err
    last = out.strip().splitlines()[-1]
    assert last.startswith('NOT CERTIFIED') and 'payload 20 kg' in last and 'q2 = 0 rad' in last
    rec = json.loads(js.read_text())
    failed = [c for c in rec['conditions'] if c['verdict'] != 'pass']
    assert [(c['payload'], c['q2'], c['unstable_poles']) for c in failed] == [(20.0, 0.0, 2)]
    assert failed[0]['alpha'] == 0.0 and failed[0]['alpha_frequency'] is None


def test_active_profile_and_min_alpha(tmp_path, capsys):
    # paper_dob.yaml is active on 'optimal'; one condition at 10 kg, q2 = 0 where alpha ~ 0.19
    ws = _workspace(tmp_path, {'q1': [0.0], 'q2': [0.0], 'payload': [10.0]})
    js = tmp_path / 'a.json'
    rc, out, _ = _run(capsys, PARAMS, '--model', ws, '--json', js)
    alpha = json.loads(js.read_text())['conditions'][0]['alpha']
    assert rc == 0 and "profile 'optimal'" in out and 0.15 < alpha < 0.25
    rc, out, _ = _run(capsys, PARAMS, '--model', ws, '--min-alpha', alpha + 0.01)
    assert rc == 1 and out.strip().splitlines()[-1].startswith('NOT CERTIFIED')


def _no_filters(tmp_path):
    text = open(PARAMS, encoding='utf-8').read()
    keep = [ln for ln in text.splitlines() if 'q_num' not in ln and 'q_den' not in ln
            and 'active_profile' not in ln]
    return _write(tmp_path / 'nofilt.yaml', '\n'.join(keep) + '\n')


@pytest.mark.parametrize('case, expect', [
    ('no_filters', 'joint1.q_num and joint1.q_den: missing'),
    ('bad_key', 'q3: unknown key'),
    ('nan', 'q2: not finite'),
    ('negative_payload', 'payload: must be >= 0'),
    ('too_many', f'> {MAX_CONDITIONS}'),
    ('missing_key', 'payload: missing'),
    ('unknown_profile', "no profile 'fast'"),
    ('missing_params', 'cannot read'),
    ('data_form', 'identification.json: cannot read'),
    ('bad_option', '--min-alpha'),
])
def test_bad_input_is_one_line(tmp_path, capsys, case, expect):
    ws_ok = {'q1': [0.0], 'q2': [0.0], 'payload': [0.0]}
    params, extra = PARAMS, []
    if case == 'no_filters':
        params, ws = _no_filters(tmp_path), _workspace(tmp_path, ws_ok)
    elif case == 'bad_key':
        ws = _workspace(tmp_path, dict(ws_ok, q3=[0.0]))
    elif case == 'nan':
        ws = _write(tmp_path / 'ws.yaml', 'q1: [0.0]\nq2: [0.0, .nan]\npayload: [0.0]\n')
    elif case == 'negative_payload':
        ws = _workspace(tmp_path, dict(ws_ok, payload=[-1.0]))
    elif case == 'too_many':
        ws = _workspace(tmp_path, {'q1': list(range(10)), 'q2': list(range(10)),
                                   'payload': [0.0, 1.0, 2.0, 3.0, 4.0]})
    elif case == 'missing_key':
        ws = _workspace(tmp_path, {'q1': [0.0], 'q2': [0.0]})
    else:
        ws = _workspace(tmp_path, ws_ok)
        if case == 'unknown_profile':
            extra = ['--profile', 'fast']
        elif case == 'missing_params':
            params = str(tmp_path / 'none.yaml')
        elif case == 'bad_option':
            extra = ['--min-alpha', 'nan']
    js = tmp_path / 'out.json'
    form = ['--data', str(tmp_path)] if case == 'data_form' else ['--model', ws]
    rc, out, err = _run(capsys, params, *form, '--json', js, *extra)
    assert rc == 2
    assert out == ''
    assert len(err.strip().splitlines()) == 1 and 'Traceback' not in err, err
    assert err.startswith('certify: error: ') and expect in err, err
    assert not js.exists()


def test_joint_names_must_be_the_arms(tmp_path, capsys):
    text = open(PARAMS, encoding='utf-8').read().replace('joint2', 'elbow')
    params = _write(tmp_path / 'renamed.yaml', text)
    ws = _workspace(tmp_path, {'q1': [0.0], 'q2': [0.0], 'payload': [0.0]})
    rc, _, err = _run(capsys, params, '--model', ws)
    assert rc == 2 and "are not the joints of the arm ['joint1', 'joint2']" in err


def test_paper_pair_in_the_file_is_the_paper_binomial():
    # the candidate read from the file is the paper's (the verdicts above are about it)
    from dob_tools.certify.inputs import load_candidate
    ctrl, label = load_candidate(PARAMS, 'binomial')
    assert label == "profile 'binomial'" and ctrl.dt == pytest.approx(1e-3)
    for j, (num, den) in zip(paper.JOINTS, ctrl.filters):
        ref = paper.binomial_filter(3, 1, 2, paper.BINOMIAL_CUTOFF[j])
        assert num == pytest.approx(tuple(ref[0])) and den == pytest.approx(tuple(ref[1]))
    assert ctrl.kp == (paper.TABLE_B1['joint1']['kp'], paper.TABLE_B1['joint2']['kp'])
