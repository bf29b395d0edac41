"""Analysis of the experiments: metrics, ratios, flags and report on synthetic MCAP bags."""

import json
import math
import os

import numpy as np
import pytest

from dob_tools.analysis import (analyse, linear_step_bound, load_controller_state,
                                steady_state_amplitude, step_max_deviation, swap_analysis,
                                write_report)
from dob_tools.analysis.cli import main
from dob_tools.analysis.metrics import envelope_growth

MSG_DIR = os.path.join(os.path.dirname(__file__), '..', '..', 'dob_msgs', 'msg')
TOPIC = '/dob_controller/controller_state'
TYPE = 'dob_msgs/msg/ControllerState'
JOINTS = ['shoulder', 'elbow']
RATE = 50
HEADER = 'builtin_interfaces/Time stamp\nstring frame_id\n'
TIME = 'int32 sec\nuint32 nanosec\n'
W9, W10 = 0.4, 0.5


def schema_text():
    """Return the ControllerState definition in the ros2msg dependency format."""
    def read(name):
        with open(os.path.join(MSG_DIR, name)) as f:
            return f.read()
    sep = '=' * 80
    parts = [read('ControllerState.msg'),
             f'{sep}\nMSG: std_msgs/Header\n{HEADER}',
             f'{sep}\nMSG: builtin_interfaces/Time\n{TIME}',
             f'{sep}\nMSG: dob_msgs/JointControlState\n' + read('JointControlState.msg')]
    return '\n'.join(parts)


