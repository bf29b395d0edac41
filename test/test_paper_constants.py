"""Every shipped YAML file agrees with the one home of the paper's numbers.

The paper's numbers live in :mod:`dob_common.paper` only. This test reads the shipped
files as plain YAML (an independent reader) and compares each paper number they hold with it:
the arm (``paper_arm.yaml``: Tables A-1, C-I), the controller (``paper_dob.yaml``: Tables B-I,
C-I, eqs. (25)/(26), the binomial filters, Fig. 9's reference), the design spec
(``paper_design.yaml``: eq. (20)'s plant family, Table B-I, eqs. (21)-(23), (25)/(26)) and the
experiment file (``paper.yaml``: the excitations of Figs. 9-11).
"""

import math
import os

from dob_common import paper
import pytest
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ARM = os.path.join(ROOT, 'src', 'flexible_arm_sim', 'config', 'paper_arm.yaml')
DOB = os.path.join(ROOT, 'src', 'dob_controller', 'config', 'paper_dob.yaml')
DESIGN = os.path.join(ROOT, 'src', 'dob_tools', 'config', 'design', 'paper_design.yaml')
EXPERIMENTS = os.path.join(ROOT, 'src', 'dob_tools', 'config', 'experiments', 'paper.yaml')


def _load(path):
    with open(path, encoding='utf-8') as f:
        return yaml.safe_load(f)


def _close(a, b, rel=1e-12):
    a, b = list(map(float, a)), list(map(float, b))
    return len(a) == len(b) and all(math.isclose(x, y, rel_tol=rel, abs_tol=1e-300)
                                    for x, y in zip(a, b))


def _check_arm(arm):
    assert arm['gravity'] == paper.GRAVITY
    assert len(arm['links']) == len(paper.TABLE_A1)
    for link, table in zip(arm['links'], paper.TABLE_A1):
        assert link == table
    assert [j['name'] for j in arm['joints']] == list(paper.JOINTS)
    for joint in arm['joints']:
        assert {k: v for k, v in joint.items() if k != 'name'} == paper.TABLE_C1[joint['name']]


def test_arm_file_is_tables_a1_and_c1():
    _check_arm(_load(ARM))


def test_the_cores_paper_arm_is_the_shipped_arm_file():
    from dob_common.plant.model import paper_arm
    from flexible_arm_sim.params import load_arm_params
    assert paper_arm() == load_arm_params(ARM)


def test_controller_file_is_tables_b1_c1_and_eqs_25_26():
    p = _load(DOB)['/**']['ros__parameters']
    assert p['joints'] == list(paper.JOINTS)
    fig9 = paper.FIGURES['fig9']['reference']
    for j in paper.JOINTS:
        assert p[f'{j}.kp'] == paper.TABLE_B1[j]['kp']
        assert p[f'{j}.kd'] == paper.TABLE_B1[j]['kd']
        assert p[f'{j}.nominal_inertia'] == paper.TABLE_C1[j]['J_n']
        assert p[f'{j}.nominal_damping'] == paper.NOMINAL_DAMPING[j]
        num, den = paper.Q_OPT[j]
        assert (p[f'{j}.q_num'], p[f'{j}.q_den']) == (num, den)
        assert (p[f'profile.optimal.{j}.q_num'], p[f'profile.optimal.{j}.q_den']) == (num, den)
        b_num, b_den = paper.binomial_filter(paper.STRUCTURE['n'], paper.STRUCTURE['k'],
                                             paper.STRUCTURE['q'], paper.BINOMIAL_CUTOFF[j])
        assert _close(p[f'profile.binomial.{j}.q_num'], b_num)
        assert _close(p[f'profile.binomial.{j}.q_den'], b_den)
        assert p[f'{j}.reference.type'] == fig9['type']
        assert p[f'{j}.reference.amplitude'] == fig9['amplitude']
        assert p[f'{j}.reference.frequency'] == fig9['frequency']


def test_design_spec_is_eq_20_family_table_b1_and_eqs_21_to_26():
    spec = _load(DESIGN)['joints']
    law = paper.two_link_inertia()
    assert list(spec) == list(paper.JOINTS)
    for j, entry in spec.items():
        c1 = paper.TABLE_C1[j]
        assert entry['nominal'] == {'J_n': c1['J_n'], 'B_n': paper.NOMINAL_DAMPING[j]}
        plant = entry['plant']
        assert {k: plant[k] for k in ('K_f', 'B', 'B_M', 'J_M')} == {
            k: c1[k] for k in ('K_f', 'B', 'B_M', 'J_M')}
        base, cos_, p_base, p_cos = law[j]
        # J over q2 (base +- cos): the shipped range is App. A's rounded to whole kg m^2
        # (joint 1: 100.02 +- 50 -> [50, 150]); kept so the designed filters stay the same
        J = plant['J'] if isinstance(plant['J'], list) else [plant['J']] * 2
        assert J[0] == pytest.approx(base - cos_, abs=0.05)
        assert J[1] == pytest.approx(base + cos_, abs=0.05)
        arm_sq = plant['payload']['arm_sq']
        arm_sq = arm_sq if isinstance(arm_sq, list) else [arm_sq] * 2
        assert arm_sq == [p_base - p_cos, p_base + p_cos]
        assert {k: entry['controller'][k] for k in ('kp', 'kd')} == paper.TABLE_B1[j]
        assert entry['structure'] == paper.STRUCTURE
        w = entry['weights']
        assert (w['W_U']['num'], w['W_U']['den']) == paper.W_U[j]
        assert (w['W_Q']['num'], w['W_Q']['den']) == paper.W_Q[j]
        (ref,) = entry['reference_filters'].values()
        assert (ref['num'], ref['den']) == paper.Q_OPT[j]


def test_experiment_file_excites_figs_9_to_11_as_the_paper():
    runs = _load(EXPERIMENTS)['runs']
    seen = set()
    for run in runs:
        fig = paper.FIGURES.get(run.get('figure'))
        if fig is None:
            continue
        seen.add(run['figure'])
        if 'reference' in fig:
            ref = run['reference']['*']
            assert {k: ref[k] for k in fig['reference']} == fig['reference']
            assert run['metrics'][0]['frequency'] == fig['reference']['frequency']
        if 'disturbance' in fig:
            (term,) = run['disturbance']['terms']
            want = fig['disturbance']
            assert term['type'] == want['type'] and term['amplitude'] == want['amplitude']
            if 'frequency' in want:
                assert term['frequency'] == want['frequency']
                assert run['metrics'][0]['frequency'] == want['frequency']
            # the step time is the project's (t0 = 3 s, a shorter run; the paper's is 20 s)
    assert seen == set(paper.FIGURES)


def test_the_check_fails_on_a_changed_number():
    # the same check on the arm file with one Table C-I number changed must fail
    arm = _load(ARM)
    arm['joints'][0]['K_f'] = 11000.0
    with pytest.raises(AssertionError):
        _check_arm(arm)
