# dob_tools/design/spec.py - load and validate the Q-filter design spec (YAML)
"""Design spec of the offline Q-filter designer (Yun & Su 2014, Sec. IV, Tables B-I, C-I).

Layout (per joint, any number of joints, in file order)::

    design: {grid: {lo: 1.0e-2, hi: 1000.0, points: 3000}, margin: 0.02}   # optional
    joints:
      joint1:
        nominal: {J_n: 200.0, B_n: 80.0}
        plant: {J: [50.0, 150.0], K_f: 12000.0, B: 40.0, B_M: 40.0, J_M: 100.0,
                payload: {mass: [0.0, 20.0], arm_sq: [0.0, 4.0]}}          # payload optional
        controller: {kp: 1200.0, kd: 1000.0,
                     pd_velocity: motor, dob_velocity: motor}  # optional, 'motor' or 'link'
        structure: {n: 3, k: 1, q: 2}
        weights:
          W_U: {num: [...], den: [...]}      # or 'derive'
          W_Q: {num: [1.0, 3.0], den: [8.2]} # or 'derive'
          W_C: {lambda: 1.0e-3}              # W_C = 1/(s + lambda)^(q+1)
        binomial_cutoff: max                 # or a number [rad/s]
        reference_filters: {paper_eq25: {num: [...], den: [...]}}   # optional

Plant values are a number, a ``[lo, hi]`` range or ``{values: [...]}``.  ``pd_velocity`` and
``dob_velocity`` name the velocity fed to the D term and to the observer in the deployed
controller (default: ``dob_tools.loop_analysis.CHOSEN_PD_VELOCITY`` /
``CHOSEN_DOB_VELOCITY``, the motor velocity); the family closed-loop check of the
certificate uses them.

Bounds, checked before any design work (a spec beyond one is refused naming the key):
the file itself at most 4 MiB and 200000 YAML nodes with its aliases expanded
(:func:`dob_common.files.load_yaml`); ``design.grid.points`` 50 .. 100000; at most 64 joints,
each name at most 64 characters; ``{values: [..]}`` at most 1000 values; a transfer function's
``num``/``den`` at most 20 coefficients; at most 16 ``reference_filters``; a numeric
``binomial_cutoff`` inside ``design.grid`` ``[lo, hi]``; ``source`` at most 1000 characters.
"""

import math
import numbers

from dob_common.dob import CHOSEN_DOB_VELOCITY, CHOSEN_PD_VELOCITY, VELOCITY_SOURCES
from dob_common.files import InputFileError, load_yaml

__all__ = ['load_spec', 'validate_spec']

MAX_GRID_POINTS = 100_000
MAX_JOINTS = 64
MAX_NAME = 64
MAX_VALUES = 1000
MAX_COEFFS = 20
MAX_REFERENCE_FILTERS = 16
MAX_SOURCE = 1000

_PLANT_KEYS = ('J', 'K_f', 'B', 'B_M', 'J_M')


class _Err:
    def __init__(self, path):
        self.path = path

    def __call__(self, key, msg):
        return ValueError(f'{self.path}: key {key!r}: {msg}')


def _num(err, key, v, positive=True, allow_zero=False):
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        raise err(key, f'expected a number, got {v!r}')
    v = float(v)
    if not math.isfinite(v):
        raise err(key, f'must be finite, got {v!r}')
    if positive and (v < 0 or (v == 0 and not allow_zero)):
        raise err(key, f'must be {">= 0" if allow_zero else "> 0"}, got {v!r}')
    return v


def _value_or_range(err, key, v, allow_zero=False):
    if isinstance(v, dict):
        if set(v) != {'values'} or not isinstance(v['values'], list) or not v['values']:
            raise err(key, 'expected {values: [..]}')
        if len(v['values']) > MAX_VALUES:
            raise err(key, f'{len(v["values"])} values, at most {MAX_VALUES}')
        return {'values': [_num(err, key, x, allow_zero=allow_zero) for x in v['values']]}
    if isinstance(v, list):
        if len(v) != 2:
            raise err(key, f'a range must be [lo, hi], got {v!r}')
        lo, hi = (_num(err, key, x, allow_zero=allow_zero) for x in v)
        if lo > hi:
            raise err(key, f'range lo > hi: {v!r}')
        return [lo, hi]
    return _num(err, key, v, allow_zero=allow_zero)


