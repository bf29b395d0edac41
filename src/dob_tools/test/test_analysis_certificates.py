"""The model certificates of the deployed filters in the analysis report (``--certificate``).

The record is what ``certify --json`` writes for the paper's optimal pair at two conditions
(one unstable: 20 kg, q2 = 0; one that passes); the section must state the verdict and one
row per condition, with the growth time of the unstable mode from the record's |z| (the
paper's optimal pair grows with a time constant of about 50 s there).
"""

import json
import math
import os

from dob_tools.analysis.certificates import certificates_markdown, read_certificate
from dob_tools.analysis.cli import main as analyse_main
from dob_tools.certify.cli import main as certify_main

HERE = os.path.dirname(os.path.abspath(__file__))
PARAMS = os.path.join(HERE, '..', '..', 'dob_controller', 'config', 'paper_dob.yaml')


def _record(tmp_path, capsys):
    ws = tmp_path / 'ws.yaml'
    ws.write_text('q1: [0.0]\nq2: [0.0]\npayload: [0.0, 20.0]\n', encoding='utf-8')
    js = tmp_path / 'opt.json'
    assert certify_main([PARAMS, '--profile', 'optimal', '--model', str(ws), '--json',
                         str(js)]) == 1
    capsys.readouterr()
    return js


def test_section_states_the_verdict_and_every_condition(tmp_path, capsys):
    js = _record(tmp_path, capsys)
    rec = read_certificate(str(js))
    raw = json.loads(js.read_text())
    text = '\n'.join(certificates_markdown([rec]))
    assert "profile 'optimal': NOT CERTIFIED (1 of 2 conditions fail)" in text
    rows = [li for li in text.splitlines() if li.startswith('| 0 |') or li.startswith('| 20 |')]
    assert len(rows) == 2
    unstable = next(c for c in raw['conditions'] if c['unstable_poles'])
    assert unstable['payload'] == 20.0
    cells = [c.strip() for c in rows[1].split('|')[1:-1]]
    assert cells[3] == str(unstable['unstable_poles']) and cells[-1] == 'fail'
    growth = raw['dt'] / math.log(unstable['max_abs_eigenvalue'])
    assert float(cells[4]) == float(f'{growth:.3g}') and 20.0 < growth < 120.0
    stable = [c.strip() for c in rows[0].split('|')[1:-1]]
    assert stable[4] == '-' and stable[-1] == 'pass' and float(stable[5]) >= 0.15


def test_bad_certificate_is_one_line_and_status_2(tmp_path, capsys):
    bad = tmp_path / 'bad.json'
    bad.write_text('{"certified": true}', encoding='utf-8')
    rc = analyse_main([str(tmp_path), '--certificate', str(bad)])
    _, err = capsys.readouterr()
    assert rc == 2 and err.count('\n') == 1 and 'bad.json: conditions' in err
    bad.write_text('not json', encoding='utf-8')
    rc = analyse_main([str(tmp_path), '--certificate', str(bad)])
    _, err = capsys.readouterr()
    assert rc == 2 and err.count('\n') == 1 and 'not JSON' in err
