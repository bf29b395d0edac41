"""The certified search: the filters it shapes and the pair it finds, checked independently.

The rejection measure |1 - Q(j w)| is checked against the closed form of the binomial family
and scipy's frequency response; the shaped filter's optimality within the noise budget against
a random search of the class; the ratio the search reports against the linearised closed loop
of the whole arm (the loop ``certify`` assembles), link-angle response to a motor-torque
disturbance at 0.5 rad/s, start vs found pair.
"""

import json
import os

from dob_common import paper
import numpy as np
import pytest
from scipy import signal

from dob_tools.certify import search as S
from dob_tools.certify.cli import main as certify_main
from dob_tools.certify.inputs import default_workspace_path, load_candidate, load_workspace
from dob_tools.certify.loop import closed_loop, plant_jacobian

HERE = os.path.dirname(os.path.abspath(__file__))
PARAMS = os.path.join(HERE, '..', '..', '..', 'dob_controller', 'config', 'paper_dob.yaml')
SPEC = os.path.join(HERE, '..', '..', 'config', 'design', 'paper_design.yaml')


def test_rejection_is_the_observer_sensitivity():
    for wc in (0.7, 2.0 / 3.0 * 4.1, 5.0):
        num, den = paper.binomial_filter(3, 1, 2, wc)
        closed = (0.5 / np.hypot(0.5, wc)) ** 3          # |s^3 / (s + wc)^3| at j 0.5
        _, h = signal.freqs(num, den, worN=[0.5])
        assert S.rejection(num, den, 0.5) == pytest.approx(closed, rel=1e-12)
        assert S.rejection(num, den, 0.5) == pytest.approx(abs(1.0 - h[0]), rel=1e-9)


def test_filter_class_is_one_minus_s_n_over_a_hurwitz_d():
    for j in paper.JOINTS:
        assert S.filter_class(*paper.binomial_filter(3, 1, 2, paper.BINOMIAL_CUTOFF[j])) == 3
        assert S.filter_class(*paper.Q_OPT[j]) == 3                   # eqs. (25)-(26) too
    assert S.filter_class([1.0], [1.0, 2.0, 1.0]) is None             # (2, 2, 1): 1 - Q != s^2/D
    assert S.filter_class([-3.0, 1.0], [1.0, -3.0, 1.0]) is None      # D not Hurwitz


def test_shaped_filter_is_the_best_of_its_class_within_the_budget():
    """No filter 1 - s^3/D of a random search within eq. (23) rejects 0.5 rad/s better."""
    base, _ = load_candidate(PARAMS, 'binomial')
    wqs, grid = S.load_budget(SPEC, base.joints)
    fine = np.geomspace(1e-3, 1e4, 20000)                # an independent, finer grid
    rng = np.random.default_rng(7)
    for (_, den), wq in zip(base.filters, wqs):
        num_s, den_s = S.shaped_filter(den, wq, grid)
        assert S.filter_class(num_s, den_s) == 3
        _, h = signal.freqs(num_s, den_s, worN=fine)
        hw = np.polyval(wq[0], 1j * fine) / np.polyval(wq[1], 1j * fine)
        assert np.max(np.abs(hw * h)) <= 1.0 + S.NOISE_TOLERANCE
        best = S.rejection(num_s, den_s)
        assert best < S.rejection(den[1:], den) / 2.5          # the binomial start
        d2 = den[1]                                            # on the budget: Q -> d2/s
        tried = 0
        for _ in range(3000):
            d = np.array([1.0, d2 * rng.uniform(0.8, 1.0), *np.exp(rng.uniform(0, 5, 2))])
            if np.any(np.roots(d).real >= 0) or S.noise_gain(d[1:], d, wq, grid) > 1.0:
                continue
            tried += 1
            assert S.rejection(d[1:], d) >= best * (1.0 - 1e-3)
        assert tried > 100


def _link_response(ctrl, arm, payload, q, w=0.5):
    """|q_i / d_i| at ``w`` of the closed loop, d a torque at the motor of joint i."""
    A, B = plant_jacobian(arm, q, payload)
    loop = closed_loop(ctrl, A, B)
    z = np.exp(1j * w * ctrl.dt)
    X = np.linalg.solve(z * np.eye(loop.A.shape[0]) - loop.A, loop.B)
    n = ctrl.n_joints
    return np.abs(np.diag(X[:n, :n]))


def _budget(base):
    return S.load_budget(SPEC, base.joints)