def _tf(err, key, v):
    if not isinstance(v, dict) or set(v) != {'num', 'den'}:
        raise err(key, 'expected {num: [...], den: [...]}')
    out = {}
    for part in ('num', 'den'):
        seq = v[part]
        if not isinstance(seq, list) or not seq:
            raise err(f'{key}.{part}', 'expected a non-empty list of numbers')
        if len(seq) > MAX_COEFFS:
            raise err(f'{key}.{part}', f'{len(seq)} coefficients, at most {MAX_COEFFS}')
        out[part] = [_num(err, f'{key}.{part}', x, positive=False) for x in seq]
    if not any(out['den']):
        raise err(f'{key}.den', 'denominator is zero')
    return out


def _velocity(err, key, ctrl, name, default):
    v = ctrl.get(name, default)
    if not isinstance(v, str) or v not in VELOCITY_SOURCES:
        raise err(f'{key}.controller.{name}',
                  f"expected one of {', '.join(map(repr, VELOCITY_SOURCES))}, got {v!r}")
    return v


_ROOT_KEYS = ('source', 'design', 'joints')
_DESIGN_KEYS = ('grid', 'margin')
_GRID_KEYS = ('lo', 'hi', 'points')
_JOINT_KEYS = ('nominal', 'plant', 'controller', 'structure', 'weights', 'binomial_cutoff',
               'reference_filters')
_SUB_KEYS = {'nominal': ('J_n', 'B_n'), 'plant': _PLANT_KEYS + ('payload',),
             'controller': ('kp', 'kd', 'pd_velocity', 'dob_velocity'),
             'structure': ('n', 'k', 'q'), 'weights': ('W_U', 'W_Q', 'W_C')}


def _known(err, key, mapping, allowed):
    """Refuse the first key of ``mapping`` that is not in ``allowed`` (a typo is no default)."""
    for k in mapping:
        if k not in allowed:
            where = f'{key}.{k}' if key else str(k)
            raise err(where, f"unknown key (expected one of {', '.join(allowed)})")


def _section(err, key, parent, name, kind=dict):
    if name not in parent:
        raise err(f'{key}.{name}', 'missing')
    v = parent[name]
    if not isinstance(v, kind):
        raise err(f'{key}.{name}', f'expected a {kind.__name__}')
    if kind is dict and name in _SUB_KEYS:
        _known(err, f'{key}.{name}', v, _SUB_KEYS[name])
    return v


