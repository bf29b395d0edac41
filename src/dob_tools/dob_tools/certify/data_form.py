# dob_tools/certify/data_form.py - the certificate on measured frequency responses
r"""Certificate of a candidate on the measured open-loop matrices of identified conditions.

Reads an ``identify_joints`` output folder: ``identification.json`` (the controller of the
runs ``K_id``, the period, the joints, the payloads) and ``frfs.npz`` (per condition ``c``:
``c<c>_mimo_w``, ``c<c>_mimo_motor_velocity``, ``c<c>_mimo_link_angle`` - the open-loop
matrices ``P`` of :func:`dob_tools.identify.frf.estimate_mimo_frf`, sensing delay and hold
included - and ``c<c>_posture``). On every measured line, with the joint controllers
``K(z)`` of :func:`dob_tools.identify.truth.joint_controller_response` (PD on the link angle
and the motor velocity, observer fed the previous torque):

- the relative Nyquist form: the loop of the runs was stable, so the new loop has
  :math:`U = -\Delta\arg D/\pi + U_{K,new} - U_{K,id}` unstable poles (``D`` conjugate
  symmetric; :math:`U_K`: poles of a controller outside the unit circle; both controllers must
  have as many poles on it - the observers' ``q + 1`` poles at ``z = 1``), with
  :math:`D = \det(I - (K_{new} - K_{id})\,G)`, :math:`G = P (I - K_{id} P)^{-1}` the measured
  closed loop of the runs (the phase is unwrapped from line to line and taken as constant
  outside the measured band). The lines decide the count only where the phase steps less
  than :data:`MAX_PHASE_STEP` from line to line and the turns are within
  :data:`TURN_TOLERANCE` of a whole number; else it is unknown (``None``), never rounded;
- the multiloop input disk margin on the lines, :math:`1/\max_\omega \mu(S_i - I/2)`,
  :math:`S_i = (I - K_{new} P)^{-1}`.

Between the lines, the fitted models of the folder (``fits``) with an allowance for their
misfit on the lines (:mod:`.between`) decide the count exactly and bound ``alpha`` on the set.
A condition passes when that bound decides 0 unstable poles and ``alpha >= min_alpha``;
without fits, or where the bound cannot decide, it is at best ``'lines-only'`` (never
certified); it fails when a line or the decided bound shows ``U > 0`` or
``alpha < min_alpha``.
"""

import dataclasses
import json
from pathlib import Path

from dob_common.qfilter import discretise
import numpy as np

from dob_tools.certify.between import bound_condition
from dob_tools.certify.disk import disk_margin
from dob_tools.certify.inputs import CertifyInputError
from dob_tools.identify.truth import joint_controller_response

__all__ = ['MAX_PHASE_STEP', 'TURN_TOLERANCE', 'load_identification', 'controller_response',
           'controller_pole_counts', 'winding', 'certify_condition_data', 'certify_data']

#: Largest phase step of the relative determinant between two lines [rad] that still counts
#: its winding (beyond it a wrap can hide between the lines).
MAX_PHASE_STEP = np.pi / 3
#: Largest distance of the turn count from a whole number that still counts it.
TURN_TOLERANCE = 0.1


def load_identification(folder):
    """Return ``(record, conditions)`` of an ``identify_joints`` folder.

    ``conditions``: per condition ``{'w', 'P', 'payload', 'q'}``, ``P`` of shape
    ``(len(w), 2 n, n)`` with the rows ``(q_1, omega_1, q_2, omega_2, ...)``.

    Raises
    ------
    CertifyInputError
        Missing or unreadable files, matrices missing (an older ``identify_joints``).

    """
    folder = Path(folder)
    rec_path, frf_path = folder / 'identification.json', folder / 'frfs.npz'
    try:
        record = json.loads(rec_path.read_text(encoding='utf-8'))
        arrays = np.load(frf_path)
    except OSError as err:
        raise CertifyInputError(f'{err.filename}: cannot read: {err.strerror or err}') from None
    except (ValueError, UnicodeDecodeError) as err:
        raise CertifyInputError(f'{folder}: not an identify_joints folder: {err}') from None
    for key in ('dt', 'controller', 'joints', 'conditions'):
        if key not in record:
            raise CertifyInputError(f'{rec_path}: {key}: missing (not identify_joints output)')
    n = len(record['joints'])
    payloads = record.get('payloads')
    out = []
    for c in range(len(record['conditions'])):
        keys = [f'c{c}_mimo_{k}' for k in ('w', 'motor_velocity', 'link_angle')]
        if any(k not in arrays.files for k in keys):
            raise CertifyInputError(f'{frf_path}: {keys[0]}: missing (written by an older '
                                    'identify_joints: run it again on the bags)')
        w, pv, pq = (np.asarray(arrays[k]) for k in keys)
        if pv.shape != (n, n, w.size) or pq.shape != pv.shape:
            raise CertifyInputError(f'{frf_path}: {keys[1]}: shape {pv.shape}, expected '
                                    f'{(n, n, w.size)}')
        P = np.empty((w.size, 2 * n, n), dtype=complex)
        P[:, 0::2, :] = np.moveaxis(pq, -1, 0)
        P[:, 1::2, :] = np.moveaxis(pv, -1, 0)
        q = arrays[f'c{c}_posture'] if f'c{c}_posture' in arrays.files else np.full(n, np.nan)
        out.append({'w': w, 'P': P, 'q': tuple(float(v) for v in q),
                    'payload': float(payloads[c]) if payloads else float('nan')})
    return record, out


