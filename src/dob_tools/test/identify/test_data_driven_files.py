"""The experiment files of the data-driven loop and ``scripts/run_data_driven_design.sh``.

The identification file holds, per condition of the paper arm, one run per joint with that
joint's multisine and the condition's posture, payload and realistic sensing, in the order
``identify_joints`` groups them; the Fig. 10/11 file pairs every data-driven run with the
paper's; the script parses (``bash -n``) and names only runs that exist. The whole loop runs
ROS processes for tens of minutes (one identification run takes 1-4 min of wall time on the
shared 2-core machine), so it is not run here: its pieces are (this file, ``test_study.py``,
``test_identify_cli.py``, ``test_identify.py``).
"""

import math
import os
import re
import subprocess

import pytest

from dob_tools.experiments.schema import load_experiment_file
from dob_tools.identify.pipeline import DEFAULT_EXCITATION

pytestmark = pytest.mark.ros    # starts processes (the data-driven script's parser, CLIs)

HERE = os.path.dirname(os.path.abspath(__file__))
CONFIG = os.path.join(HERE, '..', '..', 'config', 'experiments')
SCRIPT = os.path.join(HERE, '..', '..', '..', '..', 'scripts', 'run_data_driven_design.sh')


def test_identification_file():
    """9 conditions x 2 joints; the excited joint's multisine is the estimator's default."""
    doc = load_experiment_file(os.path.join(CONFIG, 'identification.yaml'))
    runs = doc['runs']
    assert [r['name'] for r in runs] == [f'id_c{c}_{j}' for c in range(9)
                                         for j in ('joint1', 'joint2')]
    seen = set()
    for r in runs:
        c, joint = re.match(r'id_c(\d)_(joint\d)', r['name']).groups()
        other = 'joint2' if joint == 'joint1' else 'joint1'
        exc = {k.split('.', 2)[2]: v for k, v in r['excitation'].items()}
        assert all(k.startswith(f'{joint}.excitation.') for k in r['excitation'])
        assert not any(k.startswith(other) for k in r['excitation'])
        assert exc['type'] == 'multisine' and exc['harmonics'] == 'odd'
        assert exc['period'] == DEFAULT_EXCITATION['period']
        assert r['duration'] >= 4 * exc['period']
        sim = r['simulator']
        q2 = sim['initial_positions'][1]
        assert r['reference']['joint2']['offset'] == q2        # held where it starts
        assert sim['sensing.delay_samples'] == 1
        assert math.isclose(sim['sensing.link_resolution'], 2 * math.pi / 2 ** 19)
        assert r['profile'] == 'binomial'
        seen.add((sim['payload'], round(q2, 6)))
    assert seen == {(m, round(q, 6)) for m in (0.0, 10.0, 20.0)
                    for q in (0.0, math.pi / 2, math.pi)}


def test_fig_file_pairs_data_driven_with_paper_runs():
    """Every data-driven run has its paper twin (same figure, side, filter, disturbance)."""
    doc = load_experiment_file(os.path.join(CONFIG, 'data_driven.yaml'),
                               {'dd_dir': '/nonexistent'})
    runs = {r['name']: r for r in doc['runs']}
    data = [n for n in runs if '_data_' in n]
    assert len(data) == 8
    for n in data:
        twin = runs[n.replace('_data_', '_paper_')]
        assert twin['disturbance'] == runs[n]['disturbance']
        assert twin['profile'] == runs[n]['profile']
        assert runs[n]['controller_params'][-1].endswith('/nonexistent/dob_params.yaml')


def test_script_parses_and_names_existing_runs():
    """The script parses (bash -n); the run names it builds exist in the files."""
    subprocess.run(['bash', '-n', SCRIPT], check=True)
    text = open(SCRIPT, encoding='utf-8').read()
    assert '|| true' not in text
    ident = {r['name'] for r in load_experiment_file(
        os.path.join(CONFIG, 'identification.yaml'))['runs']}
    figs = {r['name'] for r in load_experiment_file(
        os.path.join(CONFIG, 'data_driven.yaml'), {'dd_dir': 'x'})['runs']}
    assert {f'id_c{c}_{j}' for c in range(9) for j in ('joint1', 'joint2')} <= ident
    assert {f'{f}_{s}_{src}_{q}' for f in ('fig10', 'fig11') for s in ('motor', 'link')
            for src in ('paper', 'data') for q in ('binomial', 'optimal')} == figs


def test_nominal_deployment(tmp_path):
    """The identified nominal model as a parameter file the controller's loader accepts."""
    import sys
    import yaml
    from dob_tools.identify.deploy import main
    spec = {'joints': {'joint1': {'nominal': {'J_n': 207.9, 'B_n': 81.1}},
                       'joint2': {'nominal': {'J_n': 131.7, 'B_n': 80.2}}}}
    (tmp_path / 's.yaml').write_text(yaml.safe_dump(spec))
    assert main([str(tmp_path / 's.yaml'), str(tmp_path / 'p.yaml')]) == 0
    p = yaml.safe_load((tmp_path / 'p.yaml').read_text())['/**']['ros__parameters']
    assert p == {'joint1.nominal_inertia': 207.9, 'joint1.nominal_damping': 81.1,
                 'joint2.nominal_inertia': 131.7, 'joint2.nominal_damping': 80.2}
    (tmp_path / 'bad.yaml').write_text(yaml.safe_dump({'joints': {'joint1': {}}}))
    proc = subprocess.run([sys.executable, '-m', 'dob_tools.identify.deploy',
                           str(tmp_path / 'bad.yaml'), str(tmp_path / 'q.yaml')],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1 and proc.stderr.count('\n') == 1 and 'joint1' in proc.stderr
    assert not (tmp_path / 'q.yaml').exists()
