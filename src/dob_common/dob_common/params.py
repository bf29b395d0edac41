# dob_common/params.py - declarative parameter tables for every node of the workspace
"""Parameter tables as data: one row per parameter feeds declaration, validation and docs.

A node's table is a tuple of :class:`Spec` rows (name, type, default, range, read-only,
description, further rule). The same rows give

- the declarations: :func:`declare` builds each ``ParameterDescriptor`` (description,
  read-only, ``floating_point_range`` / ``integer_range`` of a scalar with both bounds, the
  other constraints in words) and turns a refused start-up value into one ``ValueError``;
- the validation: :func:`check_value` (type, finiteness, range, choices of one value) and
  :func:`check_rows` (every row of a merged ``{name: value}`` dict), pure functions that a
  node calls at start-up and for every runtime request alike;
- the documentation: :func:`markdown` renders the README table, :func:`readme_table` reads it
  back (a package test compares the two) and :func:`replace_readme_table` rewrites it
  (``scripts/update_param_tables.py``).

Rows with placeholders (``{joint}.kp``) expand with :func:`expand`. Node-specific rules that
involve several rows (a filter's poles, a payload limit) stay in the node's own package. Only
the standard library is imported at module import time (rclpy inside :func:`descriptor` and
:func:`declare`), so tables and validators can be used offline.
"""

import dataclasses
import math
import numbers
import re

__all__ = [
    'BOOL', 'INTEGER', 'DOUBLE', 'STRING', 'INTEGER_ARRAY', 'DOUBLE_ARRAY', 'STRING_ARRAY',
    'TYPES', 'Spec', 'expand', 'defaults', 'is_number', 'is_integer', 'is_bool', 'check_value',
    'check_rows', 'markdown', 'readme_table', 'replace_readme_table', 'descriptor', 'declare',
    'read', 'plain', 'FIXED_TEXT',
]

BOOL = 'bool'
INTEGER = 'integer'
DOUBLE = 'double'
STRING = 'string'
INTEGER_ARRAY = 'integer_array'
DOUBLE_ARRAY = 'double_array'
STRING_ARRAY = 'string_array'
TYPES = (BOOL, INTEGER, DOUBLE, STRING, INTEGER_ARRAY, DOUBLE_ARRAY, STRING_ARRAY)


@dataclasses.dataclass(frozen=True)
class Spec:
    """One parameter row.

    Parameters
    ----------
    name : str
        Full name; ``{key}`` placeholders expand with :func:`expand`.
    type : str
        One of :data:`TYPES`.
    default : object or None
        Declared default. ``None``: no default, the value must be given (params file or
        ``-p``). An empty list: declared by type (rclpy cannot type ``[]``), read as ``[]``.
    description : str
        Text for people (``ParameterDescriptor.description``), with units.
    read_only : bool
        Fixed after start-up (rclpy refuses runtime changes).
    lo, hi : float or int or None
        Inclusive bounds of a number (arrays: of every element); ``None``: unbounded on that
        side. A scalar with both bounds gets the descriptor's ``floating_point_range`` /
        ``integer_range``.
    lo_open : bool
        ``lo`` itself is excluded (``> lo``).
    choices : tuple of str
        Allowed values of a string (arrays: of every element).
    rule : str
        Further rule in words (checked by the node's own validator).

    """

    name: str
    type: str  # noqa: A003 (the table's column name, as in generate_parameter_library)
    default: object
    description: str
    read_only: bool = False
    lo: float = None
    hi: float = None
    lo_open: bool = False
    choices: tuple = ()
    rule: str = ''

    def __post_init__(self):
        """Refuse a row that cannot be declared (unknown type, range on a string)."""
        if self.type not in TYPES:
            raise ValueError(f'{self.name}: unknown parameter type {self.type!r}')
        base = self.type.replace('_array', '')
        if (self.lo is not None or self.hi is not None) and base not in (INTEGER, DOUBLE):
            raise ValueError(f'{self.name}: a range needs a number type, not {self.type}')
        if self.choices and base != STRING:
            raise ValueError(f'{self.name}: choices need a string type, not {self.type}')

    @property
    def is_array(self):
        """Return True for the array types."""
        return self.type.endswith('_array')


