"""Tests of dob_tools.loop_analysis: the signal choice for PD + DOB on flexible joints."""

import control
from dob_common import paper
from dob_common.control_law import ControlLaw
from dob_common.dob import DobBank
from dob_common.plant.joint import flexible_joint_tf
from dob_common.signals.reference import Reference
import numpy as np
import pytest
import scipy.linalg

from dob_tools.loop_analysis import (CHOSEN_DOB_VELOCITY, CHOSEN_PD_VELOCITY,
                                     closed_loop_eigenvalues, closed_loop_matrix,
                                     link_inertia_grid, max_real_part_over_range,
                                     nominal_ss, paper_filters, PAPER_JOINTS,
                                     signal_choice_rows, signal_choice_table, two_mass_ss)

pytestmark = pytest.mark.slow

ROWS = signal_choice_rows()


def test_two_mass_model_is_eq20_with_corrected_a_g2():
    # eq. (20): q/tau_M = K_f / (s [J_M J s^3 + (J_M B + J B_M) s^2
    #                      + (K_f (J_M + J) + B_M B) s + K_f (B_M + B)])
    J, J_M, K_f, B, B_M = 77.0, 100.0, 12000.0, 40.0, 40.0
    A, Bm, C, D = two_mass_ss(J, J_M, K_f, B, B_M)
    G = control.ss2tf(A, Bm, C[:1], D[:1])
    s = 1j * np.logspace(-2, 3, 40)
    eq20 = K_f / (s * (J_M * J * s ** 3 + (J_M * B + J * B_M) * s ** 2
                       + (K_f * (J_M + J) + B_M * B) * s + K_f * (B_M + B)))
    np.testing.assert_allclose(G(s).ravel(), eq20, rtol=1e-8)
    # ... and is the designer's eq. (20), the one implementation of the transfer function
    num, den = flexible_joint_tf(K_f, B, B_M, J_M, J)
    np.testing.assert_allclose(G(s).ravel(), np.polyval(num, s) / np.polyval(den, s), rtol=1e-8)
    # Low-frequency limit 1/((J + J_M) s^2 + (B + B_M) s): hence B_n = B + B_M.
    lo = 1j * 1e-6
    assert complex(G(lo)) * (lo * (B + B_M)) == pytest.approx(1.0, rel=1e-4)


def test_inertia_grid_covers_paper_range_and_payload():
    j1, j2 = (link_inertia_grid(j) for j in PAPER_JOINTS)
    assert j1.min() == pytest.approx(50.02) and j1.max() == pytest.approx(230.02)
    assert j2.min() == pytest.approx(22.5) and j2.max() == pytest.approx(42.5)
    j1_0 = link_inertia_grid(PAPER_JOINTS[0], payloads=(0.0,))
    assert (j1_0.min(), j1_0.max()) == (pytest.approx(50.02), pytest.approx(150.02))


@pytest.mark.parametrize('row', [r for r in ROWS if r['filter'] != 'none'
                                 and r['pd_velocity'] == CHOSEN_PD_VELOCITY
                                 and r['dob_velocity'] == CHOSEN_DOB_VELOCITY],
                         ids=lambda r: f"{r['joint']}-{r['filter']}")
def test_chosen_signals_stable_over_whole_inertia_range(row):
    # P on q, D on qd_M, DOB on qd_M: stable for payload 0..20 kg and all q2, margin 0.25/s.
    assert row['max_real'] < -0.25


def test_natural_alternatives_are_unstable():
    others = [r for r in ROWS if r['filter'] != 'none'
              and (r['pd_velocity'], r['dob_velocity'])
              != (CHOSEN_PD_VELOCITY, CHOSEN_DOB_VELOCITY)]
    assert others and all(not r['stable'] for r in others)
    # D on the link velocity destabilises the shaft mode even without the DOB.
    pd_link = [r for r in ROWS if r['filter'] == 'none' and r['pd_velocity'] == 'link']
    assert all(not r['stable'] for r in pd_link)