@pytest.mark.slow      # more than a few seconds: the full tier
def test_found_pair_passes_certify_and_rejects_better(tmp_path, capsys):
    """On the paper's arm at the paper's gains: >= 2.5x the binomial pair's rejection."""
    from flexible_arm_sim.params import load_arm_params
    base, _ = load_candidate(PARAMS, 'binomial')
    arm = load_arm_params(None)
    conds, _ = load_workspace(str(default_workspace_path()), base.n_joints)
    rows, best = S.search(base, arm, conds, _budget(base), levels=(0.75, 1.0), scales=(1.5,))
    assert best is not None and best['certified'] and best['level'] == 1.0
    assert best['score'] >= 2.5 and max(best['noise']) <= 1.0 + S.NOISE_TOLERANCE
    # the pair as written passes the certify command line, every condition
    out = tmp_path / 'found.yaml'
    S.write_candidate(str(out), best, 'test')
    js = tmp_path / 'found.json'
    assert certify_main([str(out), '--model', '--json', str(js)]) == 0
    capsys.readouterr()
    rec = json.loads(js.read_text())
    assert rec['certified'] and min(c['alpha'] for c in rec['conditions']) == pytest.approx(
        best['min_alpha'], rel=1e-6)
    # independent: the closed loop's link error to a 0.5 rad/s motor torque shrinks at least
    # by the ratio the |1 - Q| measure claims (on this arm the loop gains somewhat more: the
    # measure is the observer loop's sensitivity, the loop's nominal mismatch adds to it)
    found, _ = load_candidate(str(out), S.PROFILE)
    for c in conds[::4]:
        ratio = _link_response(base, arm, c['payload'], c['q']) / _link_response(
            found, arm, c['payload'], c['q'])
        assert np.all(ratio >= 0.95 * np.asarray(best['ratio'])), (c, ratio)
        assert np.all(ratio <= 1.5 * np.asarray(best['ratio'])), (c, ratio)
        assert np.all(ratio >= 2.5), (c, ratio)


def test_found_pair_holds_raised_postures_the_binomial_pair_does_not(tmp_path, capsys):
    """At 20 kg with link 1 raised, the binomial pair loses its margin, J_n x 3's pair not."""
    ws = tmp_path / 'raised.yaml'
    ws.write_text('q1: [0.25, 1.0]\nq2: [0.0]\npayload: [20.0]\n', encoding='utf-8')
    out = tmp_path / 'found.yaml'
    assert S.main([PARAMS, '--levels', '1', '--scales', '3', '--out', str(out)]) == 0
    js = {}
    for name, argv in (('binomial', [PARAMS, '--profile', 'binomial']), ('found', [str(out)])):
        js[name] = tmp_path / f'{name}.json'
        certify_main(argv + ['--model', str(ws), '--json', str(js[name])])
    capsys.readouterr()
    b, f = (json.loads(js[k].read_text())['conditions'] for k in ('binomial', 'found'))
    assert b[0]['alpha'] < 0.15 and b[1]['unstable_poles'] > 0
    assert all(r['verdict'] == 'pass' for r in f)


def test_a_candidate_the_data_refuse_is_not_chosen(tmp_path):
    """--data: the model-certified level-1 pair at J_n x 2 is refused on the data, not chosen.

    The data are the linearised arm's own with their fitted models
    (:func:`certify_synthetic.write_folder`, 0.5 to 149.5 rad/s), measured under the binomial
    pair at J_n x 2 with 40 kg on the arm at q2 = 0 - twice what the model's workspace (20 kg,
    q2 = pi/2) declares: there the level-1 pair's margin is below 0.15, level 0.5's 0.21.
    """
    from certify_synthetic import RUNS, write_folder
    from flexible_arm_sim.params import load_arm_params
    arm = load_arm_params(None)
    write_folder(tmp_path, [(40.0, (0.0, 0.0))], np.arange(0.5, 150.0, 1.0),
                 controller=dict(RUNS, j_n=[2.0 * j for j in RUNS['j_n']]))
    base, _ = load_candidate(PARAMS, 'binomial')
    conds = [{'payload': 20.0, 'q': (0.0, np.pi / 2)}]
    rows, best = S.search(base, arm, conds, _budget(base), levels=(0.5, 1.0), scales=(2.0,),
                          data_dir=str(tmp_path))
    assert [(r['certified'], r['data_ok']) for r in rows] == [(True, True), (True, False)]
    assert best['level'] == 0.5


