"""``design_qfilter --certify``: the model certificate decides --strict, writes nothing if not.

Checked against the ``certify`` command run on the parameter file the designer wrote (the
file read back as the controller loads it).
"""

import json
import os

import pytest

from dob_tools.certify.cli import main as certify_main
from dob_tools.design.cli import main as design_main

SPEC = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', '..', 'config', 'design',
                    'paper_design.yaml')


@pytest.mark.slow      # more than a few seconds: the full tier
def test_design_certify_is_the_certify_command_and_refuses_in_strict_mode(tmp_path, capsys):
    out = tmp_path / 'design'
    assert design_main([SPEC, '--out-dir', str(out), '--certify', '--no-plots', '--quiet']) == 0
    record = json.loads((out / 'design_record.json').read_text())
    capsys.readouterr()
    for prof in ('optimal', 'binomial'):
        js = tmp_path / f'{prof}.json'
        rc = certify_main([str(out / 'dob_params.yaml'), '--profile', prof, '--model',
                           '--json', str(js)])
        mine = record['model_certificate'][prof]
        ref = json.loads(js.read_text())
        assert rc == (0 if ref['certified'] else 1)
        assert mine['certified'] == ref['certified']
        for a, b in zip(mine['conditions'], ref['conditions']):
            assert a['unstable_poles'] == b['unstable_poles']
            assert a['alpha'] == pytest.approx(b['alpha'], rel=1e-9)
    # the designed optimal pair loses its margin at 20 kg (the binomial keeps it)
    assert not record['model_certificate']['optimal']['certified']
    assert record['model_certificate']['binomial']['certified']
    capsys.readouterr()
    strict = tmp_path / 'strict'
    assert design_main([SPEC, '--out-dir', str(strict), '--certify', '--strict', '--no-plots',
                        '--quiet']) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert 'model certificate refuses optimal' in err and 'payload 20 kg' in err
    assert not strict.exists()