def expand(specs, placeholders):
    """Return the rows with ``{key}`` placeholders expanded, in table order.

    Parameters
    ----------
    specs : sequence of Spec
        The table.
    placeholders : dict
        ``{key: [values]}``; the keys expand in this order (the first outermost).

    Returns
    -------
    list of Spec

    Examples
    --------
    >>> rows = expand([Spec('{j}.kp', DOUBLE, 0.0, 'gain')], {'j': ['a', 'b']})
    >>> [r.name for r in rows]
    ['a.kp', 'b.kp']
    """
    out = []
    for spec in specs:
        names = [spec.name]
        for key, values in placeholders.items():
            mark = '{' + key + '}'
            if mark in spec.name:
                names = [n.replace(mark, v) for n in names for v in values]
        out.extend(dataclasses.replace(spec, name=n) for n in names)
    return out


def defaults(specs):
    """Return ``{name: default}`` of the rows that have one (lists copied)."""
    return {s.name: (list(s.default) if isinstance(s.default, (list, tuple)) else s.default)
            for s in specs if s.default is not None}


# ---- validation ------------------------------------------------------------------------------

def is_bool(v):
    """Return True for a bool (also numpy's)."""
    return v is True or v is False or getattr(getattr(v, 'dtype', None), 'kind', '') == 'b'


def is_number(v):
    """Return True for a real, non-bool number (also numpy's)."""
    t = type(v)
    if t is float or t is int:
        return True
    return isinstance(v, numbers.Real) and not is_bool(v)


def is_integer(v):
    """Return True for an integer that is not a bool (also numpy's)."""
    return type(v) is int or (isinstance(v, numbers.Integral) and not is_bool(v))


def _fmt(v):
    return f'{v:g}' if isinstance(v, float) else str(v)


def _words(choices):
    return choices[0] if len(choices) == 1 else \
        ', '.join(choices[:-1]) + ' or ' + choices[-1]


def _bound_reason(spec, where, v):
    lo, hi = spec.lo, spec.hi
    if lo is not None and hi is not None:
        return f'{where} = {v!r} outside {"(" if spec.lo_open else "["}{_fmt(lo)}, {_fmt(hi)}]'
    kind = 'an integer' if spec.type.startswith(INTEGER) else 'a number'
    if lo is not None:
        return f'{where} must be {kind} {">" if spec.lo_open else ">="} {_fmt(lo)}, got {v!r}'
    return f'{where} must be {kind} <= {_fmt(hi)}, got {v!r}'


def _item_reason(spec, base, where, v):
    """Return why one value (a scalar, or one element of an array) does not fit ``spec``."""
    if base == DOUBLE:
        if not (type(v) is float or is_number(v)):
            return f'{where} must be a number, got {v!r}'
        if not math.isfinite(v):
            return f'{where} must be finite, got {v!r}'
    elif base == INTEGER:
        if not is_integer(v):
            return f'{where} must be an integer, got {v!r}'
    elif base == STRING:
        if not isinstance(v, str):
            return f'{where} must be a string, got {v!r}'
        if spec.choices and v not in spec.choices:
            return (f'{where} must be {_words(spec.choices)}, got {v!r} '
                    f'(one of {"|".join(spec.choices)})')
        return None
    elif not is_bool(v):
        return f'{where} must be a bool, got {v!r}'
    lo, hi = spec.lo, spec.hi
    if lo is None and hi is None:
        return None
    if ((lo is None or (v > lo if spec.lo_open else v >= lo)) and (hi is None or v <= hi)):
        return None
    return _bound_reason(spec, where, v)


_BASE = {t: t.replace('_array', '') for t in TYPES}


def check_value(spec, value):
    """Return why ``value`` does not fit the row ``spec`` (type, finiteness, range, choices).

    Parameters
    ----------
    spec : Spec
        The row.
    value : object
        Candidate value (Python types as rclpy gives them: bool, int, float, str, lists).

    Returns
    -------
    str or None
        The reason (naming the parameter, and the element of an array), ``None`` if it fits.

    Examples
    --------
    >>> check_value(Spec('rate', DOUBLE, 1.0, 'rate [Hz]', lo=1.0, hi=10.0), 20.0)
    'rate = 20.0 outside [1, 10]'
    >>> check_value(Spec('depth', INTEGER, 10, 'queue', lo=1), 0)
    'depth must be an integer >= 1, got 0'
    """
    base = _BASE[spec.type]
    if base == spec.type:
        return _item_reason(spec, base, spec.name, value)
    name = spec.name
    if isinstance(value, (str, bytes)) or not hasattr(value, '__len__'):
        return f'{name} must be a list, got {value!r}'
    for i, v in enumerate(value):
        why = _item_reason(spec, base, f'{name}[{i}]', v)
        if why:
            return why
    return None