def test_layered_start_is_the_later_file_over_the_earlier(tmp_path):
    """Start = the paper's binomial profile with a nominal model layered over it."""
    nominal = tmp_path / 'nominal.yaml'
    nominal.write_text('/**:\n  ros__parameters:\n    joint1.nominal_inertia: 185.0\n',
                       encoding='utf-8')
    base, _ = load_candidate(PARAMS, 'binomial')
    layered, _ = load_candidate([PARAMS, str(nominal)], 'binomial')
    assert layered.j_n == (185.0,) + base.j_n[1:]
    assert layered.filters == base.filters and layered.kp == base.kp


def test_cli_refuses_a_start_outside_the_class(tmp_path, capsys):
    other = tmp_path / 'other.yaml'
    other.write_text('/**:\n  ros__parameters:\n    profile.binomial.joint1.q_num: [1.0]\n'
                     '    profile.binomial.joint1.q_den: [1.0, 2.0, 1.0]\n', encoding='utf-8')
    rc = S.main([PARAMS, str(other), '--levels', '1', '--scales', '1'])
    _, err = capsys.readouterr()
    assert rc == 2 and err.count('\n') == 1 and 'joint1: the start filter is not' in err


@pytest.mark.slow      # more than a few seconds: the full tier
def test_the_noise_budget_of_the_spec_bounds_every_candidate(tmp_path, capsys):
    # eq. (23) of the paper's spec, W_Q = (s + 3)/8.2 (joint 1), (s + 2.2)/6.2 (joint 2): the
    # binomial Q tends to 3 wc / s, so |W_Q Q| tends to 3 wc / 8.2 - the paper's cutoffs sit on
    # the budget (equality), and so does every level of the search
    base, _ = load_candidate(PARAMS, 'binomial')
    budget = _budget(base)
    for f, (wq_num, wq_den) in zip(base.filters, budget[0]):
        wc = paper.binomial_cutoff(f[1])
        assert S.noise_gain(*f, (wq_num, wq_den), budget[1]) == pytest.approx(
            3.0 * wc * wq_num[0] / wq_den[0], rel=1e-3)
    js = tmp_path / 's.json'
    rc = S.main([PARAMS, '--levels', '0,1', '--scales', '2', '--spec', SPEC,
                 '--json', str(js)])
    out = capsys.readouterr().out
    rows = json.loads(js.read_text())['rows']
    assert rc == 0 and 'noise budget max |W_Q Q| <= 1' in out
    assert all(max(r['noise']) == pytest.approx(1.0, abs=S.NOISE_TOLERANCE) for r in rows)
    assert 'level 1, J_n x 2' in out.splitlines()[-1]
    # a start over the budget (W_Q doubled) is one line
    doubled = tmp_path / 'doubled.yaml'
    doubled.write_text(open(SPEC, encoding='utf-8').read().replace(
        'W_Q: {num: [1.0, 3.0], den: [8.2]}', 'W_Q: {num: [2.0, 6.0], den: [8.2]}'))
    rc = S.main([PARAMS, '--levels', '1', '--scales', '1', '--spec', str(doubled)])
    err = capsys.readouterr().err
    assert rc == 2 and err.count('\n') == 1 and 'over the noise budget' in err


def test_a_spec_without_a_stated_budget_is_one_line(tmp_path, capsys):
    spec = tmp_path / 'spec.yaml'
    text = open(SPEC, encoding='utf-8').read()
    spec.write_text(text.replace('W_Q: {num: [1.0, 3.0], den: [8.2]}', 'W_Q: derive'))
    rc = S.main([PARAMS, '--levels', '1', '--scales', '1', '--spec', str(spec)])
    err = capsys.readouterr().err
    assert rc == 2 and err.count('\n') == 1 and 'joint1.weights.W_Q' in err


@pytest.mark.parametrize('argv', [['--levels', '1.5'], ['--levels', 'x'], ['--scales', '0'],
                                  ['--scales', '-1']])
def test_bad_levels_and_scales_are_one_line(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        S.main([PARAMS] + argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2 and err.strip().count('\n') <= 1 and argv[0] in err


@pytest.mark.parametrize('argv, needle', [
    (['--frequency', '1e300'], '--frequency'), (['--frequency', 'nan'], '--frequency'),
    (['--frequency', '0'], '--frequency'), (['--min-alpha', 'inf'], '--min-alpha'),
    (['--min-alpha', '-0.1'], '--min-alpha')])
def test_bad_frequency_and_margin_are_one_line(argv, needle, capsys):
    rc = S.main([PARAMS, '--levels', '0', '--scales', '1'] + argv)
    err = capsys.readouterr().err
    assert rc == 2 and err.count('\n') == 1 and needle in err and 'Traceback' not in err
