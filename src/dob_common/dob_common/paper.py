# dob_common/paper.py - the numbers of Yun & Su (2014), once (pure data, standard library).
r"""The paper case of Yun & Su, IEEE TCST 22(2) 2014: every number it prints, in one place.

This module is the single home of the paper's numbers and of the corrections of its typos.
Code, tests and the checks of the shipped YAML files read from here
(``test/test_paper_constants.py`` compares ``paper_arm.yaml``, ``paper_dob.yaml``,
``paper_design.yaml`` and the experiment file ``paper.yaml`` with it). It imports only the
standard library, so the controller, the designer, the analysis and the tests can all use it.

What the paper gives (per joint, message order ``joint1, joint2``):

- :data:`TABLE_A1` (robot dynamics), :data:`TABLE_B1` (PD gains), :data:`TABLE_C1` (joints);
- :data:`W_U` (eqs. (21), (22)), :data:`W_Q` (eq. (23)), :data:`STRUCTURE` (``n, k, q`` of
  Sec. IV-B), :data:`Q_OPT` (eqs. (25), (26));
- :data:`FIGURES`: what Figs. 9-11 and the text say about the results.

Choices of this project, derived from the above and named as such: :data:`NOMINAL_DAMPING`
(:math:`B_n = B + B_M`, the low-frequency limit of eq. (20); the paper does not print
:math:`B_n`) and :data:`BINOMIAL_CUTOFF` (:math:`\omega_c = a_2/3` of the optimal filters,
the binomial filters of the same bandwidth that Figs. 6-11 compare against).

Typos of the paper, corrected wherever the model is written (reasons here, once):

1. **App. A, J_11.** The paper prints :math:`m_{C2}(l_1 + l_{C2} + 2 l_1 l_{C2}\cos q_2)`;
   the parallel-axis theorem gives :math:`m_2(l_1^2 + l_{C2}^2 + 2 l_1 l_{C2}\cos q_2)`
   (lengths squared; ``m_C1``, ``m_C2`` are the link masses ``m_1``, ``m_2`` of Table A-1).
2. **App. A, J_21.** Printed twice; the second, diagonal one is
   :math:`J_{22} = I_{C2} + m_2 l_{C2}^2`.
3. **App. A, rotor terms.** :math:`k_1^2 I_{m1}` and the :math:`k_2 I_{m2}`,
   :math:`k_2^2 I_{m2}` terms of J_12 / J_22 are reflected rotor inertias; in the two-mass
   model of eq. (19) the rotor sits on the motor side of the shaft and is :math:`J_M` of
   Table C-I, so they are left out of :math:`J(q)`. The body of rotor 2 is carried by link 1:
   its mass :math:`m_{m2}` (:math:`m_{m2} l_1^2` in J_11) and unreflected inertia
   :math:`I_{m2}` stay. Check: :math:`J_M + J_{11}(\pi/2) = 200.02 \approx J_{n1} = 200`,
   :math:`J_M + J_{22} = 122.5 \approx J_{n2} = 130`.
4. **Eq. (20).** The paper prints :math:`a_{G2} = J_M B_n + J B_M` and
   :math:`b_{G0} = a_{G0} = K_f(B_M + B)`. Eliminating :math:`q_M` from eq. (19),
   :math:`q_M = q (J s^2 + B s + K_f)/K_f`, gives :math:`q/\tau_M = K_f/D(s)` with
   :math:`D = (J_M s^2 + B_M s + K_f)(J s^2 + B s + K_f) - K_f^2
   = s\,(a_{G3} s^3 + a_{G2} s^2 + a_{G1} s + a_{G0})`: :math:`a_{G2} =`
   :math:`J_M B + J B_M` (:math:`B_n` is a typo for the link friction :math:`B`; the
   derivation has no nominal quantity in it) and the numerator is :math:`b_{G0} = K_f` (with
   :math:`a_{G0} = K_f(B_M + B)` the DC gain of :math:`s G` is :math:`1/(B_M + B)`, as the
   rigid limit requires). Implemented once by :func:`dob_common.plant.joint.flexible_joint_tf`;
   :func:`dob_tools.loop_analysis.two_mass_ss` is the state space of eq. (19) itself.

The arm models of :mod:`dob_common.plant` implement items 1-3; the user-facing account is
``docs/flexible_arm_sim.md``, "Typo decisions".

Examples
--------
>>> TABLE_B1['joint1']['kp'], TABLE_C1['joint2']['J_n']
(1200.0, 130.0)
>>> binomial_filter(3, 1, 2, 1.0)
([3.0, 3.0, 1.0], [1.0, 3.0, 3.0, 1.0])
>>> [round(v, 4) for v in two_link_inertia()['joint1']]
[100.02, 50.0, 2.0, 2.0]
"""

from math import comb