def validate_spec(raw, path='<spec>'):
    """Return the normalised spec dict or raise ``ValueError`` naming ``path`` and the key."""
    err = _Err(path)
    if not isinstance(raw, dict):
        raise err('<root>', 'expected a mapping')
    _known(err, '', raw, _ROOT_KEYS)
    design = raw.get('design') or {}
    if not isinstance(design, dict):
        raise err('design', 'expected a mapping')
    _known(err, 'design', design, _DESIGN_KEYS)
    grid = design.get('grid', {})
    if not isinstance(grid, dict):
        raise err('design.grid', 'expected a mapping')
    _known(err, 'design.grid', grid, _GRID_KEYS)
    points = grid.get('points', 3000)
    if isinstance(points, bool) or not isinstance(points, int):
        raise err('design.grid.points', f'expected an integer, got {points!r}')
    g = {'lo': _num(err, 'design.grid.lo', grid.get('lo', 1e-2)),
         'hi': _num(err, 'design.grid.hi', grid.get('hi', 1e3)),
         'points': points}
    if g['lo'] >= g['hi'] or g['points'] < 50:
        raise err('design.grid', 'need lo < hi and points >= 50')
    if g['points'] > MAX_GRID_POINTS:
        raise err('design.grid.points', f'{points} points, at most {MAX_GRID_POINTS}')
    if len(str(raw.get('source', ''))) > MAX_SOURCE:
        raise err('source', f'longer than {MAX_SOURCE} characters')
    margin = _num(err, 'design.margin', design.get('margin', 0.02))
    if margin >= 0.5:
        raise err('design.margin', 'must be < 0.5')
    joints_raw = raw.get('joints')
    if not isinstance(joints_raw, dict) or not joints_raw:
        raise err('joints', 'expected a non-empty mapping of joint name -> joint spec')
    if len(joints_raw) > MAX_JOINTS:
        raise err('joints', f'{len(joints_raw)} joints, at most {MAX_JOINTS}')
    joints = []
    for name, j in joints_raw.items():
        key = f'joints.{str(name)[:MAX_NAME]}'
        if not isinstance(name, str) or not name.isidentifier() or len(name) > MAX_NAME:
            raise err(key, f'joint name must be an identifier-like string of at most '
                      f'{MAX_NAME} characters')
        if not isinstance(j, dict):
            raise err(key, 'expected a mapping')
        _known(err, key, j, _JOINT_KEYS)
        nom = _section(err, key, j, 'nominal')
        plant = _section(err, key, j, 'plant')
        ctrl = _section(err, key, j, 'controller')
        struct = _section(err, key, j, 'structure')
        weights = _section(err, key, j, 'weights')
        out = {'name': name,
               'J_n': _num(err, f'{key}.nominal.J_n', nom.get('J_n')),
               'B_n': _num(err, f'{key}.nominal.B_n', nom.get('B_n'), allow_zero=True),
               'kp': _num(err, f'{key}.controller.kp', ctrl.get('kp')),
               'kd': _num(err, f'{key}.controller.kd', ctrl.get('kd')),
               'pd_velocity': _velocity(err, key, ctrl, 'pd_velocity', CHOSEN_PD_VELOCITY),
               'dob_velocity': _velocity(err, key, ctrl, 'dob_velocity', CHOSEN_DOB_VELOCITY)}
        pl = {}
        for pk in _PLANT_KEYS:
            if pk not in plant:
                raise err(f'{key}.plant.{pk}', 'missing')
            pl[pk] = _value_or_range(err, f'{key}.plant.{pk}', plant[pk],
                                     allow_zero=pk in ('B', 'B_M'))
        if 'payload' in plant:
            pay = plant['payload']
            if not isinstance(pay, dict) or set(pay) != {'mass', 'arm_sq'}:
                raise err(f'{key}.plant.payload', 'expected {mass: .., arm_sq: ..}')
            pl['payload'] = {k2: _value_or_range(err, f'{key}.plant.payload.{k2}', pay[k2],
                                                 allow_zero=True) for k2 in ('mass', 'arm_sq')}
        out['plant'] = pl
        nkq = {}
        for sk in ('n', 'k', 'q'):
            v = struct.get(sk)
            if isinstance(v, bool) or not isinstance(v, int):
                raise err(f'{key}.structure.{sk}', f'expected an integer, got {v!r}')
            nkq[sk] = v
        n, k, q = nkq['n'], nkq['k'], nkq['q']
        if not (1 <= n <= 6 and 1 <= k <= n and 0 <= q <= n - k):
            raise err(f'{key}.structure', f'need 1 <= n <= 6, 1 <= k <= n, 0 <= q <= n - k; '
                      f'got (n, k, q) = ({n}, {k}, {q})')
        out['structure'] = nkq
        w_out = {}
        for wk in ('W_U', 'W_Q'):
            v = weights.get(wk, 'derive')
            w_out[wk] = 'derive' if v == 'derive' else _tf(err, f'{key}.weights.{wk}', v)
        wc = weights.get('W_C', {'lambda': 1e-3})
        if not isinstance(wc, dict) or set(wc) != {'lambda'}:
            raise err(f'{key}.weights.W_C', 'expected {lambda: <small positive number>}')
        w_out['lambda'] = _num(err, f'{key}.weights.W_C.lambda', wc['lambda'])
        out['weights'] = w_out
        bc = j.get('binomial_cutoff', 'max')
        out['binomial_cutoff'] = 'max' if bc == 'max' else _num(
            err, f'{key}.binomial_cutoff', bc)
        if bc != 'max' and not g['lo'] <= out['binomial_cutoff'] <= g['hi']:
            raise err(f'{key}.binomial_cutoff', f'{bc!r} rad/s lies outside design.grid '
                      f'[{g["lo"]:g}, {g["hi"]:g}]')
        refs = j.get('reference_filters', {}) or {}
        if not isinstance(refs, dict):
            raise err(f'{key}.reference_filters', 'expected a mapping name -> {num, den}')
        if len(refs) > MAX_REFERENCE_FILTERS:
            raise err(f'{key}.reference_filters', f'{len(refs)} filters, at most '
                      f'{MAX_REFERENCE_FILTERS}')
        out['reference_filters'] = {rn: _tf(err, f'{key}.reference_filters.{rn}', rv)
                                    for rn, rv in refs.items()}
        joints.append(out)
    return {'path': str(path), 'grid': g, 'margin': margin, 'joints': joints,
            'source': str(raw.get('source', ''))}


def load_spec(path):
    """Load and validate a design spec YAML file; ``ValueError`` names the file and key."""
    try:
        raw = load_yaml(path)
    except InputFileError as exc:
        raise ValueError(str(exc)) from None
    return validate_spec(raw, path)
