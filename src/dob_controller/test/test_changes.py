"""The controller's one parameter path without ROS: dob_controller.changes.apply."""

import os

from dob_common.qfilter import QFilter
import numpy as np
import pytest
import yaml

from dob_controller import changes
from dob_controller import law
from dob_controller import params as P

PAPER = os.path.join(os.path.dirname(__file__), '..', 'config', 'paper_dob.yaml')


def _load(path=PAPER):
    with open(path, encoding='utf-8') as f:
        return yaml.safe_load(f)['/**']['ros__parameters']


@pytest.fixture
def start():
    """Return the values and context of a controller started with the shipped file."""
    given = _load()
    specs = P.expand_schema(given['joints'], given['profiles'])
    values = {**P.defaults(specs), **given}
    ctx = changes.Context(frozenset(s.name for s in specs) | {'use_sim_time'},
                          frozenset(s.name for s in specs if s.read_only),
                          1.0 / values['rate_hz'], tuple(law.filters_from_params(values)),
                          values['active_profile'])
    return values, ctx


def _pair(values, stem):
    return QFilter(values[stem + '.q_num'], values[stem + '.q_den'])


def _load_one_at_a_time(values, ctx, items):
    """Apply ``items`` as ``ros2 param load`` does: one request per parameter, in order."""
    results = []
    for name, value in items:
        out = changes.apply(values, {name: value}, ctx)
        results.append((name, out))
        if isinstance(out, changes.Accepted):
            values = out.values
            ctx = ctx._replace(running=out.update.filters, asked=out.asked)
    return values, results


def test_a_profile_switch_pulls_in_its_filters(start):
    values, ctx = start
    out = changes.apply(values, {'active_profile': 'binomial'}, ctx)
    assert isinstance(out, changes.Accepted), out
    assert out.update.active == 'binomial' and out.update.staged == []
    assert out.update.filters == tuple(_pair(values, f'profile.binomial.{j}')
                                       for j in values['joints'])
    assert values['active_profile'] == 'optimal'     # the input is not modified


def test_fixed_parameters_accept_their_value_and_refuse_a_change_by_name(start):
    values, ctx = start
    same = changes.apply(values, {'joints': list(values['joints']), 'rate_hz': 1000.0}, ctx)
    assert isinstance(same, changes.Accepted) and same.update.filters == ctx.running
    order = changes.apply(values, {'profiles': ['binomial', 'optimal']}, ctx)
    assert order.changes['profiles'] == ['optimal', 'binomial']    # the node's order kept
    for name, value in (('joints', ['a']), ('rate_hz', 500.0),
                        ('joint1.torque_limit', 1.0), ('profiles', ['optimal'])):
        out = changes.apply(values, {name: value}, ctx)
        assert isinstance(out, changes.Refused), name
        assert out.reasons[0].startswith(f'{name} is fixed after start-up'), out


def test_names_and_sizes_are_refused_before_any_work(start, monkeypatch):
    values, ctx = start

    def no_roots(*_):
        raise AssertionError('a refused request was factored')

    monkeypatch.setattr(np, 'roots', no_roots)
    monkeypatch.setattr(np.linalg, 'eigvals', no_roots)
    cases = {
        '': ({'': 1.0}, "parameter name ''"),
        'NUL': ({'joint1.kp\x00zzz': 5.0}, 'printable'),
        'long name': ({'x' * 300: 1.0}, 'printable'),
        'undeclared': ({'nonexistent': 1.0}, "undeclared parameter 'nonexistent'"),
        'long array': ({'joint1.q_num': [1.0] * 10000, 'joint1.q_den': [1.0] * 10001},
                       'an array of 10000 elements'),
        'long string': ({'profile.optimal.description': 'x' * 5000}, 'a string of 5000'),
    }
    for what, (request, reason) in cases.items():
        out = changes.apply(values, request, ctx)
        assert isinstance(out, changes.Refused) and reason in out.reasons[0], (what, out)