def write_bag(out, name, n, errors, sidecar, profiles=None, tau=None, d_hat=None):
    """Write bag ``out/name/`` with errors[j](t) per joint and its sidecar ``out/name.json``."""
    from mcap_ros2.writer import Writer

    bag = os.path.join(out, name)
    os.makedirs(bag)
    ns = np.arange(n, dtype=np.int64) * (10**9 // RATE)
    t = ns * 1e-9
    with open(os.path.join(bag, f'{name}_0.mcap'), 'wb') as f:
        writer = Writer(f)
        schema = writer.register_msgdef(TYPE, schema_text())
        for k in range(n):
            stamp = {'sec': int(ns[k] // 10**9), 'nanosec': int(ns[k] % 10**9)}
            joints = []
            for j, jn in enumerate(JOINTS):
                e = float(errors[j][k])
                joints.append({
                    'name': jn, 'reference': 0.0, 'reference_velocity': 0.0, 'position': -e,
                    'velocity': 0.0, 'motor_position': math.nan, 'motor_velocity': math.nan,
                    'error': e, 'pd_torque': 0.0,
                    'disturbance_estimate': float(d_hat[j][k]) if d_hat is not None else 0.0,
                    'total_torque': float(tau[j][k]) if tau is not None else 0.0,
                    'saturated': False})
            writer.write_message(TOPIC, schema, {
                'header': {'stamp': stamp, 'frame_id': ''}, 'state_stamp': stamp,
                'active_profile': profiles[k] if profiles else sidecar.get('profile', 'optimal'),
                'dob_enabled': True, 'compute_time': 1e-5, 'joints': joints},
                log_time=int(ns[k]), publish_time=int(ns[k]))
        writer.finish()
    with open(os.path.join(bag, 'metadata.yaml'), 'w') as f:
        f.write('rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n')
    write_sidecar(out, name, sidecar, float(t[-1]))
    return t


def write_sidecar(out, name, entry, duration, status='ok', live=None):
    """Write the run_experiments sidecar ``out/name.json`` of a run entry."""
    run = {'name': name, 'figure': None, 'profile': 'optimal', 'side': None, 'swap': None,
           'rate_hz': RATE, 'duration': duration, 'metrics': [], 'compare': None,
           'disturbance': None}
    run.update(entry)
    if live is None:
        live = {'joints': JOINTS, 'profiles': ['binomial', 'optimal'],
                'active_profile': run['profile']}
        for j, jn in enumerate(JOINTS):
            wc = (8.2 / 3, 6.2 / 3)[j]
            den_b = [1.0, 3 * wc, 3 * wc**2, wc**3]
            den_o = [[1.0, 8.2, 28.8476, 48.2734], [1.0, 6.2, 16.6408, 21.2412]][j]
            live[f'profile.binomial.{jn}.q_den'] = den_b
            live[f'profile.binomial.{jn}.q_num'] = den_b[1:]
            live[f'profile.optimal.{jn}.q_den'] = den_o
            live[f'profile.optimal.{jn}.q_num'] = den_o[1:]
            live[f'{jn}.q_den'] = live[f'profile.{run["profile"]}.{jn}.q_den']
            live[f'{jn}.q_num'] = live[f'profile.{run["profile"]}.{jn}.q_num']
            live[f'{jn}.kp'] = (1200.0, 1800.0)[j]
            live[f'{jn}.kd'] = (1000.0, 900.0)[j]
            live[f'{jn}.nominal_inertia'] = (200.0, 130.0)[j]
            live[f'{jn}.nominal_damping'] = 80.0
    car = {'format': 'dob_experiment_sidecar/1', 'name': name, 'status': status,
           'reason': None if status == 'ok' else 'controller died', 'run': run,
           'figure': run['figure'], 'profile': run['profile'], 'side': run['side'],
           'controller_params': ['/x/paper_dob.yaml'],
           'live_parameters': {'start': live, 'end': live},
           'joints': {'controller': JOINTS, 'simulator': JOINTS}}
    with open(os.path.join(out, f'{name}.json'), 'w') as f:
        json.dump(car, f)


def sines(amps, w, n):
    t = np.arange(n) / RATE
    return [a * np.sin(w * t + 0.3) + 0.001 for a in amps]


def steps(devs, n, e_pre=0.001, t_step=20.0, tau=0.5):
    t = np.arange(n) / RATE
    x = np.clip((t - t_step) / tau, 0.0, None)
    return [e_pre + d * x * np.exp(1.0 - x) for d in devs]


FIG9 = {'binomial': [0.02, 0.01], 'optimal': [0.01, 0.008]}
FIG10 = {('link', 'binomial'): [0.03, 0.03], ('link', 'optimal'): [0.01, 0.01],
         ('motor', 'binomial'): [0.01, 0.01], ('motor', 'optimal'): [0.02, 0.02]}
FIG11 = {('link', 'binomial'): [0.0095, 0.0053], ('link', 'optimal'): [0.003, 0.0026],
         ('motor', 'binomial'): [0.002, 0.0053], ('motor', 'optimal'): [0.003, 0.0026]}
SWAP_AT = 16.0

# mcap_ros2.reader warns about its own deprecated mcap_ros1 docstring on import.
pytestmark = [pytest.mark.slow, pytest.mark.filterwarnings('ignore::DeprecationWarning')]


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    out = str(tmp_path_factory.mktemp('bags'))
    n9 = int(20 * RATE)
    for prof, amps in FIG9.items():
        write_bag(out, f'fig9_{prof}', n9, sines(amps, W9, n9),
                  {'figure': 'fig9', 'profile': prof, 'compare': {'group': 'fig9', 'filter': prof},
                   'metrics': [{'type': 'amplitude', 'frequency': W9, 'periods': 1}]})
    n10 = int(15 * RATE)
    for (side, prof), amps in FIG10.items():
        write_bag(out, f'fig10_{side}_{prof}', n10, sines(amps, W10, n10),
                  {'figure': 'fig10', 'profile': prof, 'side': side,
                   'compare': {'group': f'fig10_{side}', 'filter': prof},
                   'metrics': [{'type': 'amplitude', 'frequency': W10, 'periods': 1}]})
    n11 = int(25 * RATE)
    for (side, prof), devs in FIG11.items():
        write_bag(out, f'fig11_{side}_{prof}', n11, steps(devs, n11),
                  {'figure': 'fig11', 'profile': prof, 'side': side,
                   'compare': {'group': f'fig11_{side}', 'filter': prof},
                   'metrics': [{'type': 'max_deviation', 't_step': 20.0}]})
    ns = int(34 * RATE)
    t = np.arange(ns) / RATE
    after = t >= SWAP_AT
    err = [np.where(after, 0.01, 0.02) * np.sin(W9 * t) for _ in JOINTS]
    tau = [np.sin(t) + np.where(after, 5.0, 0.0) for _ in JOINTS]
    d_hat = [0.5 * np.sin(t) + np.where(after, 3.0, 0.0) for _ in JOINTS]
    profiles = ['binomial' if not a else 'optimal' for a in after]
    write_bag(out, 'swap', ns, err, {'figure': 'swap', 'profile': 'binomial',
                                     'swap': {'at': SWAP_AT, 'to': 'optimal'},
                                     'metrics': [{'type': 'swap', 'frequency': W9,
                                                  'window': 1.0}]},
              profiles=profiles, tau=tau, d_hat=d_hat)
    return out


@pytest.fixture(scope='module')
def results(bags):
    return analyse(bags)


def rows(results, figure, side):
    return {r['joint']: r for r in results['comparison']
            if r['figure'] == figure and r['side'] == side}


def exps(results):
    return results['experiments']


def test_load_controller_state(bags):
    data = load_controller_state(os.path.join(bags, 'fig9_binomial'))
    assert data['joints'] == JOINTS
    assert data['t'].size == 20 * RATE
    assert data['t'][1] == pytest.approx(1.0 / RATE)
    assert set(data['active_profile']) == {'binomial'}
    for key in ('error', 'reference', 'position', 'd_hat', 'tau'):
        assert set(data[key]) == set(JOINTS)
    np.testing.assert_allclose(data['position']['elbow'], -data['error']['elbow'])


def test_steady_state_amplitude():
    t = np.arange(0, 40, 0.01)
    m = steady_state_amplitude(t, 0.3 * np.sin(W9 * t) + 0.1, 2 * math.pi / W9)
    assert m['amplitude'] == pytest.approx(0.3, rel=1e-3)
    assert m['max_abs'] == pytest.approx(0.4, rel=1e-3)
    with pytest.raises(ValueError):
        steady_state_amplitude(t[:100], t[:100], 2 * math.pi / W9)


def test_step_max_deviation():
    t = np.arange(0, 25, 0.01)
    e = np.where(t >= 20.0, -0.004, 0.001)
    e[t >= 22.0] = 0.0
    m = step_max_deviation(t, e, 20.0)
    assert m['max_deviation'] == pytest.approx(0.005, abs=1e-15)
    assert m['e_pre'] == 0.001
    assert m['t_max'] == pytest.approx(20.0)


def test_swap_analysis():
    t = np.arange(0, 30, 0.01)
    tau = np.sin(t) + np.where(t >= 10.0, 2.0, 0.0)
    m = swap_analysis(t, np.sin(t), tau, tau, 10.0, 2 * math.pi)
    assert m['tau_jump'] == pytest.approx(2.0, abs=0.02)
    assert m['tau_jump_ratio'] > 100


def test_metrics_from_bags(results):
    exps = results['experiments']
    assert not [e for e in exps.values() if 'error' in e]
    for prof, amps in FIG9.items():
        for jn, a in zip(JOINTS, amps):
            assert exps[f'fig9_{prof}']['joints'][jn]['amplitude'] == pytest.approx(a, rel=1e-3)
    for (side, prof), amps in FIG10.items():
        for jn, a in zip(JOINTS, amps):
            got = exps[f'fig10_{side}_{prof}']['joints'][jn]['amplitude']
            assert got == pytest.approx(a, rel=1e-3)
    for (side, prof), devs in FIG11.items():
        for jn, d in zip(JOINTS, devs):
            m = exps[f'fig11_{side}_{prof}']['joints'][jn]
            assert m['max_deviation'] == pytest.approx(d, rel=1e-9)
            assert m['t_max'] == pytest.approx(20.5)
            assert m['e_pre'] == pytest.approx(0.001)
    for jn in JOINTS:
        sw = exps['swap']['metrics']['swap'][jn]
        assert sw['t_switch'] == pytest.approx(SWAP_AT)
        assert sw['tau_jump'] == pytest.approx(5.0, abs=0.03)
        assert sw['d_hat_jump'] == pytest.approx(3.0, abs=0.02)
        assert sw['tau_jump_ratio'] > 50
        assert sw['amplitude_before'] == pytest.approx(0.02, rel=1e-3)
        assert sw['amplitude_after'] == pytest.approx(0.01, rel=1e-3)


def test_ratios_and_flags(results):
    res = results
    r9 = rows(res, 'fig9', None)
    assert r9['shoulder']['ratio'] == pytest.approx(2.0, rel=1e-3)
    assert r9['elbow']['ratio'] == pytest.approx(1.25, rel=1e-3)
    assert r9['shoulder']['flags'] == [] and r9['elbow']['flags'] == []
    link = rows(res, 'fig10', 'link')
    assert link['shoulder']['ratio'] == pytest.approx(3.0, rel=1e-3)
    assert link['shoulder']['flags'] == []
    motor = rows(res, 'fig10', 'motor')
    assert motor['elbow']['ratio'] == pytest.approx(0.5, rel=1e-3)
    assert any('pattern' in f for f in motor['elbow']['flags'])
    link11 = rows(res, 'fig11', 'link')
    assert link11['shoulder']['paper_binomial'] == 0.0095
    assert link11['elbow']['paper_optimal'] == 0.0026
    assert link11['shoulder']['ratio'] == pytest.approx(0.0095 / 0.003)
    assert link11['shoulder']['flags'] == [] and link11['elbow']['flags'] == []
    motor11 = rows(res, 'fig11', 'motor')
    assert any(f.startswith('binomial') for f in motor11['shoulder']['flags'])
    assert any(f.startswith('ratio') for f in motor11['shoulder']['flags'])
    assert motor11['elbow']['flags'] == []


def test_linear_bound_below_pd_static():
    for i, (J_n, kp, kd, den) in enumerate([(200.0, 1200.0, 1000.0, [1, 8.2, 28.8476, 48.2734]),
                                            (130.0, 1800.0, 900.0, [1, 6.2, 16.6408, 21.2412])]):
        b = linear_step_bound(J_n, 80.0, kp, kd, den[1:], den)
        assert b['pd_static'] == pytest.approx(1.0 / kp)
        assert 0 < b['peak'] < b['pd_static'] < [0.0095, 0.0053][i]
    res_pd = linear_step_bound(200.0, 80.0, 1200.0, 1000.0, [0.0], [1.0], t_end=60.0)
    assert res_pd['peak'] == pytest.approx(1.0 / 1200.0, rel=1e-2)     # Q = 0: PD alone


def test_report_files(results, tmp_path):
    res = results
    paths = write_report(res, str(tmp_path))
    names = {os.path.basename(p) for p in paths}
    assert names == {'report.md', 'results.json', 'fig9_errors.png', 'fig10_errors.png',
                     'fig11_errors.png', 'swap_swap.png'}
    for p in paths:
        assert os.path.getsize(p) > 0
    with open(tmp_path / 'results.json') as f:
        js = json.load(f)
    assert '_series' not in js
    assert len(js['comparison']) == len(res['comparison'])
    assert js['linear_bound']['shoulder']['pd_static'] == pytest.approx(1 / 1200.0)
    text = (tmp_path / 'report.md').read_text()
    assert 'Binomial cutoffs' in text and 'Linear-model bound' in text
    assert 'Deployed filters' in text and '`/x/paper_dob.yaml`' in text


def test_cli(bags, tmp_path, capsys):
    assert main([bags, '--out', str(tmp_path / 'rep')]) == 0
    out = capsys.readouterr().out
    assert '| fig11_link | fig11 | link | shoulder |' in out
    assert os.path.isfile(tmp_path / 'rep' / 'report.md')


def test_cli_report_states_the_certificates(bags, tmp_path, capsys):
    """--certificate: the certify --json record's verdict and rows go into report.md."""
    from dob_tools.certify.cli import main as certify_main
    params = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', '..',
                          'dob_controller', 'config', 'paper_dob.yaml')
    ws = tmp_path / 'ws.yaml'
    ws.write_text('q1: [0.0]\nq2: [0.0, 1.5]\npayload: [20.0]\n', encoding='utf-8')
    cert = tmp_path / 'cert.json'
    assert certify_main([params, '--profile', 'optimal', '--model', str(ws), '--json',
                         str(cert)]) == 1
    assert main([bags, '--out', str(tmp_path / 'rep'), '--certificate', str(cert)]) == 0
    capsys.readouterr()
    text = (tmp_path / 'rep' / 'report.md').read_text()
    assert '## Model certificate of the deployed filters' in text
    assert "profile 'optimal': NOT CERTIFIED (1 of 2 conditions fail)" in text
    rows = [li for li in text.splitlines() if li.startswith('| 20 | 0 |')]
    assert [r.rstrip(' |').rsplit('| ', 1)[-1] for r in rows] == ['fail', 'pass']
    js = json.loads((tmp_path / 'rep' / 'results.json').read_text())
    assert js['certificates'][0]['certified'] is False


def test_results_keyed_by_run_name_two_runs_one_label(tmp_path):
    """Two runs with the same figure, side and profile do not overwrite each other."""
    out = str(tmp_path)
    n = int(15 * RATE)
    for name, amp in (('a', 0.01), ('b', 0.02)):
        write_bag(out, name, n, sines([amp, amp], W10, n),
                  {'figure': 'fig10', 'profile': 'optimal', 'side': 'motor',
                   'metrics': [{'type': 'amplitude', 'frequency': W10}]})
    res = analyse(out)
    assert set(res['experiments']) == {'a', 'b'}
    got = {n: res['experiments'][n]['joints']['shoulder']['amplitude'] for n in 'ab'}
    assert got['a'] == pytest.approx(0.01, rel=1e-3)
    assert got['b'] == pytest.approx(0.02, rel=1e-3)


def ringing(sigma, t, t0=1.2, amp=0.01, w=2 * math.pi * 0.68, offset=0.003):
    """Return a 0.68 Hz sinusoid whose amplitude is ``amp exp(sigma (t - t0))`` after ``t0``."""
    x = np.clip(t - t0, 0.0, None)
    return offset + amp * np.exp(sigma * x) * np.sin(w * x)


@pytest.mark.parametrize('sigma', [1 / 50, -1 / 50, -0.3])
def test_envelope_growth_of_a_sinusoid_with_known_rate(sigma):
    """Rate, early and late envelopes of amp e^(sigma t) sin(w t), against the closed form."""
    t = np.arange(0.0, 121.2, 1e-3)
    m = envelope_growth(t, ringing(sigma, t), 1.2, window=20.0, segment=2.0)
    assert m['rate'] == pytest.approx(sigma, rel=0.03)
    assert m['time_constant'] == pytest.approx(1 / abs(sigma), rel=0.03)
    assert m['grows'] is (sigma > 0)
    # the envelope of a window is amp e^(sigma t) at its largest point, within one period
    # (1 / 0.68 s) of the window's end (growing) or start (decaying)
    period = 1 / 0.68
    early = 0.01 * math.exp(sigma * (20.0 if sigma > 0 else 0.0))
    late = 0.01 * math.exp(sigma * (120.0 if sigma > 0 else 100.0))
    tol = math.exp(abs(sigma) * period) - 1 + 0.01
    assert m['early'] == pytest.approx(early, rel=tol)
    assert m['late'] == pytest.approx(late, rel=tol)
    assert m['ratio'] == pytest.approx(late / early, rel=2 * tol)
    if sigma == -0.3:          # decays into the numerical floor: those segments are left out
        assert m['segments'] < 60
    with pytest.raises(ValueError, match='shorter than two windows'):
        envelope_growth(t, ringing(sigma, t), 90.0)


def test_growth_metric_from_bags_report_and_figure(tmp_path):
    """Two runs with the growth metric: their rows in report.md and growth.png side by side."""
    out = str(tmp_path / 'bags')
    os.makedirs(out)
    n = int(60 * RATE)
    t = np.arange(n) / RATE
    entry = {'figure': 'slow_mode', 'duration': 60.0,
             'metrics': [{'type': 'growth', 't_start': 1.2, 'window': 10.0, 'segment': 2.0}]}
    for name, sigma in (('up', 1 / 50), ('down', -1 / 10)):
        write_bag(out, name, n, [ringing(sigma, t), ringing(2 * sigma, t)], entry)
    res = analyse(out)
    for name, sigma in (('up', 1 / 50), ('down', -1 / 10)):
        exp = res['experiments'][name]
        assert 'error' not in exp
        for j, s in zip(JOINTS, (sigma, 2 * sigma)):
            assert exp['metrics']['growth'][j]['rate'] == pytest.approx(s, rel=0.05)
    paths = write_report(res, str(tmp_path / 'rep'))
    assert str(tmp_path / 'rep' / 'growth.png') in paths
    md = open(tmp_path / 'rep' / 'report.md').read()
    assert '## Slow mode: growth or decay after the kick' in md
    assert md.count('| grows |') == 2 and md.count('| decays |') == 2   # both joints each


def test_metric_comes_from_the_entry_not_the_figure(tmp_path):
    """A run labelled fig9 whose entry asks for max_deviation gets max_deviation."""
    out = str(tmp_path)
    n = int(25 * RATE)
    write_bag(out, 'odd', n, steps([0.004, 0.002], n),
              {'figure': 'fig9', 'metrics': [{'type': 'max_deviation', 't_step': 20.0}]})
    exp = analyse(out)['experiments']['odd']
    assert exp['metric'] == 'max_deviation'
    assert exp['joints']['shoulder']['max_deviation'] == pytest.approx(0.004, rel=1e-9)


def test_a_gap_in_the_bag_refuses_the_metrics(tmp_path):
    out = str(tmp_path)
    n = int(15 * RATE)
    write_bag(out, 'gappy', n, sines([0.01, 0.01], W10, n),
              {'metrics': [{'type': 'amplitude', 'frequency': W10}]})
    car = json.load(open(os.path.join(out, 'gappy.json')))
    car['run']['rate_hz'] = 2 * RATE              # the bag holds every other sample only
    json.dump(car, open(os.path.join(out, 'gappy.json'), 'w'))
    exp = analyse(out)['experiments']['gappy']
    assert 'missing' in exp['error'] and 'refused' in exp['error']


def test_failed_run_is_reported_and_fails_the_cli(tmp_path, capsys):
    write_sidecar(str(tmp_path), 'dead', {'metrics': []}, 1.0, status='failed')
    assert main([str(tmp_path), '--out', str(tmp_path / 'rep')]) == 1
    assert 'dead: run failed: controller died' in capsys.readouterr().err


@pytest.mark.parametrize('case', ['missing', 'empty', 'not_json', 'bad_key', 'old_format'])
def test_cli_bad_input_is_one_line_and_status_2(tmp_path, capsys, case):
    d = tmp_path / 'bags'
    if case != 'missing':
        d.mkdir()
    if case == 'not_json':
        (d / 'x').mkdir()
        (d / 'x.json').write_text('{not json')
    elif case == 'bad_key':
        write_sidecar(str(d), 'x', {'metrics': [{'type': 'amplitude', 'frequency': -1.0}]}, 1.0)
    elif case == 'old_format':
        (d / 'x').mkdir()
        (d / 'x.json').write_text(json.dumps({'name': 'x', 'figure': 'fig9'}))
    assert main([str(d)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('analyse_experiments: error: ')
    expect = {'missing': 'no such directory', 'empty': 'no experiment',
              'not_json': 'x.json: not JSON',
              'bad_key': 'x.json: run.metrics[0].frequency', 'old_format': 'x.json: format'}[case]
    assert expect in err[0]
    assert not (tmp_path / 'bags' / 'report').exists() and (case != 'missing' or not d.exists())
