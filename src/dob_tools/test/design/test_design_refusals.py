"""Bad input and unsolvable structures of ``design_qfilter``.

Every bad spec ends with one line on stderr that names the file and the key, a non-zero
status and nothing written; a structure the designer cannot solve is refused instead of
being written as a ``gamma = 0`` filter marked CERTIFIED.
"""

import os
import subprocess
import sys

import numpy as np
import pytest
import yaml

from dob_tools.design.cli import main
from dob_tools.design.hinf_design import design_optimal, DesignFailed
from dob_tools.design.spec import load_spec

pytestmark = pytest.mark.ros    # starts processes (CLIs, fresh interpreters)

pytestmark = pytest.mark.slow

HERE = os.path.dirname(__file__)
SPEC = os.path.join(HERE, '..', '..', 'config', 'design', 'paper_design.yaml')
WQ1 = (np.array([1.0, 3.0]), np.array([8.2]))    # eq. (23)


def _cli(args):
    """Run ``design_qfilter`` in a child interpreter; return ``(rc, stdout, stderr)``."""
    code = 'import sys; from dob_tools.design.cli import main; sys.exit(main(sys.argv[1:]))'
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(sys.path)}
    proc = subprocess.run([sys.executable, '-c', code] + list(args), capture_output=True,
                          text=True, timeout=600, env=env)
    return proc.returncode, proc.stdout, proc.stderr


def _write(tmp_path, raw, name='spec.yaml'):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(raw) if not isinstance(raw, str) else raw)
    return str(path)


def test_unsolvable_structure_raises_instead_of_gamma_zero():
    """(4, 1, 0) with the paper's W_Q: the grid optimum has exact gamma 0 -> refused."""
    with pytest.raises(DesignFailed, match=r'\(4, 1, 0\)'):
        design_optimal(4, 1, 0, WQ1)


def test_cli_refuses_unsolvable_structure(tmp_path):
    """The command line refuses the structure: status 2, one line, no params written."""
    raw = yaml.safe_load(open(SPEC))
    raw['joints'] = {'joint1': raw['joints']['joint1']}
    raw['joints']['joint1']['structure'] = {'n': 4, 'k': 1, 'q': 0}
    raw['design']['grid']['points'] = 400
    path = _write(tmp_path, raw)
    out = tmp_path / 'out'
    rc, _, err = _cli([path, '--out-dir', str(out), '--quiet', '--no-plots'])
    assert rc == 2, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and 'Traceback' not in err, err
    assert '(n, k, q) = (4, 1, 0)' in lines[0] and 'joint1' in lines[0]
    assert not (out / 'dob_params.yaml').exists()


def _mutated(mutate):
    raw = yaml.safe_load(open(SPEC))
    mutate(raw)
    return raw


