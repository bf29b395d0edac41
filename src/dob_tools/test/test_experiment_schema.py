"""Experiment files (ROS-free): the paper's file validates, every bad key gets its own line."""

import json
import os

import pytest
import yaml

from dob_tools.experiments.deploy import deploy
from dob_tools.experiments.plan import (controller_args, format_value, load_params, PlanError,
                                        simulator_args)
from dob_tools.experiments.schema import (ExperimentFileError, load_experiment_file,
                                          load_experiment_files, validate_document)

HERE = os.path.dirname(os.path.abspath(__file__))
PAPER = os.path.join(HERE, '..', 'config', 'experiments', 'paper.yaml')


def _doc(**run):
    entry = {'name': 'r', 'profile': 'optimal', 'duration': 1.0, 'controller_params': ['/p.yaml']}
    entry.update(run)
    return {'format': 'dob_experiments/1', 'runs': [entry]}


def test_paper_file_validates_with_its_runs(tmp_path):
    doc = load_experiment_file(PAPER, {'design_dir': str(tmp_path)})
    runs = {r['name']: r for r in doc['runs']}
    assert len(runs) == 15
    assert runs['fig11_motor_optimal']['metrics'] == [{'type': 'max_deviation', 't_step': 3.0}]
    assert runs['fig10_link_binomial']['metrics'][0] == {'type': 'amplitude', 'frequency': 0.5,
                                                         'periods': 1}
    assert runs['swap_binomial_to_optimal']['swap'] == {'at': 20.0, 'to': 'optimal'}
    assert runs['fig9_optimal']['controller_params'][-1] == str(
        tmp_path / 'deployed_paper_pair.yaml')
    assert runs['fig10_motor_optimal_certified']['controller_params'][-1] == str(
        tmp_path / 'dob_params.yaml')
    groups = {}
    for r in runs.values():
        if r['compare']:
            groups.setdefault(r['compare']['group'], set()).add(r['compare']['filter'])
    assert all(v == {'binomial', 'optimal'} for v in groups.values()) and len(groups) == 7


@pytest.mark.parametrize('run, key', [
    ({'duration': 0.0}, 'runs[0] (r).duration'),
    ({'timing': 'fast'}, 'runs[0] (r).timing'),
    ({'colour': 'red'}, 'runs[0] (r).colour'),
    ({'profile': None}, 'runs[0] (r).profile'),
    ({'reference': {'joint1': {'type': 'sine', 'amplitude': 'big'}}},
     'runs[0] (r).reference.joint1.amplitude'),
    ({'disturbance': {'side': 'top', 'terms': [{'joint': '*', 'type': 'step'}]}},
     'runs[0] (r).disturbance.side'),
    ({'disturbance': {'side': 'link', 'terms': [{'joint': '*', 'type': 'ramp'}]}},
     'runs[0] (r).disturbance.terms[0].type'),
    ({'disturbance': {'side': 'link', 'terms': [{'joint': '*', 'type': 'step',
                                                 'amplitude': float('nan')}]}},
     'runs[0] (r).disturbance.terms[0].amplitude'),
    ({'swap': {'at': 5.0, 'to': 'optimal'}}, 'runs[0] (r).swap.at'),
    ({'metrics': [{'type': 'amplitude'}]}, 'runs[0] (r).metrics[0].frequency'),
    ({'metrics': [{'type': 'max_deviation'}]}, 'runs[0] (r).metrics[0].t_step'),
    ({'metrics': [{'type': 'swap', 'frequency': 1.0}]}, 'runs[0] (r).metrics[0]'),
    ({'metrics': [{'type': 'growth'}]}, 'runs[0] (r).metrics[0].t_start'),
    ({'metrics': [{'type': 'growth', 't_start': 1.0, 'segment': 0.0}]},
     'runs[0] (r).metrics[0].segment'),
    ({'duration': 30.0, 'metrics': [{'type': 'growth', 't_start': 1.0}]},
     'runs[0] (r).metrics[0]'),            # two windows of 20 s do not fit after t_start
    ({'simulator': {'rate_hz': 10.0}}, 'runs[0] (r).simulator.rate_hz'),
    ({'controller': {'active_profile': 'x'}}, 'runs[0] (r).controller.active_profile'),
    ({'excitation': {'joint1.excitation.amplitude': [1.0, 'a']}},
     'runs[0] (r).excitation.joint1.excitation.amplitude'),
    ({'compare': {'group': 'g', 'filter': 'best'}}, 'runs[0] (r).compare.filter'),
    ({'controller_params': ['${nope}/x.yaml']}, 'runs[0] (r).controller_params[0]'),
])
def test_every_bad_key_is_one_line_naming_it(run, key):
    with pytest.raises(ExperimentFileError) as err:
        validate_document(_doc(**run), source='f.yaml')
    lines = err.value.problems
    assert sum(line.startswith(f'f.yaml: {key}:') for line in lines) == 1, lines


