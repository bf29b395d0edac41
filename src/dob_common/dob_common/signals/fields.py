"""The one validator of the signal modules: named fields checked as parameter rows.

A signal (a reference, a disturbance term, an excitation) is a few named scalars. Each module
declares them once with :func:`fields` and checks a candidate with :func:`check_fields`, which
applies :func:`dob_common.params.check_value` (type, finiteness, range, choices) to each, so a
signal field is refused in the same words as a node parameter.
"""

import dataclasses

from dob_common.params import check_value, DOUBLE, Spec, STRING

__all__ = ['fields', 'check_fields']


def fields(**rows):
    """Return ``{name: Spec}`` for the fields of a signal.

    Each keyword is ``name=default`` (any finite number), ``name=(default, lo)`` (a number
    ``>= lo``), ``name=(default, lo, 'open')`` (``> lo``) or ``name=(default, choices)`` (one of
    the strings ``choices``).

    >>> sorted(fields(amplitude=0.0, kind=('a', ('a', 'b'))))
    ['amplitude', 'kind']
    """
    out = {}
    for name, row in rows.items():
        if isinstance(row, tuple) and isinstance(row[1], tuple):
            out[name] = Spec(name, STRING, row[0], '', choices=row[1])
        elif isinstance(row, tuple):
            out[name] = Spec(name, DOUBLE, row[0], '', lo=row[1], lo_open=len(row) > 2)
        else:
            out[name] = Spec(name, DOUBLE, row, '')
    return out


def check_fields(prefix, rows, values, required=()):
    """Return the reasons why ``values`` do not fit ``rows`` (empty list: they fit).

    Parameters
    ----------
    prefix : str
        Prepended to each field name in a reason (``'reference '``, ``'joint 0 term 1.'``).
    rows : dict
        From :func:`fields`.
    values : dict
        ``{name: value}``; a name without a row is refused as unknown.
    required : iterable of str
        Names that must be present.

    >>> check_fields('reference ', fields(frequency=(0.0, 0.0)), {'frequency': -1.0})
    ['reference frequency must be a number >= 0, got -1.0']
    """
    reasons = [f'{prefix}{name} is missing' for name in required if name not in values]
    for name, value in values.items():
        spec = rows.get(name)
        if spec is None:
            reasons.append(f'{prefix}{name}: unknown key (known: {", ".join(sorted(rows))})')
            continue
        why = check_value(dataclasses.replace(spec, name=f'{prefix}{name}'), value)
        if why:
            reasons.append(why)
    return reasons