def controller_response(kp, kd, filters, j_n, b_n, dt, z):
    """Return the block-diagonal ``K(z)``, shape ``(len(z), n, 2 n)``, columns ``(q, omega)``."""
    n = len(kp)
    K = np.zeros((z.size, n, 2 * n), dtype=complex)
    for j in range(n):
        f = filters[j]
        K[:, j, 2 * j:2 * j + 2] = joint_controller_response(
            kp[j], kd[j], f, j_n[j], b_n[j], dt, z, dob_enabled=f is not None)
    return K


def controller_pole_counts(filters, j_n, b_n, dt, tol=1e-6):
    """Return ``(outside, on)``: poles of the controllers ``K_j(z)`` off and on the unit circle.

    The poles of joint ``j`` are those of its observer with the previous torque fed back
    (state ``(x_o, tau_{k-1})``, :func:`dob_common.qfilter.discretise`); PD has none.
    """
    outside = on = 0
    for f, jn, bn in zip(filters, j_n, b_n):
        if f is None:
            continue
        A, B, C, D = discretise(f[0], f[1], dt, jn, bn)
        M = np.block([[A, B[:, 1:]], [C, D[:, 1:]]])
        mag = np.abs(np.linalg.eigvals(M))
        outside += int(np.count_nonzero(mag > 1.0 + tol))
        on += int(np.count_nonzero(np.abs(mag - 1.0) <= tol))
    return outside, on


def winding(D, max_step=MAX_PHASE_STEP, tol=TURN_TOLERANCE):
    r"""Return ``(turns, count, max_step)`` of the relative determinant on the lines.

    ``turns``: :math:`-\Delta\arg D/\pi` from the first line to the last (``D`` real at
    ``0`` and at the Nyquist frequency, the phase constant outside the band); ``count``: the
    nearest whole number, ``None`` when the lines cannot decide it (a phase step between two
    lines of more than ``max_step`` [rad], or ``turns`` off a whole number by more than
    ``tol``).
    """
    phase = np.unwrap(np.angle(D))
    step = float(np.max(np.abs(np.diff(phase)))) if D.size > 1 else 0.0
    turns = -(phase[-1] - phase[0]) / np.pi
    count = int(round(turns))
    if step > max_step or abs(turns - count) > tol:
        count = None
    return float(turns), count, step


def certify_condition_data(cond, K_new, K_id, min_alpha, extra_unstable=0, bound=None):
    """Return the data result of one condition (JSON keys of ``certify``).

    ``extra_unstable``: :math:`U_{K,new} - U_{K,id}` (:func:`controller_pole_counts`);
    ``bound``: :func:`.between.bound_condition` of the condition (``None``: lines only).
    ``unstable_poles`` is the bound's count where it decides, else the lines' count, ``None``
    (unknown) where the lines cannot decide it. Verdict: ``'fail'`` when a line shows an
    unstable pole or ``alpha < min_alpha``, or the decided bound does; ``'pass'`` when the
    bound decides 0 unstable poles and ``alpha >= min_alpha`` over the lines and the set;
    else ``'lines-only'``.
    """
    P, w = cond['P'], cond['w']
    n = P.shape[-1]
    eye = np.eye(n)
    G = P @ np.linalg.inv(eye - K_id @ P)
    D = np.linalg.det(eye - (K_new - K_id) @ G)
    turn, count, step = winding(D)
    lines_count = None if count is None else count + int(extra_unstable)
    if lines_count is not None and lines_count < 0:     # no pole count is negative: the
        lines_count = None                              # phase outside the band is not flat
    S = np.linalg.inv(eye - K_new @ P)
    lines = {float(v): k for k, v in enumerate(w)}
    dm = disk_margin(lambda wv: S[[lines[float(v)] for v in wv]], w, between=False)
    alpha, w_alpha = float(dm['alpha']), float(dm['frequency'])
    decided = bound is not None and bound['decided']
    n_unstable = bound['unstable_poles'] if decided else lines_count
    line_fail = bool(lines_count) or alpha < min_alpha
    if decided and bound['alpha'] < alpha:
        alpha, w_alpha = float(bound['alpha']), float(bound['alpha_frequency'])
    if line_fail or (decided and (n_unstable > 0 or alpha < min_alpha)):
        verdict = 'fail'
    else:
        verdict = 'pass' if decided else 'lines-only'
    out = {'payload': cond['payload'], 'unstable_poles': n_unstable, 'alpha': alpha,
           'alpha_frequency': w_alpha, 'nyquist_turns': turn, 'max_phase_step': step,
           'lines_unstable_poles': lines_count, 'lines_alpha': float(dm['alpha']),
           'lines': int(w.size), 'band': [float(w[0]), float(w[-1])], 'verdict': verdict,
           'bound': None if bound is None else dict(bound), '_w': w, '_det': D}
    for i, v in enumerate(cond['q']):
        out[f'q{i + 1}'] = v
    return out


