# dob_common/plant/joint.py - two-mass joint model, plant family and model perturbation
"""Flexible-joint plant of Yun & Su 2014, Sec. IV-B: eq. (20), its family and Delta (Fig. 3)."""

import itertools

import numpy as np

__all__ = [
    'flexible_joint_tf',
    'nominal_tf',
    'loop_tf',
    'family_members',
    'delta_response',
    'delta_family',
    'family_resonances',
]


def flexible_joint_tf(K_f, B, B_M, J_M, J):
    r"""Return ``(num, den)`` of the link angle per motor torque, eq. (20).

    .. math::

        \frac{q}{\tau_M} = \frac{K_f}{s\,[J_M J s^3 + (J_M B + J B_M) s^2
            + (K_f (J_M + J) + B_M B) s + K_f (B_M + B)]}

    Parameters
    ----------
    K_f : float > 0
        Shaft stiffness [N m/rad].
    B, B_M : float >= 0
        Viscous friction of the link and of the rotor [N m s/rad].
    J_M, J : float > 0
        Rotor inertia (referred to the joint) and link inertia [kg m^2].

    Returns
    -------
    num, den : ndarray
        Coefficients, highest power first (``den`` has a root at ``s = 0``).

    Notes
    -----
    This is the one implementation of eq. (20) in the offline tools. It corrects two typos of
    the paper, :math:`a_{G2} = J_M B + J B_M` (printed with :math:`B_n`) and
    :math:`b_{G0} = K_f` (printed as :math:`K_f (B_M + B)`); the derivation is in
    :mod:`dob_common.paper` (item 4), the single home of the paper's numbers and typo
    notes.

    References
    ----------
    .. [1] J. N. Yun and J.-B. Su, "Design of a disturbance observer for a two-link
       manipulator with flexible joints", IEEE TCST 22(2), 2014.
    """
    a3 = J_M * J
    a2 = J_M * B + J * B_M
    a1 = K_f * (J_M + J) + B_M * B
    a0 = K_f * (B_M + B)
    return np.array([float(K_f)]), np.array([a3, a2, a1, a0, 0.0])


def nominal_tf(J_n, B_n):
    """Return ``(num, den)`` of the nominal model ``P_n = 1/(J_n s^2 + B_n s)``, eq. (18)."""
    return np.array([1.0]), np.array([float(J_n), float(B_n), 0.0])


def loop_tf(J_n, B_n, kp, kd):
    """Return ``(num, den)`` of the nominal loop ``L = P_n C`` with ``C = kp + kd s``, eq. (8)."""
    return np.array([float(kd), float(kp)]), np.array([float(J_n), float(B_n), 0.0])


def _grid(value, points):
    """Return the sample values of a scalar, ``[lo, hi]`` range or explicit list."""
    if isinstance(value, dict):
        return np.asarray(value['values'], dtype=float)
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.size == 2 and points > 2:
        return np.linspace(arr[0], arr[1], points)
    return arr


def family_members(plant, points=9):
    """Return a list of parameter dicts ``{K_f, B, B_M, J_M, J}`` spanning the plant family.

    Parameters
    ----------
    plant : dict
        ``K_f, B, B_M, J_M, J``, each a number, a ``[lo, hi]`` range (sampled with
        ``points`` values for ``J``, the two ends for the others) or ``{'values': [...]}``;
        optional ``payload: {mass: [lo, hi], arm_sq: [lo, hi]}`` adds ``mass * arm_sq``
        [kg m^2] to ``J`` (the product grid is conservative: it ignores any coupling
        between the arm and the link configuration).
    points : int >= 2
        Samples of the ``J`` range.
    """
    j_vals = _grid(plant['J'], points)
    payload = plant.get('payload')
    if payload:
        extra = np.unique(np.outer(_grid(payload['mass'], 3), _grid(payload['arm_sq'], 3)))
        j_vals = np.unique(np.add.outer(j_vals, extra).ravel())
    others = [_grid(plant[key], 2) for key in ('K_f', 'B', 'B_M', 'J_M')]
    members = []
    for K_f, B, B_M, J_M, J in itertools.product(*others, j_vals):
        members.append({'K_f': K_f, 'B': B, 'B_M': B_M, 'J_M': J_M, 'J': J})
    return members


def delta_response(member, J_n, B_n, w):
    r"""Return the relative perturbation :math:`\Delta(j\omega)` of one family member (Fig. 3).

    .. math:: \Delta = \frac{G_{q\tau_M} - G_n}{G_n} = G_{q\tau_M} (J_n s^2 + B_n s) - 1
    """
    num, den = flexible_joint_tf(**member)
    s = 1j * np.asarray(w, dtype=float)
    # cancel the common integrator analytically: G * s (J_n s + B_n)
    return np.polyval(num, s) * (J_n * s + B_n) / np.polyval(den[:-1], s) - 1.0


def delta_family(members, J_n, B_n, w):
    """Return ``|Delta(jw)|`` for every member, shape ``(len(members), len(w))``."""
    return np.abs(np.array([delta_response(m, J_n, B_n, w) for m in members]))


def family_resonances(members):
    """Return the resonance frequencies [rad/s] of the family (imaginary parts of poles)."""
    out = []
    for m in members:
        _, den = flexible_joint_tf(**m)
        poles = np.roots(den[:-1])
        out.extend(abs(p.imag) for p in poles if abs(p.imag) > 0.0)
    return np.array(sorted(out))
