"""The experiment files of the data-driven loop and ``scripts/run_data_driven_design.sh``.

The identification file's sweeps hold, per condition of the paper arm, one run per joint with
that joint's multisine and the condition's posture, payload and realistic sensing (the runs
written out one by one here, as an independent product); the Fig. 10/11 file pairs every
data-driven run with the paper's; the script parses (``bash -n``), names only runs that exist
and leaves the runs' facts to their sidecars. The whole loop runs
ROS processes for tens of minutes (one identification run takes 1-4 min of wall time on the
shared 2-core machine), so it is not run here: its pieces are (this file, ``test_study.py``,
``test_identify_cli.py``, ``test_identify.py``).
"""

import json
import math
import os
import subprocess

import pytest

from dob_tools.experiments.schema import load_experiment_file, validate_document
from dob_tools.identify.pipeline import DEFAULT_EXCITATION

pytestmark = pytest.mark.ros    # starts processes (the data-driven script's parser, CLIs)

HERE = os.path.dirname(os.path.abspath(__file__))
CONFIG = os.path.join(HERE, '..', '..', 'config', 'experiments')
SCRIPT = os.path.join(HERE, '..', '..', '..', '..', 'scripts', 'run_data_driven_design.sh')


def _hand_expanded_runs():
    """Return the 9 x 2 identification runs written out: payload, then q2, then joint."""
    runs = []
    for pi, payload in enumerate((0.0, 10.0, 20.0)):
        for qi, q2 in enumerate((0.0, math.pi / 2, math.pi)):
            c = 3 * pi + qi
            for j, joint in enumerate(('joint1', 'joint2')):
                exc = {'type': 'multisine', 'amplitude': 100.0, 'band_lo': 0.5,
                       'band_hi': 150.0, 'period': 12.566, 'phases': 'schroeder', 'seed': 0.0,
                       'harmonics': 'odd', 'start_time': 0.0, 'duration': 100000.0}
                runs.append({
                    'name': f'id_c{c}_{joint}', 'figure': None,
                    'description': f'identification, payload {payload:g} kg, q2 = {q2:.6f} '
                                   f'rad, {joint} excited',
                    'reference': {'joint1': {'type': 'hold', 'offset': 0.0},
                                  'joint2': {'type': 'hold', 'offset': q2}},
                    'excitation': {f'{joint}.excitation.{k}': v for k, v in exc.items()},
                    'simulator': {'payload': payload, 'initial_positions': [0.0, q2],
                                  'sensing.link_resolution': 2 * math.pi / 2 ** 19,
                                  'sensing.motor_resolution': MOTOR_RESOLUTION,
                                  'sensing.velocity_noise_std': 0.002,
                                  'sensing.delay_samples': 1,
                                  'sensing.seed': 100 * c + j + 1}})
    return runs


#: 14-bit x 100 motor encoder, 2 pi/(2^14 100) as written in the file (to the last digit).
MOTOR_RESOLUTION = 3.8349519697141037e-06


def test_identification_sweep_expands_to_the_hand_written_runs():
    """The sweep of the id_c runs is the 9 x 2 runs written out, value for value, type for type."""
    assert math.isclose(MOTOR_RESOLUTION, 2 * math.pi / (2 ** 14 * 100), rel_tol=1e-15)
    path = os.path.join(CONFIG, 'identification.yaml')
    got = [r for r in load_experiment_file(path)['runs'] if r['name'].startswith('id_c')]
    defaults = {'rate_hz': 1000.0, 'timing': 'lockstep', 'profile': 'binomial',
                'controller_params': ['base'], 'duration': 50.3}
    want = validate_document({'format': 'dob_experiments/1', 'defaults': defaults,
                              'parameter_files': {'base': got[0]['controller_params'][0]},
                              'runs': _hand_expanded_runs()}, source=path)['runs']
    assert len(got) == 18
    assert [json.dumps(r, sort_keys=True) for r in got] == \
        [json.dumps(r, sort_keys=True) for r in want]
    exc = {k.split('.', 2)[2]: v for k, v in got[0]['excitation'].items()}
    assert exc['period'] == DEFAULT_EXCITATION['period'] and got[0]['duration'] >= 4 * 12.566