@pytest.mark.parametrize('run, key, count', [
    ({'metrics': [{'type': 'amplitude', 'frequency': 1.0}] * 101}, 'runs[0] (r).metrics',
     '101 metrics, at most 100'),
    ({'disturbance': {'side': 'link', 'terms': [
        {'joint': '*', 'type': 'step', 't0': 1.0, 'amplitude': 1.0}] * 101}},
     'runs[0] (r).disturbance.terms', '101 terms, at most 100'),
    ({'reference': {f'j{i}': {'type': 'hold'} for i in range(65)}}, 'runs[0] (r).reference',
     '65 joints, at most 64'),
    ({'controller_params': ['/p.yaml'] * 33}, 'runs[0] (r).controller_params',
     '33 files, at most 32'),
])
def test_the_lists_of_a_run_are_bounded_before_they_are_checked(run, key, count):
    with pytest.raises(ExperimentFileError) as err:
        validate_document(_doc(**run), source='f.yaml')
    assert f'f.yaml: {key}: {count}' in err.value.problems, err.value.problems
    assert len(err.value.problems) == 1        # the entries themselves were not checked


def test_duplicate_names_within_and_across_files(tmp_path):
    doc = _doc()
    doc['runs'].append(dict(doc['runs'][0]))
    with pytest.raises(ExperimentFileError, match=r"runs\[1\].name: 'r' already used"):
        validate_document(doc, source='f.yaml')
    a, b = tmp_path / 'a.yaml', tmp_path / 'b.yaml'
    a.write_text(yaml.safe_dump(_doc()))
    b.write_text(yaml.safe_dump(_doc()))
    with pytest.raises(ExperimentFileError, match="run 'r' also in"):
        load_experiment_files([str(a), str(b)])


def test_unreadable_and_non_yaml_files_are_one_line(tmp_path):
    with pytest.raises(ExperimentFileError, match='cannot read'):
        load_experiment_file(str(tmp_path / 'missing.yaml'))
    bad = tmp_path / 'bad.yaml'
    bad.write_text('runs: [\n')
    with pytest.raises(ExperimentFileError, match=r'not valid YAML \(line'):
        load_experiment_file(str(bad))


def test_format_value_keeps_the_type():
    assert format_value(1.0) == '1.0' and format_value(2) == '2'
    assert format_value([0, 1]) == '[0, 1]' and format_value(['a', 'b']) == '[a, b]'
    assert format_value('true') == "'true'" and format_value('1.5') == "'1.5'"
    assert yaml.safe_load(format_value(1e-7)) == 1e-7
    assert isinstance(yaml.safe_load(format_value(1e-7)), float)


def test_arguments_follow_the_joints_of_the_data(tmp_path):
    """Seven joints with their own names: references and disturbance terms follow the data."""
    joints = [f'j{i}' for i in range(7)]
    params = tmp_path / 'p.yaml'
    params.write_text(yaml.safe_dump({'/**': {'ros__parameters': {'joints': joints}}}))
    run = validate_document(_doc(
        controller_params=[str(params)],
        reference={'*': {'type': 'hold', 'offset': 0.0}, 'j3': {'offset': 0.5}},
        disturbance={'side': 'motor', 'terms': [{'joint': 'j6', 'type': 'step', 'amplitude': 2.0,
                                                 't0': 1.0}, {'joint': 0, 'type': 'sinusoid',
                                                              'frequency': 3.0}]},
        excitation={'j1.excitation.type': 'multisine'}))['runs'][0]
    assert load_params(run['controller_params'])['joints'] == joints
    args = controller_args(run, joints)
    assert args[:3] == ['--ros-args', '--params-file', str(params)]
    assert '-p' in args and 'j3.reference.offset:=0.5' in args
    assert 'j6.reference.type:=hold' in args and 'j1.excitation.type:=multisine' in args
    sim = simulator_args(run, joints)
    assert 'disturbance.joint:=[6, 0]' in sim and 'disturbance.side:=motor' in sim
    assert 'disturbance.type:=[step, sinusoid]' in sim and 'max_duration:=1.0' in sim
    bad = dict(run, disturbance={'side': 'link', 'terms': [{'joint': 'elbow', 'type': 'step',
                                                            'amplitude': 1.0, 't0': 0.0,
                                                            'frequency': 0.0, 'phase': 0.0}]})
    with pytest.raises(PlanError, match="'elbow' is not a simulator joint"):
        simulator_args(bad, joints)