def test_table_prints_every_row():
    text = signal_choice_table(ROWS)
    assert len(text.splitlines()) == len(ROWS) + 2 and 'NO' in text and 'yes' in text


def test_worst_case_matches_direct_eigenvalues():
    joint, q = PAPER_JOINTS[0], paper_filters()['optimal'][0]
    re, J, _ = max_real_part_over_range(joint, q)
    assert np.max(closed_loop_eigenvalues(joint, J, q).real) == pytest.approx(re)


def _simulate_two_mass(joint, J, q, n_steps=20000, dt=1e-3):
    """Discrete ControlLaw on the exact-ZOH linear two-mass joint; returns |q| history."""
    A, Bm, _, _ = two_mass_ss(J, joint.J_M, joint.K_f, joint.B, joint.B_M)
    M = np.zeros((5, 5))
    M[:4, :4], M[:4, 4:] = A, Bm
    E = scipy.linalg.expm(M * dt)
    Ad, Bd = E[:4, :4], E[:4, 4]
    law = ControlLaw([joint.kp], [joint.kd],
                     DobBank([q], [joint.J_n], [joint.B_n], dt, [1e6]),
                     Reference.sine(1, amplitude=0.0), [1e6])
    x = np.array([0.1, 0.0, 0.1, 0.0])            # 0.1 rad initial error
    out = []
    for _ in range(n_steps):
        tau, _ = law.update(0.0, x[:1], x[1:2], x[2:3], x[3:4])
        x = Ad @ x + Bd * tau[0]
        out.append(abs(x[0]))
    return np.array(out)


@pytest.mark.parametrize('j', [0, 1])
@pytest.mark.parametrize('filters', ['optimal', 'binomial'])
def test_discrete_law_on_two_mass_joint_converges_at_inertia_extremes(j, filters):
    joint, q = PAPER_JOINTS[j], paper_filters()[filters][j]
    grid = link_inertia_grid(joint)
    for J in (grid.min(), grid.max()):
        e = _simulate_two_mass(joint, J, q)
        assert np.all(np.isfinite(e)) and e[-1] < 1e-3 * 0.1


class TestEq6:

    @pytest.mark.parametrize('j', [0, 1])
    @pytest.mark.parametrize('filters', ['optimal', 'binomial'])
    def test_linear_loop_reproduces_sensitivity_eq6(self, j, filters):
        # nominal plant + PD + continuous DOB (closed_loop_matrix) vs control.tf algebra.
        # With input disturbance (torque tau - d), y/d = -P_n (1 - Q)/(1 + P_n C) = -P_n S.
        q = paper_filters()[filters][j]
        name = paper.JOINTS[j]
        j_n, kp, kd = (paper.TABLE_C1[name]['J_n'], paper.TABLE_B1[name]['kp'],
                       paper.TABLE_B1[name]['kd'])
        B_N = paper.NOMINAL_DAMPING[name]
        A = closed_loop_matrix(nominal_ss(j_n, B_N), kp, kd, q, j_n, B_N, 'link', 'link')
        Bd = np.zeros((A.shape[0], 1))
        Bd[1, 0] = Bd[3, 0] = -1.0 / j_n
        Cq = np.zeros((1, A.shape[0]))
        Cq[0, 0] = 1.0
        s = control.tf('s')
        Pn = 1 / (j_n * s ** 2 + B_N * s)
        S = (1 - q.tf()) / (1 + Pn * (kp + kd * s))     # eq. (6), independent algebra
        w = np.logspace(-1, 3, 120)   # below 0.1 rad/s |S| < 1e-9: rounding
        G = np.array([(Cq @ np.linalg.solve(1j * x * np.eye(A.shape[0]) - A, Bd))[0, 0]
                      for x in w])
        S_loop = -G / Pn(1j * w)
        np.testing.assert_allclose(S_loop, S(1j * w), rtol=1e-6)