def test_fine_runs_cover_the_worst_posture_with_dense_lines():
    """id_fine: q2 = pi/6 at every payload, each joint once, lines <= 0.25 rad/s in 2-8 rad/s."""
    runs = load_experiment_file(os.path.join(CONFIG, 'identification.yaml'))['runs']
    fine = [r for r in runs if r['name'].startswith('id_fine_')]
    assert {(r['simulator']['payload'], r['simulator']['initial_positions'][1],
             next(k for k in r['excitation']).split('.')[0]) for r in fine} == \
        {(m, math.pi / 6, j) for m in (0.0, 10.0, 20.0) for j in ('joint1', 'joint2')}
    assert len(fine) == 6
    seeds = [r['simulator']['sensing.seed'] for r in runs]
    assert len(set(seeds)) == len(seeds) == 24
    for r in fine:
        exc = {k.split('.', 2)[2]: v for k, v in r['excitation'].items()}
        period = exc['period']
        assert round(period * 1000) == period * 1000          # a whole number of samples
        w0 = 2 * math.pi / period
        lines = [k * w0 for k in range(1, int(exc['band_hi'] / w0) + 1, 2)
                 if exc['band_lo'] <= k * w0 <= exc['band_hi']]
        band = [w for w in lines if 2.0 <= w <= 8.0]
        assert band[0] - 2.0 <= 0.25 and 8.0 - band[-1] <= 0.25
        assert max(b - a for a, b in zip(band, band[1:])) <= 0.25
        assert r['duration'] >= 4 * period and r['reference']['joint2']['offset'] == \
            r['simulator']['initial_positions'][1]


def test_fig_file_pairs_data_driven_with_paper_runs():
    """Every certified run has its paper twins (same figure, side, disturbance), both filters."""
    doc = load_experiment_file(os.path.join(CONFIG, 'data_driven.yaml'),
                               {'dd_dir': '/nonexistent'})
    runs = {r['name']: r for r in doc['runs']}
    data = [n for n in runs if '_data_' in n]
    assert len(data) == 4
    for n in data:
        assert runs[n]['profile'] == 'certified' and n.endswith('_data_certified')
        for paper_filter in ('binomial', 'optimal'):
            twin = runs[n.replace('_data_certified', '_paper_' + paper_filter)]
            assert twin['disturbance'] == runs[n]['disturbance']
            assert twin['profile'] == paper_filter
        assert runs[n]['controller_params'][-1].endswith('/nonexistent/dob_params.yaml')


def test_script_parses_and_names_existing_runs():
    """The script parses (bash -n); the run names it builds exist in the files."""
    subprocess.run(['bash', '-n', SCRIPT], check=True)
    text = open(SCRIPT, encoding='utf-8').read()
    assert '|| true' not in text
    assert '--payloads' not in text and '--period' not in text   # the sidecars say them
    ident = {r['name'] for r in load_experiment_file(
        os.path.join(CONFIG, 'identification.yaml'))['runs']}
    figs = {r['name'] for r in load_experiment_file(
        os.path.join(CONFIG, 'data_driven.yaml'), {'dd_dir': 'x'})['runs']}
    assert {f'id_c{c}_{j}' for c in range(9) for j in ('joint1', 'joint2')} <= ident
    assert {f'id_fine_m{m}_q0_{j}' for m in range(3) for j in ('joint1', 'joint2')} <= ident
    assert 'id_fine_m${m}_q0_$j' in text and '--data "${data_dirs[@]}"' in text
    assert {f'{f}_{s}_{src}' for f in ('fig10', 'fig11') for s in ('motor', 'link')
            for src in ('paper_binomial', 'paper_optimal', 'data_certified')} == figs
    slow = {r['name'] for r in load_experiment_file(
        os.path.join(CONFIG, 'slow_mode.yaml'), {'dd_dir': 'x'})['runs']}
    assert slow == {'slow_mode_paper_optimal', 'slow_mode_data_certified'}
    assert '--only slow_mode_paper_optimal' in text and '--only slow_mode_data_certified' in text
    assert '_data_certified"' in text
    assert '"$runs_file" "$slow_file"' in text


def test_slow_mode_runs_are_the_same_experiment_but_the_filter():
    """20 kg, q1 = q2 = 0 held, one kick, >= 120 s lockstep; the growth metric after the kick."""
    runs = {r['name']: r for r in load_experiment_file(
        os.path.join(CONFIG, 'slow_mode.yaml'), {'dd_dir': '/nonexistent'})['runs']}
    paper = runs['slow_mode_paper_optimal']
    assert paper['profile'] == 'optimal' and len(paper['controller_params']) == 1
    assert paper['controller_params'][0].endswith('dob_controller/config/paper_dob.yaml')
    for name, r in runs.items():
        assert r['duration'] >= 120.0 and r['timing'] == 'lockstep'
        assert r['simulator']['payload'] == 20.0
        assert r['simulator']['initial_positions'] == [0.0, 0.0]
        assert r['reference'] == {'*': {'type': 'hold', 'offset': 0.0}}
        assert r['disturbance'] == paper['disturbance']
        kick = r['disturbance']['terms']                     # a pulse: +A at t0, -A later
        assert sum(t['amplitude'] for t in kick) == 0.0 and kick[0]['t0'] < kick[1]['t0']
        (metric,) = r['metrics']
        assert metric['type'] == 'growth' and metric['t_start'] == kick[1]['t0']
        if name != 'slow_mode_paper_optimal':
            assert r['controller_params'][-1] == '/nonexistent/dob_params.yaml'
            assert name == f'slow_mode_data_{r["profile"]}'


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
