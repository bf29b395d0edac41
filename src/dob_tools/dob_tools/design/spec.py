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
Every problem is reported as ``FILE: key: reason``, all of them in one line; the sections are
rule tables of :mod:`dob_common.checks`, as in the experiment file and the arm file.
"""

from dob_common.checks import Checker, integer, number, string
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


def _num(allow_zero=False, default=None):
    """Return the rule of a number > 0 (``allow_zero``: >= 0), ``missing`` without a default."""
    return number(0.0, lo_open=not allow_zero, default=default,
                  required=None if default is not None else 'missing')


def _listed(chk, where, seq, limit, item):
    """Check a non-empty list of at most ``limit`` items, each by the rule ``item``."""
    if not isinstance(seq, list) or not seq:
        chk.bad(where, 'expected a non-empty list of numbers')
        return None
    if len(seq) > limit:
        chk.bad(where, f'{len(seq)} values, at most {limit}')
        return None
    return [item(chk, where, x) for x in seq]


def _value_or_range(allow_zero=False):
    """Return the rule of a plant value: a number, ``[lo, hi]`` or ``{values: [...]}``."""
    one = _num(allow_zero)

    def rule(chk, where, v):
        if isinstance(v, dict):
            if set(v) != {'values'}:
                chk.bad(where, 'expected {values: [..]}')
                return None
            return {'values': _listed(chk, where, v['values'], MAX_VALUES, one)}
        if isinstance(v, list):
            if len(v) != 2:
                chk.bad(where, f'a range must be [lo, hi], got {v!r:.60}')
                return None
            lo, hi = (one(chk, where, x) for x in v)
            if lo is not None and hi is not None and lo > hi:
                chk.bad(where, f'range lo > hi: {v!r}')
            return [lo, hi]
        return one(chk, where, v)
    return rule


def _tf(chk, where, v):
    """Check a transfer function ``{num: [...], den: [...]}`` (finite coefficients)."""
    if not isinstance(v, dict) or set(v) != {'num', 'den'}:
        chk.bad(where, 'expected {num: [...], den: [...]}')
        return None
    out = {part: _listed(chk, f'{where}.{part}', v[part], MAX_COEFFS, number())
           for part in ('num', 'den')}
    if out['den'] and None not in out['den'] and not any(out['den']):
        chk.bad(f'{where}.den', 'denominator is zero')
    return out


def _weight(chk, where, v):
    return 'derive' if v is None or v == 'derive' else _tf(chk, where, v)


def _section(rules):
    """Return the rule of a required mapping checked by ``rules``."""
    def rule(chk, where, v):
        if v is None:
            chk.bad(where, 'missing')
            return {}
        return chk.fields(where, v, rules)
    return rule


def _payload(chk, where, v):
    if v is not None and (not isinstance(v, dict) or set(v) != {'mass', 'arm_sq'}):
        chk.bad(where, 'expected {mass: .., arm_sq: ..}')
        return None
    return v and {k: _value_or_range(True)(chk, f'{where}.{k}', v[k]) for k in ('mass', 'arm_sq')}


def _references(chk, where, v):
    v = chk.mapping(where, v or {})
    if len(v) > MAX_REFERENCE_FILTERS:
        chk.bad(where, f'{len(v)} filters, at most {MAX_REFERENCE_FILTERS}')
        return {}
    return {name: _tf(chk, f'{where}.{name}', tf) for name, tf in v.items()}


def _cutoff(chk, where, v):
    return 'max' if v is None or v == 'max' else _num()(chk, where, v)


_GRID = {'lo': _num(default=1e-2), 'hi': _num(default=1e3), 'points': integer(50, 3000)}
_DESIGN = {'grid': lambda chk, where, v: chk.fields(where, v or {}, _GRID),
           'margin': number(0.0, lo_open=True, default=0.02)}
_JOINT = {
    'nominal': _section({'J_n': _num(), 'B_n': _num(True)}),
    'plant': _section({'J': _value_or_range(), 'K_f': _value_or_range(),
                       'B': _value_or_range(True), 'B_M': _value_or_range(True),
                       'J_M': _value_or_range(), 'payload': _payload}),
    'controller': _section({'kp': _num(), 'kd': _num(),
                            'pd_velocity': string(VELOCITY_SOURCES, default=CHOSEN_PD_VELOCITY),
                            'dob_velocity': string(VELOCITY_SOURCES,
                                                   default=CHOSEN_DOB_VELOCITY)}),
    'structure': _section({k: integer(0, None) for k in ('n', 'k', 'q')}),
    'weights': _section({'W_U': _weight, 'W_Q': _weight,
                         'W_C': lambda chk, where, v: {'lambda': 1e-3} if v is None else
                         chk.fields(where, v, {'lambda': _num()})}),
    'binomial_cutoff': _cutoff, 'reference_filters': _references}


def _joint(chk, key, name, j, grid):
    """Return the normalised spec of joint ``name`` (problems into ``chk``)."""
    j = chk.fields(key, j, _JOINT)
    nom, ctrl, st, w = j['nominal'], j['controller'], j['structure'], j['weights']
    n, k, q = (st.get(x) for x in ('n', 'k', 'q'))
    if None not in (n, k, q) and not (1 <= n <= 6 and 1 <= k <= n and 0 <= q <= n - k):
        chk.bad(f'{key}.structure', f'need 1 <= n <= 6, 1 <= k <= n, 0 <= q <= n - k; got '
                                    f'(n, k, q) = ({n}, {k}, {q})')
    cut = j['binomial_cutoff']
    if cut not in ('max', None) and None not in (grid['lo'], grid['hi']) \
            and not grid['lo'] <= cut <= grid['hi']:
        chk.bad(f'{key}.binomial_cutoff', f'{cut!r} rad/s lies outside design.grid '
                                          f'[{grid["lo"]:g}, {grid["hi"]:g}]')
    return {'name': name, 'J_n': nom.get('J_n'), 'B_n': nom.get('B_n'), 'kp': ctrl.get('kp'),
            'kd': ctrl.get('kd'), 'pd_velocity': ctrl.get('pd_velocity'),
            'dob_velocity': ctrl.get('dob_velocity'),
            'plant': {pk: pv for pk, pv in j['plant'].items() if pv is not None},
            'structure': st,
            'weights': {'W_U': w.get('W_U'), 'W_Q': w.get('W_Q'),
                        'lambda': (w.get('W_C') or {}).get('lambda')},
            'binomial_cutoff': cut, 'reference_filters': j['reference_filters']}


def validate_spec(raw, path='<spec>'):
    """Return the normalised spec dict or raise ``ValueError`` naming ``path`` and every key.

    The rules are :mod:`dob_common.checks` tables; every problem is ``path: key: reason``,
    all of them in one line (``; ``-separated).
    """
    chk = Checker(str(path))
    if not isinstance(raw, dict):
        raise ValueError(f'{path}: <root>: expected a mapping')
    chk.unknown('', raw, ('source', 'design', 'joints'))
    design = chk.fields('design', raw.get('design'), _DESIGN)
    g = design.get('grid') or {}
    if None not in (g.get('lo'), g.get('hi'), g.get('points')):
        if g['lo'] >= g['hi']:
            chk.bad('design.grid', 'need lo < hi')
        if g['points'] > MAX_GRID_POINTS:
            chk.bad('design.grid.points', f'{g["points"]} points, at most {MAX_GRID_POINTS}')
    if design.get('margin') is not None and design['margin'] >= 0.5:
        chk.bad('design.margin', 'must be < 0.5')
    if len(str(raw.get('source', ''))) > MAX_SOURCE:
        chk.bad('source', f'longer than {MAX_SOURCE} characters')
    joints_raw = raw.get('joints')
    if not isinstance(joints_raw, dict) or not joints_raw:
        chk.bad('joints', 'expected a non-empty mapping of joint name -> joint spec')
        joints_raw = {}
    elif len(joints_raw) > MAX_JOINTS:
        chk.bad('joints', f'{len(joints_raw)} joints, at most {MAX_JOINTS}')
        joints_raw = {}
    joints = []
    for name, j in joints_raw.items():
        key = f'joints.{str(name)[:MAX_NAME]}'
        if not isinstance(name, str) or not name.isidentifier() or len(name) > MAX_NAME:
            chk.bad(key, f'joint name must be an identifier-like string of at most {MAX_NAME} '
                         'characters')
        joints.append(_joint(chk, key, name, j, g))
    if chk.problems:
        raise ValueError('; '.join(chk.problems))
    return {'path': str(path), 'grid': g, 'margin': design['margin'], 'joints': joints,
            'source': str(raw.get('source', ''))}


def load_spec(path):
    """Load and validate a design spec YAML file; ``ValueError`` names the file and key."""
    try:
        raw = load_yaml(path)
    except InputFileError as exc:
        raise ValueError(str(exc)) from None
    return validate_spec(raw, path)