BAD_SPECS = [
    ('nan J_n', lambda r: r['joints']['joint1']['nominal'].update(J_n=float('nan')),
     'joints.joint1.nominal.J_n'),
    ('inf K_f', lambda r: r['joints']['joint2']['plant'].update(K_f=float('inf')),
     'joints.joint2.plant.K_f'),
    ('nan in range', lambda r: r['joints']['joint1']['plant'].update(J=[50.0, float('nan')]),
     'joints.joint1.plant.J'),
    ('-inf in W_U', lambda r: r['joints']['joint1']['weights']['W_U']['num'].__setitem__(
        0, float('-inf')), 'joints.joint1.weights.W_U.num'),
    ('nan in W_Q den', lambda r: r['joints']['joint2']['weights']['W_Q'].update(
        den=[float('nan')]), 'joints.joint2.weights.W_Q.den'),
    ('nan lambda', lambda r: r['joints']['joint1']['weights']['W_C'].update(
        **{'lambda': float('nan')}), 'joints.joint1.weights.W_C.lambda'),
    ('inf grid', lambda r: r['design']['grid'].update(hi=float('inf')), 'design.grid.hi'),
    ('nan margin', lambda r: r['design'].update(margin=float('nan')), 'design.margin'),
    ('nan payload', lambda r: r['joints']['joint2']['plant']['payload'].update(
        mass=[0.0, float('nan')]), 'joints.joint2.plant.payload.mass'),
    ('nan reference filter', lambda r: r['joints']['joint1']['reference_filters'][
        'paper_eq25']['num'].__setitem__(1, float('nan')),
     'joints.joint1.reference_filters.paper_eq25.num'),
    ('nan cutoff', lambda r: r['joints']['joint1'].update(binomial_cutoff=float('nan')),
     'joints.joint1.binomial_cutoff'),
    ('unknown root key', lambda r: r.update(desing={}), 'desing'),
    ('unknown joint key', lambda r: r['joints']['joint1'].update(wieghts={}),
     'joints.joint1.wieghts'),
    ('unknown plant key', lambda r: r['joints']['joint1']['plant'].update(Kf=1.0),
     'joints.joint1.plant.Kf'),
    ('unknown weight', lambda r: r['joints']['joint2']['weights'].update(W_P='derive'),
     'joints.joint2.weights.W_P'),
    ('wrong type kp', lambda r: r['joints']['joint1']['controller'].update(kp=[1.0]),
     'joints.joint1.controller.kp'),
    ('float points', lambda r: r['design']['grid'].update(points=100.5), 'design.grid.points'),
    ('string structure', lambda r: r['joints']['joint1']['structure'].update(n='3'),
     'joints.joint1.structure.n'),
    ('joints a list', lambda r: r.update(joints=[1, 2]), 'joints'),
]


@pytest.mark.parametrize('label, mutate, key', BAD_SPECS, ids=[b[0] for b in BAD_SPECS])
def test_bad_spec_named_by_key(tmp_path, label, mutate, key):
    """Each bad value is refused by key (load_spec and the CLI status 1)."""
    path = _write(tmp_path, _mutated(mutate))
    with pytest.raises(ValueError) as exc:
        load_spec(path)
    msg = str(exc.value)
    assert f'{path}: {key}: ' in msg, msg
    assert main([path, '--out-dir', str(tmp_path / 'out'), '--quiet', '--no-plots']) == 1
    assert not (tmp_path / 'out').exists()


@pytest.mark.parametrize('make, needle', [
    (lambda d: str(d / 'no_such_spec.yaml'), 'cannot read'),
    (lambda d: _write(d, 'joints: {joint1: [unclosed\n'), 'not valid YAML'),
    (lambda d: _write(d, '- just\n- a list\n'), 'expected a mapping'),
    (lambda d: str(d), 'cannot read'),
], ids=['missing file', 'yaml error', 'not a mapping', 'a directory'])
def test_bad_file_one_line_no_traceback(tmp_path, make, needle):
    """Missing file, YAML error, wrong root type: one line, status 1, no traceback."""
    path = make(tmp_path)
    rc, _, err = _cli([path, '--out-dir', str(tmp_path / 'out'), '--quiet', '--no-plots'])
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 1 and len(lines) == 1 and 'Traceback' not in err, err
    assert needle in lines[0] and lines[0].startswith('design_qfilter: error: ')


def test_yaml_nan_literal_refused(tmp_path):
    """A YAML ``.nan`` literal in a hand-written spec is refused by key too."""
    text = open(SPEC).read().replace('K_f: 12000.0', 'K_f: .nan', 1)
    path = _write(tmp_path, text)
    rc, _, err = _cli([path, '--out-dir', str(tmp_path / 'out'), '--quiet', '--no-plots'])
    assert rc == 1 and 'joints.joint1.plant.K_f: must be a finite number' in err, err


@pytest.mark.parametrize('node', ['', 'dob_controller', '/bad name', '/1x', '/a//b'])
def test_bad_node_key_is_refused_in_one_line(tmp_path, node):
    """``--node`` must be /** or a fully qualified node name; nothing is written otherwise."""
    rc, out, err = _cli([SPEC, '--out-dir', str(tmp_path / 'out'), '--node', node, '--quiet'])
    assert rc == 2 and 'Traceback' not in err, err
    assert len(err.strip().splitlines()) == 1 and '--node' in err, err
    assert not (tmp_path / 'out').exists()