def check_rows(specs, values, checks=None):
    """Return the reasons of every row: missing required values and values that do not fit.

    Parameters
    ----------
    specs : iterable of Spec
        The (expanded) rows.
    values : dict
        ``{name: value}``; a row missing or ``None`` is refused only when it has no default.
    checks : dict, optional
        ``{type: check(spec, value) -> str or None}``: a node's own rule for the rows of a
        type (e.g. the controller's filter coefficients); other rows :func:`check_value`.

    Returns
    -------
    list of str

    """
    checks = checks or {}
    reasons = []
    for spec in specs:
        value = values.get(spec.name)
        if value is None:
            if spec.default is None:
                reasons.append(f'{spec.name} is missing')
            continue
        why = checks.get(spec.type, check_value)(spec, value)
        if why:
            reasons.append(why)
    return reasons


# ---- documentation ---------------------------------------------------------------------------

def _default_text(spec):
    if spec.default is None:
        return '-'
    v = spec.default
    text = repr(v) if isinstance(v, str) else str(list(v) if isinstance(v, tuple) else v)
    return '`' + text.replace('False', 'false').replace('True', 'true') + '`'


def _range_text(spec):
    parts = []
    if spec.lo is not None and spec.hi is not None:
        parts.append(f'{"(" if spec.lo_open else "["}{_fmt(spec.lo)}, {_fmt(spec.hi)}]')
    elif spec.lo is not None:
        parts.append(f'{">" if spec.lo_open else ">="} {_fmt(spec.lo)}')
    elif spec.hi is not None:
        parts.append(f'<= {_fmt(spec.hi)}')
    if spec.choices:
        parts.append(' \\| '.join(spec.choices))
    if spec.rule:
        parts.append(spec.rule)
    return '; '.join(parts)


def markdown(specs):
    """Return the rows as a Markdown table (the package README's parameter table).

    Columns: name, type, default (``-``: must be given), runtime (``yes``: may change while
    the node runs; otherwise read-only), range and rules, description.
    """
    lines = ['| name | type | default | runtime | range | description |',
             '|---|---|---|---|---|---|']
    for s in specs:
        lines.append(f'| `{s.name}` | {s.type} | {_default_text(s)} | '
                     f'{"" if s.read_only else "yes"} | {_range_text(s)} | {s.description} |')
    return '\n'.join(lines)


def _markers(key):
    return (f'<!-- parameter table {key}: generated by scripts/update_param_tables.py -->',
            f'<!-- end of parameter table {key} -->')


def readme_table(text, key):
    """Return the table between the markers of ``key`` in a README text (None if absent)."""
    begin, end = _markers(key)
    match = re.search(re.escape(begin) + r'\n(.*?)\n' + re.escape(end), text, re.S)
    return match.group(1) if match else None


def replace_readme_table(text, key, table):
    """Return ``text`` with the table of ``key`` replaced by ``table``.

    Raises
    ------
    ValueError
        When the README has no markers for ``key``.
    """
    if readme_table(text, key) is None:
        raise ValueError(f'no parameter table markers for {key!r}: add the lines '
                         + ' and '.join(_markers(key)))
    begin, end = _markers(key)
    return re.sub(re.escape(begin) + r'\n.*?\n' + re.escape(end),
                  lambda _: f'{begin}\n{table}\n{end}', text, count=1, flags=re.S)


# ---- declaration (rclpy imported here only) --------------------------------------------------

def _parameter_type(spec):
    from rclpy.parameter import Parameter
    return getattr(Parameter.Type, spec.type.upper())


#: ``additional_constraints`` of a row that is fixed after start-up by the node's callbacks
#: instead of rclpy's read-only flag (:func:`descriptor` with ``fixed_by_node=True``).
FIXED_TEXT = ('fixed after start-up: setting the value it has succeeds (a dump loads back), '
              'any other value is refused by name')


