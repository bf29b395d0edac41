# dob_tools/experiments/sweep.py - one entry of an experiment file -> a grid of runs
"""The sweep form of a run entry: one entry, the product of its axes, one run per point.

::

    runs:
      - sweep: {payload: [0.0, 10.0, 20.0], q2: [0.0, 1.5708], excite: [joint1, joint2]}
        name: id_p${payload_index}_q${q2_index}_${excite}
        description: payload ${payload:g} kg, q2 = ${q2:.3f} rad
        reference: {joint2: {type: hold, offset: '${q2}'}}
        excitation: {'${excite}.excitation.type': multisine}
        simulator: {payload: '${payload}', sensing.seed: '${10 * payload_index + q2_index}'}

The axes are expanded in file order, the first outermost (here 3 x 2 x 2 = 12 runs). In every
key and string of the entry (not the ``defaults``), ``${x}`` is replaced by the value of axis
``x`` at the run's point, ``${x_index}`` by its position on the axis (0-based),
``${x:spec}`` by the value formatted with Python's format ``spec``, and ``${expr}`` by an
integer expression of those (``+``, ``-``, ``*``, ``//``, parentheses, integer literals). A
string that is one ``${...}`` alone takes the value's type (a number stays a number); other
``${name}``, such as the file's ``variables``, are left for the path resolution. The ``name``
must make every run's name different; each generated name obeys the rules of any run name.

Bounds (checked before anything is expanded): at most :data:`MAX_AXES` axes, each a non-empty
list of scalars (numbers, strings, booleans); the grid of all entries at most
:data:`dob_tools.experiments.schema.MAX_RUNS` runs in all; an expression at most
:data:`MAX_EXPRESSION` characters.
"""

import ast
import itertools
import math
import re

__all__ = ['MAX_AXES', 'MAX_EXPRESSION', 'SweepError', 'expand', 'grid_size']

MAX_AXES = 8
MAX_EXPRESSION = 200
_AXIS = re.compile(r'^[A-Za-z][A-Za-z0-9_]*$')
_FIELD = re.compile(r'\$\{([^{}]*)\}')
_OPS = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b,
        ast.Mult: lambda a, b: a * b, ast.FloorDiv: lambda a, b: a // b}


class SweepError(ValueError):
    """A sweep is malformed; the message is the reason (the caller adds the place)."""


def axes_of(sweep):
    """Return ``[(axis, values)]`` of a ``sweep`` mapping, checked (:class:`SweepError`)."""
    if not isinstance(sweep, dict) or not sweep:
        raise SweepError('must be a mapping of axis names to lists of values')
    if len(sweep) > MAX_AXES:
        raise SweepError(f'{len(sweep)} axes, at most {MAX_AXES}')
    out = []
    for name, values in sweep.items():
        if not isinstance(name, str) or not _AXIS.match(name) or name.endswith('_index'):
            raise SweepError(f'{name!r}: an axis name is a plain name not ending in _index')
        if not isinstance(values, list) or not values or not all(
                isinstance(v, (str, bool, int)) or (isinstance(v, float) and math.isfinite(v))
                for v in values):
            raise SweepError(f'{name}: must be a non-empty list of finite numbers, strings or '
                             'booleans')
        out.append((name, values))
    return out


def grid_size(sweep):
    """Return the number of runs of ``sweep`` (its axes checked, nothing expanded)."""
    return math.prod(len(v) for _, v in axes_of(sweep))


def _evaluate(expr, names):
    """Value of ``expr``: a name of ``names`` or an integer expression of them."""
    if expr in names:
        return names[expr]
    if len(expr) > MAX_EXPRESSION:
        raise SweepError(f'${{{expr[:40]}...}}: an expression of at most {MAX_EXPRESSION} '
                         'characters')
    try:
        tree = ast.parse(expr.strip(), mode='eval')
    except SyntaxError:
        raise SweepError(f'${{{expr}}}: not an axis, an index or an integer expression') \
            from None

    def value(node):
        if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
            a, b = value(node.left), value(node.right)
            if isinstance(node.op, ast.FloorDiv) and b == 0:
                raise SweepError(f'${{{expr}}}: division by zero')
            return _OPS[type(node.op)](a, b)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            return -value(node.operand)
        if isinstance(node, ast.Constant) and type(node.value) is int:
            return node.value
        if isinstance(node, ast.Name) and type(names.get(node.id)) is int:
            return names[node.id]
        raise SweepError(f'${{{expr}}}: only integer axes, indices and literals with + - * '
                         '// and parentheses')
    return value(tree.body)


def _substitute(obj, names):
    """``obj`` with every ``${...}`` of ``names`` replaced (keys, values, lists, nested)."""
    if isinstance(obj, dict):
        return {_substitute(k, names): _substitute(v, names) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_substitute(v, names) for v in obj]
    if not isinstance(obj, str) or '${' not in obj:
        return obj

    def field(m):
        expr, _, spec = m.group(1).partition(':')
        expr = expr.strip()
        if _AXIS.match(expr) and expr not in names:
            return None                 # not a sweep name: a file variable, resolved later
        return _evaluate(expr, names), spec

    whole = _FIELD.fullmatch(obj)
    if whole:
        got = field(whole)
        if got is None:
            return obj
        return format(got[0], got[1]) if got[1] else got[0]

    def text(m):
        got = field(m)
        return m.group(0) if got is None else format(got[0], got[1])
    return _FIELD.sub(text, obj)


def expand(entry):
    """Return the runs of a sweep ``entry`` (the entry without ``sweep``, one per point).

    Raises
    ------
    SweepError
        A malformed sweep or a ``${...}`` that is neither an axis nor an expression of them.
    """
    axes = axes_of(entry['sweep'])
    body = {k: v for k, v in entry.items() if k != 'sweep'}
    out = []
    for point in itertools.product(*(list(enumerate(v)) for _, v in axes)):
        names = {}
        for (axis, _), (k, v) in zip(axes, point):
            names[axis], names[f'{axis}_index'] = v, k
        try:
            out.append(_substitute(body, names))
        except (ValueError, TypeError) as err:
            raise SweepError(str(err)) from None
    return out