_FIT_SHAPES = {'J': 2, 'K_g': 2, 'J_M': 1, 'B_M': 1, 'B': 1, 'K_f': 1, 'delay': 0}


def _check_fits(folder, fits, n_conditions, n):
    """Raise :class:`CertifyInputError` unless ``fits`` are a fitted model per condition."""
    if not isinstance(fits, list) or len(fits) != n_conditions:
        raise CertifyInputError(f'{folder}: fits: {len(fits) if isinstance(fits, list) else 0}'
                                f' fitted models for {n_conditions} conditions')
    for c, fit in enumerate(fits):
        for key, dims in _FIT_SHAPES.items():
            try:
                v = np.asarray(fit[key], dtype=float)
            except (KeyError, TypeError, ValueError):
                raise CertifyInputError(f'{folder}: fits[{c}].{key}: missing or not numbers '
                                        '(not identify_joints output)') from None
            if v.shape != (n,) * dims or not np.all(np.isfinite(v)):
                what = ('a number', f'{n} numbers', f'{n} x {n} numbers')[dims]
                raise CertifyInputError(f'{folder}: fits[{c}].{key}: expected {what}, finite')


def certify_data(ctrl, folders, min_alpha):
    """Return ``{'certified', 'form': 'data', 'between_lines', 'conditions'}`` of ``ctrl``.

    ``folders``: one ``identify_joints`` folder or a list of them (runs of different line
    grids are identified apart); the conditions of each in turn, each row naming its
    ``ident_dir``. ``certified``: every condition passes (which needs the fitted models,
    ``fits``, of every folder); ``between_lines``: every folder has them.

    Raises
    ------
    CertifyInputError
        As :func:`load_identification`; joints or period other than the candidate's; fitted
        models that are not one per condition of the joints' size.

    """
    if isinstance(folders, (str, Path)):
        folders = [folders]
    rows, between = [], True
    for folder in folders:
        found, fitted = _certify_folder(ctrl, folder, min_alpha)
        rows.extend(found)
        between = between and fitted
    return {'certified': all(r['verdict'] == 'pass' for r in rows), 'form': 'data',
            'min_alpha': float(min_alpha), 'between_lines': between, 'conditions': rows}


def _certify_folder(ctrl, folder, min_alpha):
    """Return ``(rows, has fits)`` of one folder (see :func:`certify_data`)."""
    record, conds = load_identification(folder)
    names = tuple(j.get('name') for j in record['joints'])
    if names != ctrl.joints:
        raise CertifyInputError(f'{folder}: joints {list(names)} identified, the candidate has '
                                f'{list(ctrl.joints)}')
    if abs(float(record['dt']) - ctrl.dt) > 1e-9 * ctrl.dt:
        raise CertifyInputError(f"{folder}: identified at dt = {record['dt']} s, the "
                                f'candidate runs at {ctrl.dt} s (rate_hz)')
    kid = record['controller']
    id_filters = [tuple(f) for f in kid['filters']] if kid.get('dob_enabled', True) \
        else [None] * len(names)
    out_new, on_new = controller_pole_counts(ctrl.filters, ctrl.j_n, ctrl.b_n, ctrl.dt)
    out_id, on_id = controller_pole_counts(id_filters, kid['j_n'], kid['b_n'], ctrl.dt)
    if on_new != on_id:
        raise CertifyInputError(f'{folder}: the relative Nyquist form needs as many controller '
                                f'poles on the unit circle as the runs had ({on_id}); the '
                                f'candidate has {on_new} (observers of another internal-model '
                                'order, or the DOB off): certify it on the model')
    fits = record.get('fits')
    if fits is not None:
        _check_fits(folder, fits, len(conds), len(names))
    ctrl_id = dataclasses.replace(ctrl, kp=tuple(kid['kp']), kd=tuple(kid['kd']),
                                  j_n=tuple(kid['j_n']), b_n=tuple(kid['b_n']),
                                  filters=tuple(id_filters))

    def k_of(c, z):
        return controller_response(c.kp, c.kd, c.filters, c.j_n, c.b_n, c.dt, z)

    rows = []
    for c, cond in enumerate(conds):
        z = np.exp(1j * cond['w'] * ctrl.dt)
        bound = None if fits is None else bound_condition(cond, fits[c], ctrl, ctrl_id, k_of)
        row = certify_condition_data(cond, k_of(ctrl, z), k_of(ctrl_id, z), min_alpha,
                                     out_new - out_id, bound)
        row['ident_dir'] = str(folder)
        rows.append(row)
    return rows, fits is not None
