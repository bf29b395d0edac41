# dob_tools/analysis/certificates.py - the `certify --json` records of the deployed filters
"""The model certificates of the deployed filters, for the report (``--certificate``).

A certificate is the JSON that ``certify ... --json OUT.json`` writes (:func:`read_certificate`
checks the keys the report reads); :func:`certificates_markdown` turns a list of them into
the report's section: per file the verdict and the per-condition table (unstable closed-loop
poles, the growth time constant of the fastest unstable mode, disk margin ``alpha`` and its
frequency, verdict).
"""

import json
import math

from dob_common.files import InputFileError, read_regular

__all__ = ['read_certificate', 'certificates_markdown']

MAX_BYTES = 4 * 1024 * 1024
_ROW_KEYS = ('payload', 'unstable_poles', 'alpha', 'verdict')


def read_certificate(path):
    """Return the certificate record of ``path`` (``certify --json``) with ``file`` added.

    Raises
    ------
    ValueError
        Unreadable file, not JSON, or a key the report reads missing (one line naming it).

    """
    try:
        doc = json.loads(read_regular(path, MAX_BYTES))
    except InputFileError as err:
        raise ValueError(str(err)) from None
    except json.JSONDecodeError as err:
        raise ValueError(f'{path}: not JSON (line {err.lineno})') from None
    if not isinstance(doc, dict) or not isinstance(doc.get('certified'), bool):
        raise ValueError(f'{path}: certified: missing (not a certify --json record)')
    rows = doc.get('conditions')
    if not isinstance(rows, list) or not rows or not all(isinstance(r, dict) for r in rows):
        raise ValueError(f'{path}: conditions: missing or empty')
    for i, r in enumerate(rows):
        missing = [k for k in _ROW_KEYS if k not in r]
        if missing:
            raise ValueError(f'{path}: conditions[{i}].{missing[0]}: missing')
    return dict(doc, file=str(path))


def _num(v, spec):
    return '-' if v is None else format(v, spec)


def _growth(row, dt):
    """Return the e-folding time [s] of the fastest unstable mode of a row, or None."""
    z = row.get('max_abs_eigenvalue')
    if not row['unstable_poles'] or z is None or z <= 1.0 or not dt:
        return None
    return dt / math.log(z)


def certificates_markdown(records):
    """Return the report section (a list of Markdown lines) of certificate ``records``."""
    lines = ['## Model certificate of the deployed filters', '',
             '`certify --model` of each deployed parameter file: eq. (19) linearised at each '
             'condition of the workspace (gravity stiffness, coupling, sample delay, Tustin '
             'observer); a condition passes with 0 unstable closed-loop poles and the '
             'multiloop input disk margin alpha >= the minimum. A filter that fails is still '
             'run here (a reproduction of the paper); its verdict is stated, not hidden.', '']
    for rec in records:
        rows = rec['conditions']
        n_fail = sum(r['verdict'] != 'pass' for r in rows)
        verdict = ('CERTIFIED' if rec['certified'] else
                   f'NOT CERTIFIED ({n_fail} of {len(rows)} conditions fail)')
        qs = sorted((k for k in rows[0] if k[:1] == 'q' and k[1:].isdigit()),
                    key=lambda k: int(k[1:]))
        lines += [f'### `{rec.get("params", rec["file"])}`, {rec.get("candidate", "-")}: '
                  f'{verdict}', '',
                  f'Workspace `{rec.get("workspace", "-")}`, alpha >= '
                  f'{_num(rec.get("min_alpha"), "g")}; record `{rec["file"]}`.', '',
                  '| payload [kg] | ' + ' | '.join(f'{k} [rad]' for k in qs)
                  + ' | unstable poles | growth time [s] | alpha | at w [rad/s] | verdict |',
                  '|---|' + '---|' * len(qs) + '---|---|---|---|---|']
        for r in rows:
            lines.append(f'| {r["payload"]:g} | '
                         + ' | '.join(_num(r.get(k), '.4g') for k in qs)
                         + f' | {r["unstable_poles"]} | {_num(_growth(r, rec.get("dt")), ".3g")}'
                         f' | {_num(r["alpha"], ".3f")} | {_num(r.get("alpha_frequency"), ".3f")}'
                         f' | {r["verdict"]} |')
        lines.append('')
    return lines