__all__ = [
    'SOURCE', 'JOINTS', 'GRAVITY', 'TABLE_A1', 'TABLE_B1', 'TABLE_C1', 'NOMINAL_DAMPING',
    'STRUCTURE', 'W_U', 'W_Q', 'Q_OPT', 'BINOMIAL_CUTOFF', 'FIGURES', 'binomial_filter',
    'binomial_cutoff', 'two_link_inertia',
]

#: Citation of every number below.
SOURCE = ('J. N. Yun and J.-B. Su, "Design of a disturbance observer for a two-link manipulator '
          'with flexible joints", IEEE TCST 22(2), 2014')

#: Joint names of the paper case, base joint first (the order of every per-joint value).
JOINTS = ('joint1', 'joint2')

#: Acceleration of gravity [m/s^2], Table A-1.
GRAVITY = 9.8

#: Table A-1, one entry per link (base first): ``l`` [m], ``l_C`` [m], ``m`` [kg],
#: ``I_C`` [kg m^2], rotor mass ``m_m`` [kg], rotor inertia ``I_m`` [kg m^2], gear ratio ``k``.
TABLE_A1 = (
    {'length': 1.0, 'com': 0.5, 'mass': 50.0, 'inertia_com': 10.0, 'rotor_mass': 5.0,
     'rotor_inertia': 0.02, 'gear_ratio': 100.0},
    {'length': 1.0, 'com': 0.5, 'mass': 50.0, 'inertia_com': 10.0, 'rotor_mass': 5.0,
     'rotor_inertia': 0.02, 'gear_ratio': 100.0},
)

#: Table B-I: PD gains ``kp`` [N m/rad] and ``kd`` [N m s/rad] per joint.
TABLE_B1 = {
    'joint1': {'kp': 1200.0, 'kd': 1000.0},
    'joint2': {'kp': 1800.0, 'kd': 900.0},
}

#: Table C-I: shaft stiffness ``K_f`` [N m/rad], link and rotor friction ``B``, ``B_M``
#: [N m s/rad], rotor inertia at the joint ``J_M`` and nominal inertia ``J_n`` [kg m^2].
TABLE_C1 = {
    'joint1': {'K_f': 12000.0, 'B': 40.0, 'B_M': 40.0, 'J_M': 100.0, 'J_n': 200.0},
    'joint2': {'K_f': 12000.0, 'B': 40.0, 'B_M': 40.0, 'J_M': 100.0, 'J_n': 130.0},
}

#: Nominal damping of the DOB, ``B_n = B + B_M`` [N m s/rad]: the low-frequency limit of
#: eq. (20) (a choice of this project; the paper names ``B_n`` in eq. (18) without a value).
NOMINAL_DAMPING = {j: TABLE_C1[j]['B'] + TABLE_C1[j]['B_M'] for j in JOINTS}

#: Q-filter class of Sec. IV-B: whole order ``n``, relative order ``k``, internal model order
#: ``q`` (eq. (16)).
STRUCTURE = {'n': 3, 'k': 1, 'q': 2}

#: Model-perturbation bounds, eqs. (21), (22), expanded (highest power first):
#: ``W_U1 = 3.5 s (s^2 + 50 s + 600) / ((s + 0.4)(s^2 + 50 s + 6000))``,
#: ``W_U2 = 2 s (s^2 + 60 s + 600) / ((s + 0.4)(s^2 + 30 s + 6000))``.
W_U = {
    'joint1': ([3.5, 175.0, 2100.0, 0.0], [1.0, 50.4, 6020.0, 2400.0]),
    'joint2': ([2.0, 120.0, 1200.0, 0.0], [1.0, 30.4, 6012.0, 2400.0]),
}

#: Robust-stability weights, eq. (23): ``W_Q1 = (s + 3.0)/8.2``, ``W_Q2 = (s + 2.2)/6.2``.
W_Q = {
    'joint1': ([1.0, 3.0], [8.2]),
    'joint2': ([1.0, 2.2], [6.2]),
}

#: The optimal Q-filters, eqs. (25), (26): ``(num, den)``, highest power first.
Q_OPT = {
    'joint1': ([8.2, 28.8476, 48.2734], [1.0, 8.2, 28.8476, 48.2734]),
    'joint2': ([6.2, 16.6408, 21.2412], [1.0, 6.2, 16.6408, 21.2412]),
}

#: Cutoff [rad/s] of the binomial filters compared with (25)/(26): ``a_2/3`` of the optimal
#: filter, i.e. the same ``s^2`` coefficient (a choice of this project, see the module text).
BINOMIAL_CUTOFF = {j: Q_OPT[j][1][1] / 3.0 for j in JOINTS}