def descriptor(spec, hi=None, fixed_by_node=False):
    """Return the ``ParameterDescriptor`` of a row.

    Parameters
    ----------
    spec : Spec
        The row.
    hi : float, optional
        Upper bound that replaces ``spec.hi`` (one that another parameter sets, e.g. a limit).
    fixed_by_node : bool
        A read-only row is declared writable and marked :data:`FIXED_TEXT`: the node's own
        callbacks accept its current value and refuse any other (rclpy would refuse even the
        current value, so a dump of the node could not be loaded back without failures).

    """
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
    d = ParameterDescriptor(description=spec.description,
                            read_only=spec.read_only and not fixed_by_node)
    top = spec.hi if hi is None else hi
    scalar_range = (not spec.is_array and spec.lo is not None and top is not None
                    and not spec.lo_open)
    if scalar_range and spec.type == DOUBLE:
        d.floating_point_range = [FloatingPointRange(
            from_value=float(spec.lo), to_value=float(top), step=0.0)]
    elif scalar_range and spec.type == INTEGER:
        d.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(top), step=0)]
    extra = [FIXED_TEXT] if spec.read_only and fixed_by_node else []
    if not scalar_range and (spec.lo is not None or spec.hi is not None):
        text = _range_text(dataclasses.replace(spec, choices=(), rule=''))
        extra.append(('every element ' if spec.is_array else '') + (
            f'in {text}' if text.startswith(('[', '(')) else text))
    if spec.choices:
        extra.append('one of ' + '|'.join(spec.choices))
    if spec.rule:
        extra.append(spec.rule)
    if extra:
        d.additional_constraints = '; '.join(extra)
    return d


def declare(node, spec, hi=None, fixed_by_node=False):
    """Declare one row on ``node``; a refused start-up value becomes one clear ``ValueError``.

    ``fixed_by_node``: see :func:`descriptor`.

    A row without a default, or with an empty-list default, is declared by type (its value
    stays unset unless given). The error names the parameter, the given value and the reason
    (wrong type, outside the descriptor's range), in one line.
    """
    from rclpy.exceptions import (InvalidParameterTypeException,
                                  InvalidParameterValueException, ParameterException)
    from rclpy.parameter import Parameter
    value = spec.default
    if value is None or (isinstance(value, (list, tuple)) and not value):
        value = _parameter_type(spec)
    elif isinstance(value, tuple):
        value = list(value)
    given = node._parameter_overrides.get(spec.name)
    try:
        node.declare_parameter(spec.name, value, descriptor(spec, hi, fixed_by_node))
    except InvalidParameterTypeException:
        got = f'{given.type_.name.lower()} {given.value!r}' if given is not None else '?'
        want = (value if isinstance(value, Parameter.Type)
                else Parameter.Type.from_parameter_value(value)).name.lower()
        article = 'an' if want[0] in 'aeiou' else 'a'
        raise ValueError(f'parameter {spec.name}: expected {article} {want}, got {got}'
                         + (' (write it with a decimal point)' if want == 'double' and
                            got.startswith('integer') else '')) from None
    except InvalidParameterValueException as err:
        reason = ' '.join(str(err).split()).split('Reason: ', 1)[-1]
        if reason.endswith(': ' + spec.name):          # rclpy appends the name
            reason = reason[:-len(spec.name) - 2]
        raise ValueError(f'parameter {spec.name} = '
                         f'{given.value if given is not None else "?"!r}: {reason}') from None
    except (ParameterException, TypeError) as err:
        raise ValueError(f'parameter {spec.name}: {err}') from None


def plain(value):
    """Return a parameter value as plain Python (lists for arrays)."""
    if value is None or isinstance(value, (str, bytes, bool, int, float)):
        return value
    return list(value)


def read(node, spec):
    """Return the value of a declared row as plain Python; unset: its default (or None)."""
    from rclpy.exceptions import ParameterUninitializedException
    try:
        return plain(node.get_parameter(spec.name).value)
    except ParameterUninitializedException:
        return list(spec.default) if isinstance(spec.default, (list, tuple)) else spec.default