def test_deploy_writes_the_records_filters(tmp_path):
    rec = {'joints': [{'joint': 'a', 'kp': 1.0, 'kd': 2.0, 'J_n': 3.0, 'B_n': 4.0,
                       'filters': {'optimal_raw': {'num': [2.0, 1.0], 'den': [1.0, 2.0, 1.0],
                                                   'label': 'opt'},
                                   'binomial_spec': {'num': [3.0, 1.0], 'den': [1.0, 3.0, 1.0],
                                                     'label': 'bin'}}}]}
    path = tmp_path / 'record.json'
    path.write_text(json.dumps(rec))
    out = tmp_path / 'out.yaml'
    deploy(str(path), str(out))
    params = load_params([str(out)])
    assert params['profile.optimal.a.q_den'] == [1.0, 2.0, 1.0]
    assert params['profile.binomial.a.q_num'] == [3.0, 1.0]
    assert params['a.kp'] == 1.0 and params['joints'] == ['a']
    del rec['joints'][0]['filters']['optimal_raw']
    path.write_text(json.dumps(rec))
    with pytest.raises(ValueError, match="joint a: no filter 'optimal_raw'"):
        deploy(str(path), str(out))


def test_a_sweep_is_the_product_of_its_axes():
    """One entry -> one run per point, first axis outermost, typed values, formatted text."""
    entry = {'sweep': {'m': [0.0, 2.5], 'q': [0.1, 0.2, 0.3], 'j': ['a', 'b']},
             'name': 's_${m_index}_${q_index}_${j}', 'profile': 'optimal',
             'duration': 1.0, 'controller_params': ['/p.yaml'],
             'description': 'm ${m:g} kg, q ${q:.2f}, ${j} (${design_dir})',
             'reference': {'${j}': {'type': 'hold', 'offset': '${q}'}},
             'simulator': {'payload': '${m}',
                           'sensing.seed': '${100 * (3 * m_index + q_index) + j_index + 1}'}}
    runs = validate_document({'format': 'dob_experiments/1', 'runs': [entry]},
                             source='f.yaml')['runs']
    expected = [(mi, m, qi, q, ji, j) for mi, m in enumerate((0.0, 2.5))
                for qi, q in enumerate((0.1, 0.2, 0.3)) for ji, j in enumerate('ab')]
    assert len(runs) == len(expected) == 12
    for run, (mi, m, qi, q, ji, j) in zip(runs, expected):
        assert run['name'] == f's_{mi}_{qi}_{j}'
        assert run['description'] == f'm {m:g} kg, q {q:.2f}, {j} (${{design_dir}})'
        assert run['reference'] == {j: {'type': 'hold', 'offset': q}}
        assert run['simulator'] == {'payload': m, 'sensing.seed': 100 * (3 * mi + qi) + ji + 1}
        assert type(run['simulator']['sensing.seed']) is int


@pytest.mark.parametrize('sweep, extra, needle', [
    ({'q': []}, {}, 'runs[0].sweep: q: must be a non-empty list'),
    ({'q': [[1]]}, {}, 'runs[0].sweep: q: must be a non-empty list'),
    ([1, 2], {}, 'runs[0].sweep: must be a mapping'),
    ({f'a{i}': [1] for i in range(9)}, {}, '9 axes, at most 8'),
    ({'q_index': [1]}, {}, 'not ending in _index'),
    ({'a': list(range(40)), 'b': list(range(30))}, {}, 'runs: 1200 runs (sweeps expanded), '
                                                       'at most 1000'),
    ({'q': [1, 2]}, {'name': 'r'}, "runs[0].sweep[1].name: 'r' already used by runs[0].sweep[0]"),
    ({'q': [0.5]}, {'name': 'r_${q}'}, "runs[0].sweep[0].name: 'r_0.5' is not a plain name"),
    ({'q': [1]}, {'name': 'r_${q + nope}'}, 'runs[0].sweep: ${q + nope}: only integer'),
    ({'q': [1]}, {'name': 'r_${q ** 99}'}, 'runs[0].sweep: ${q ** 99}: only integer'),
    ({'q': [1]}, {'name': 'r_${q:.2f'}, None),
    ({'q': ['a']}, {'name': 'r_${q:.2f}'}, 'runs[0].sweep: Unknown format code'),
])
def test_bad_sweeps_are_one_line_each(sweep, extra, needle):
    """Bad axes, too many runs (counted before expanding), clashing or bad generated names."""
    entry = dict({'name': 'r_${q}'}, **extra) if 'q' in sweep else dict(extra, name='r')
    entry.update(sweep=sweep, profile='optimal', duration=1.0, controller_params=['/p.yaml'])
    doc = {'format': 'dob_experiments/1', 'runs': [entry]}
    if needle is None:          # an unclosed ${ is text: the name is then not a plain name
        needle = 'is not a plain name'
    with pytest.raises(ExperimentFileError) as err:
        validate_document(doc, source='f.yaml')
    assert sum(needle in line for line in err.value.problems) == 1, err.value.problems
    assert all(line.startswith('f.yaml: ') for line in err.value.problems)