#: The simulations of Sec. IV-C: what excites each figure and what the paper reports, per
#: joint in :data:`JOINTS` order. ``reference``: sine of ``amplitude`` [rad] and ``frequency``
#: [rad/s] (Fig. 9); ``disturbance``: torque of ``amplitude`` [N m], sinusoidal of
#: ``frequency`` [rad/s] (Fig. 10) or a step at ``t0`` [s] (Fig. 11). Fig. 11 maxima [rad] are
#: the text's; Fig. 10's ratio is the text's "about 3 times".
FIGURES = {
    'fig9': {'metric': 'amplitude', 'ratio': None,
             'reference': {'type': 'sine', 'amplitude': 1.0, 'frequency': 0.4},
             'note': 'optimal (solid) smaller than binomial (dotted); no number given'},
    'fig10': {'metric': 'amplitude', 'ratio': [3.0, 3.0],
              'disturbance': {'type': 'sinusoid', 'amplitude': 1.0, 'frequency': 0.5},
              'note': 'errors by the proposed DOB "about 3 times smaller"'},
    'fig11': {'metric': 'max_deviation', 'binomial': [0.0095, 0.0053],
              'optimal': [0.003, 0.0026], 'ratio': [0.0095 / 0.003, 0.0053 / 0.0026],
              'disturbance': {'type': 'step', 'amplitude': 1.0, 't0': 20.0},
              'note': 'maximum deviation from equilibrium after a 1 N m step at t = 20 s'},
}


def binomial_filter(n, k, q, wc):
    r"""Return ``(num, den)`` of the binomial Q-filter of class ``(n, k, q)`` (Sec. II, Fig. 1).

    .. math::

        Q_b(s) = \frac{\sum_{i=0}^{p} \binom{n}{i} (s/\omega_c)^i}{(s/\omega_c + 1)^n},
        \qquad p = \min(q, n - k)

    scaled to a monic denominator. For ``q = n - k`` (e.g. ``(3, 1, 2)``) this is
    :math:`1 - s^n/(s + \omega_c)^n`.

    Parameters
    ----------
    n, k, q : int
        Whole order ``n >= 1``, relative order ``1 <= k <= n``, internal model order
        ``0 <= q <= n - k``.
    wc : float > 0
        Cutoff [rad/s].

    Returns
    -------
    num, den : list of float
        Highest power first.

    Raises
    ------
    ValueError
        If the class or the cutoff is invalid.
    """
    if not (n >= 1 and 1 <= k <= n and 0 <= q <= n - k and wc > 0):
        raise ValueError(f'invalid binomial class (n, k, q) = ({n}, {k}, {q}), wc = {wc}')
    p = min(q, n - k)
    den = [float(comb(n, i) * wc ** i) for i in range(n + 1)]
    num = [float(comb(n, i) * wc ** i) for i in range(n - p, n + 1)]
    return num, den


def binomial_cutoff(den):
    """Return the cutoff ``wc`` [rad/s] of a binomial denominator ``(s + wc)^n``, any ``n``.

    ``den = a_0 (s + wc)^n`` has ``den[1]/den[0] = n wc``.

    >>> binomial_cutoff(binomial_filter(4, 1, 3, 2.5)[1])
    2.5
    """
    n = len(den) - 1
    if n < 1 or not den[0]:
        raise ValueError(f'not a binomial denominator: {list(den)!r}')
    return float(den[1]) / float(den[0]) / n


def two_link_inertia(links=TABLE_A1):
    r"""Return the diagonal link inertias of App. A as ``J = base + cos_ * cos q2 + m_p (...)``.

    Typo-fixed App. A (items 1-3 of the module text), the payload ``m_p`` a point mass at the
    tip of link 2:

    .. math::

        J_{11} = I_{C1} + m_1 l_{C1}^2 + I_{C2} + m_2 (l_1^2 + l_{C2}^2) + I_{m2} + m_{m2} l_1^2
                 + 2 m_2 l_1 l_{C2} \cos q_2 + m_p (l_1^2 + l_2^2 + 2 l_1 l_2 \cos q_2),
        \qquad J_{22} = I_{C2} + m_2 l_{C2}^2 + m_p l_2^2.

    Parameters
    ----------
    links : sequence of two dict
        Table A-1 entries (keys of :data:`TABLE_A1`).

    Returns
    -------
    dict
        ``{joint: (base, cos_, p_base, p_cos)}`` [kg m^2], [kg m^2], [m^2], [m^2].
    """
    a, b = links
    base1 = (a['inertia_com'] + a['mass'] * a['com'] ** 2 + b['inertia_com']
             + b['mass'] * (a['length'] ** 2 + b['com'] ** 2) + b['rotor_inertia']
             + b['rotor_mass'] * a['length'] ** 2)
    return {
        JOINTS[0]: (base1, 2.0 * b['mass'] * a['length'] * b['com'],
                    a['length'] ** 2 + b['length'] ** 2, 2.0 * a['length'] * b['length']),
        JOINTS[1]: (b['inertia_com'] + b['mass'] * b['com'] ** 2, 0.0, b['length'] ** 2, 0.0),
    }
