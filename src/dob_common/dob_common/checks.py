# dob_common/checks.py - one declarative key/type/range checker for parsed documents
"""Check a parsed YAML/JSON document against rules, collecting one line per bad key.

A document's layout is data: a mapping ``{key: rule}`` per section, where a rule is
``rule(checker, where, value) -> checked value`` (``None`` when absent or bad). :func:`number`,
:func:`integer` and :func:`string` build the common rules; a document's own rules (a joint
name, a list of sections) are functions of the same form. :meth:`Checker.fields` refuses
unknown keys and applies the rules of one section; every problem is one line
``SOURCE: where: reason`` in :attr:`Checker.problems`, so a file gets every bad key reported
at once.

>>> chk = Checker('f.yaml')
>>> chk.fields('run', {'duration': 0.0, 'colour': 'red'},
...            {'duration': number(0.0, lo_open=True), 'rate': number(default=1.0)})
{'duration': 0.0, 'rate': 1.0}
>>> for line in chk.problems:
...     print(line)
f.yaml: run.colour: unknown key (allowed: duration, rate)
f.yaml: run.duration: must be > 0, got 0
"""

import math

__all__ = ['Checker', 'finite', 'integer', 'number', 'string']


def finite(x):
    """Return True for a finite int or float that is not a bool."""
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


class Checker:
    """Collects the problems of one document as ``SOURCE: where: reason`` lines."""

    def __init__(self, source=None):
        self.source = source
        self.problems = []

    def bad(self, where, reason):
        """Add the line ``SOURCE: where: reason`` (``where: reason`` without a source)."""
        self.problems.append(f'{self.source}: {where}: {reason}' if self.source else
                             f'{where}: {reason}')

    def unknown(self, where, mapping, allowed):
        for key in mapping:
            if key not in allowed:
                self.bad(f'{where}.{key}' if where else str(key),
                         f'unknown key (allowed: {", ".join(allowed)})')

    def at_most(self, where, items, most, what):
        """Refuse ``items`` longer than ``most`` (``N what, at most M``); return if they fit."""
        if len(items) > most:
            self.bad(where, f'{len(items)} {what}, at most {most}')
            return False
        return True

    def mapping(self, where, value):
        if value is None:
            return {}
        if not isinstance(value, dict):
            self.bad(where, f'must be a mapping, got {type(value).__name__}')
            return {}
        return value

    def fields(self, where, value, rules, given_only=False):
        """Check the mapping ``value`` against ``rules`` (key -> rule); the checked values.

        Unknown keys are refused; ``given_only``: only the keys present are returned.
        """
        value = self.mapping(where, value)
        self.unknown(where, value, tuple(rules))
        return {key: rule(self, f'{where}.{key}' if where else key, value.get(key))
                for key, rule in rules.items() if not given_only or key in value}


def number(lo=None, lo_open=False, hi=None, default=None, required=None):
    """Return the rule of a finite number in ``[lo, hi]`` (``lo_open``: ``> lo``).

    ``required``: the message when the key is absent (``None``: optional, ``default``).
    """
    def rule(chk, where, value):
        if value is None:
            if required:
                chk.bad(where, required)
            return default
        if not finite(value):
            chk.bad(where, f'must be a finite number, got {value!r}')
            return default
        value = float(value)
        if lo is not None and (value < lo or (lo_open and value == lo)):
            chk.bad(where, f'must be {">" if lo_open else ">="} {lo:g}, got {value:g}')
        if hi is not None and value > hi:
            chk.bad(where, f'must be <= {hi:g}, got {value:g}')
        return value
    return rule


def integer(lo, default):
    """Return the rule of an integer ``>= lo`` (``default`` when absent)."""
    def rule(chk, where, value):
        value = default if value is None else value
        if isinstance(value, bool) or not isinstance(value, int) or value < lo:
            chk.bad(where, f'must be an integer >= {lo}, got {value!r}')
            return None
        return value
    return rule


def string(choices=None, pattern=None, required=False, default=None):
    """Return the rule of a non-empty string, one of ``choices`` or matching ``pattern``."""
    def rule(chk, where, value):
        value = default if value is None else value
        if value is None:
            if required:
                chk.bad(where, 'required')
            return None
        if not isinstance(value, str) or not value:
            chk.bad(where, f'must be a non-empty string, got {value!r}')
            return None
        if choices and value not in choices:
            chk.bad(where, f'must be one of {", ".join(choices)}, got {value!r}')
        if pattern is not None and not pattern.match(value):
            chk.bad(where, f'{value!r} is not a valid name')
        return value
    return rule