def test_a_coefficient_array_over_the_order_limit_is_refused_by_length(start, monkeypatch):
    values, ctx = start
    monkeypatch.setattr(np, 'roots', lambda *_: pytest.fail('factored'))
    n = P.MAX_FILTER_ORDER + 2
    out = changes.apply(values, {'joint1.q_num': [1.0] * (n - 1), 'joint1.q_den': [1.0] * n},
                        ctx)
    assert isinstance(out, changes.Refused)
    assert f'joint1.q_den has {n} coefficients' in '; '.join(out.reasons)


def test_a_half_pair_is_staged_and_the_running_filter_kept(start):
    values, ctx = start
    out = changes.apply(values, {'joint1.q_num': [3.0, 3.0, 1.0]}, ctx)
    assert isinstance(out, changes.Accepted)
    assert out.update.filters[0] == ctx.running[0] and out.update.staged == ['joint1']
    assert out.note.startswith('staged') and out.values['active_profile'] == ''
    done = changes.apply(out.values, {'joint1.q_den': [1.0, 3.0, 3.0, 1.0]},
                         ctx._replace(running=out.update.filters, asked=out.asked))
    assert done.update.filters[0] == QFilter([3.0, 3.0, 1.0], [1.0, 3.0, 3.0, 1.0])
    assert done.update.staged == [] and done.update.active == 'custom'


@pytest.mark.parametrize('order', ['file', 'sorted'])
def test_a_file_loaded_one_parameter_at_a_time_ends_on_its_profile(start, order):
    """The shipped file's optimal filters, edited, loaded into a controller on them.

    In file order ``active_profile`` comes before the filters; in a dump's (sorted) order the
    live filters come before the profile's: both pass through a custom state and end with
    the asked profile active and its (new) filters live.
    """
    values, ctx = start
    new = dict(_load())
    for j, scale in (('joint1', 1.1), ('joint2', 1.2)):
        for stem in (j, f'profile.optimal.{j}'):
            for part in ('q_num', 'q_den'):
                new[f'{stem}.{part}'] = [c * scale ** (len(new[f'{stem}.{part}']) - 1 - i)
                                         for i, c in enumerate(new[f'{stem}.{part}'])]
    items = list(new.items()) if order == 'file' else sorted(new.items())
    after, results = _load_one_at_a_time(values, ctx, items)
    assert all(isinstance(out, changes.Accepted) for _, out in results), \
        [(n, o) for n, o in results if isinstance(o, changes.Refused)]
    last = results[-1][1].update
    assert after['active_profile'] == 'optimal' and last.active == 'optimal'
    assert last.staged == []
    assert last.filters == tuple(QFilter(new[f'profile.optimal.{j}.q_num'],
                                         new[f'profile.optimal.{j}.q_den'])
                                 for j in values['joints'])


def test_custom_asked_for_stays_custom(start):
    values, ctx = start
    out = changes.apply(values, {'active_profile': '', 'joint1.kp': 1000.0}, ctx)
    assert out.asked is None and out.update.active == 'custom'
    back = changes.apply(out.values, {'joint1.q_num': values['joint1.q_num']},
                         ctx._replace(asked=out.asked))
    assert back.update.active == 'custom'


def test_switch_at_schedules_the_update(start):
    values, ctx = start
    out = changes.apply(values, {'switch_at': 20.0, 'active_profile': 'binomial'}, ctx)
    assert out.update.at_ns == 20_000_000_000 and out.update.active == 'binomial'
    assert changes.apply(values, {'joint1.kp': 10.0}, ctx).update.at_ns == 0


def test_rclpy_own_parameters_pass_untouched(start):
    values, ctx = start
    out = changes.apply(values, {'use_sim_time': True}, ctx)
    assert isinstance(out, changes.Accepted) and out.changes == {'use_sim_time': True}
    assert 'use_sim_time' not in out.values
