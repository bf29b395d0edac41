"""Tests of dob_common.plant.model against independent facts (App. A, eq. (19)).

Eq. (20) (one joint) is checked against the full model in ``test/test_eq20_vs_arm.py``.
"""

from dataclasses import replace
import math

import numpy as np
import pytest

from dob_common.plant import model
from dob_common.plant.integrators import ArmStepper


@pytest.fixture(scope='module')
def arm():
    return model.paper_arm()


def frictionless(arm):
    return replace(arm, joints=tuple(replace(j, B=0.0, B_M=0.0) for j in arm.joints))


def com_positions(arm, q):
    """Independent kinematics: planar positions of CoM 1, rotor 2, CoM 2 and the tip."""
    l1, l2 = arm.links
    e1 = np.array([math.cos(q[0]), math.sin(q[0])])
    e12 = np.array([math.cos(q[0] + q[1]), math.sin(q[0] + q[1])])
    return (l1.com * e1, l1.length * e1, l1.length * e1 + l2.com * e12,
            l1.length * e1 + l2.length * e12)


def inertia_from_kinematics(arm, q, eps=1e-7):
    """J(q) from T = sum m |v|^2 / 2 + I w^2 / 2, Jacobians by central differences."""
    l1, l2 = arm.links
    masses = (l1.mass, l2.rotor_mass, l2.mass, arm.payload)
    jac = [np.zeros((2, 2)) for _ in masses]
    for k in range(2):
        dq = np.zeros(2)
        dq[k] = eps
        plus, minus = com_positions(arm, q + dq), com_positions(arm, q - dq)
        for body in range(4):
            jac[body][:, k] = (plus[body] - minus[body]) / (2 * eps)
    J = sum(m * Jv.T @ Jv for m, Jv in zip(masses, jac))
    # angular velocities: link 1 and rotor 2 body turn with q1, link 2 with q1 + q2
    J += (l1.inertia_com + l2.rotor_inertia) * np.array([[1.0, 0.0], [0.0, 0.0]])
    J += l2.inertia_com * np.ones((2, 2))
    return J


def potential_from_kinematics(arm, q):
    l1, l2 = arm.links
    masses = (l1.mass, l2.rotor_mass, l2.mass, arm.payload)
    return arm.g * sum(m * p[1] for m, p in zip(masses, com_positions(arm, q)))


def test_nominal_inertias_match_table_c1(arm):
    # Typo decision 3: without reflected rotor inertia J_M + J_ii ~ J_n of Table C-I.
    J = model.inertia(arm, [0.0, math.pi / 2])
    assert J[0, 0] + arm.J_M[0] == pytest.approx(200.02, abs=1e-9)
    assert J[1, 1] + arm.J_M[1] == pytest.approx(122.5, abs=1e-9)
    assert abs(J[0, 0] + arm.J_M[0] - arm.J_n[0]) / arm.J_n[0] < 0.01
    assert abs(J[1, 1] + arm.J_M[1] - arm.J_n[1]) / arm.J_n[1] < 0.06
    # the paper-literal reflected terms would count the rotor twice: 400.02 and 322.5
    l1, l2 = arm.links
    assert J[0, 0] + arm.J_M[0] + l1.gear_ratio ** 2 * l1.rotor_inertia == pytest.approx(400.02)
    assert J[1, 1] + arm.J_M[1] + l2.gear_ratio ** 2 * l2.rotor_inertia == pytest.approx(322.5)
    # and k^2 I_m = 200 is not J_M = 100: a further inconsistency of the tables
    assert l1.gear_ratio ** 2 * l1.rotor_inertia == pytest.approx(200.0)


@pytest.mark.parametrize('payload', [0.0, 7.5])
def test_inertia_matches_rigid_body_kinematics(arm, payload):
    # Independent derivation of J(q): checks squared lengths (typo 1) and the payload terms.
    a = model.with_payload(arm, payload)
    for q in np.random.default_rng(1).uniform(-math.pi, math.pi, size=(20, 2)):
        np.testing.assert_allclose(model.inertia(a, q), inertia_from_kinematics(a, q),
                                   rtol=1e-7, atol=1e-7)


@pytest.mark.parametrize('payload', [0.0, 20.0])
def test_inertia_symmetric_positive_definite(arm, payload):
    a = model.with_payload(arm, payload)
    for q2 in np.linspace(-math.pi, math.pi, 73):
        J = model.inertia(a, [0.3, q2])
        assert np.array_equal(J, J.T)
        assert np.min(np.linalg.eigvalsh(J)) > 1.0


@pytest.mark.parametrize('payload', [0.0, 5.0])
def test_coriolis_from_christoffel_symbols(arm, payload):
    a = model.with_payload(arm, payload)
    eps = 1e-6
    rng = np.random.default_rng(2)
    for _ in range(20):
        q = rng.uniform(-math.pi, math.pi, 2)
        qd = rng.uniform(-3.0, 3.0, 2)
        dJ = []
        for k in range(2):
            dq = np.zeros(2)
            dq[k] = eps
            dJ.append((model.inertia(a, q + dq) - model.inertia(a, q - dq)) / (2 * eps))
        c = np.zeros(2)
        for i in range(2):
            for j in range(2):
                for k in range(2):
                    gamma = 0.5 * (dJ[k][i, j] + dJ[j][i, k] - dJ[i][j, k])
                    c[i] += gamma * qd[j] * qd[k]
        np.testing.assert_allclose(model.coriolis(a, q, qd), c, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize('payload', [0.0, 5.0])
def test_gravity_is_gradient_of_potential(arm, payload):
    a = model.with_payload(arm, payload)
    eps = 1e-6
    for q in np.random.default_rng(3).uniform(-math.pi, math.pi, size=(20, 2)):
        grad = [(potential_from_kinematics(a, q + dq) - potential_from_kinematics(a, q - dq))
                / (2 * eps) for dq in np.eye(2) * eps]
        np.testing.assert_allclose(model.gravity(a, q), grad, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(model.gravity_jacobian(a, q),
                                   [[(model.gravity(a, q + dq) - model.gravity(a, q - dq))[i]
                                     / (2 * eps) for dq in np.eye(2) * eps] for i in range(2)],
                                   rtol=1e-6, atol=1e-5)


def test_power_balance(arm):
    # dE/dt along (19) = input power - friction losses (exact identity, any state).
    rng = np.random.default_rng(4)
    a = model.with_payload(arm, 3.0)
    for _ in range(10):
        x = rng.uniform(-1.0, 1.0, 8)
        u, el, em = rng.uniform(-50, 50, (3, 2))
        f = model.dynamics(a, x, u, el, em)
        eps = 1e-6
        dE = (model.total_energy(a, x + eps * f) - model.total_energy(a, x - eps * f)) / (2 * eps)
        q, qd, q_M, qd_M = model.split_state(x)
        expected = (u + em) @ qd_M + el @ qd - a.B @ qd ** 2 - a.B_M @ qd_M ** 2
        assert dE == pytest.approx(expected, rel=1e-6, abs=1e-6)


def test_energy_conserved_without_friction(arm):
    a = frictionless(model.with_payload(arm, 2.0))
    stepper = ArmStepper(a)
    x = model.pack_state([0.2, 1.0], [0.5, -0.3], [0.25, 0.95], [0.0, 0.4])
    e0 = model.total_energy(a, x)
    worst = 0.0
    for _ in range(5000):  # 5 s at 1 ms
        x = stepper.step(x, [0.0, 0.0], 1e-3)
        worst = max(worst, abs(model.total_energy(a, x) - e0))
    assert worst / abs(e0) < 1e-8


def test_energy_non_increasing_with_friction(arm):
    stepper = ArmStepper(arm)
    x = model.pack_state([0.2, 1.0], [0.5, -0.3], [0.25, 0.95], [0.0, 0.4])
    energies = [model.total_energy(arm, x)]
    for _ in range(3000):
        x = stepper.step(x, [0.0, 0.0], 1e-3)
        energies.append(model.total_energy(arm, x))
    diffs = np.diff(energies)
    assert np.all(diffs <= 1e-9 * abs(energies[0]))
    assert energies[-1] < energies[0] - 100.0  # it really dissipates


@pytest.mark.parametrize('q', [[0.0, math.pi / 2], [0.4, -0.7], [-1.2, 2.0]])
@pytest.mark.parametrize('payload', [0.0, 10.0])
def test_static_equilibrium_holds(arm, q, payload):
    a = model.with_payload(arm, payload)
    tau, x = model.equilibrium_for_posture(a, q)
    np.testing.assert_allclose(model.dynamics(a, x, tau), 0.0, atol=1e-10)
    stepper = ArmStepper(a)
    drift = 0.0
    for _ in range(2000):  # 2 s
        x = stepper.step(x, tau, 1e-3)
        drift = max(drift, np.max(np.abs(x[:2] - q)))
    assert drift < 1e-10


def test_equilibrium_with_external_torques(arm):
    tau_link, tau_motor = np.array([3.0, -2.0]), np.array([0.5, 1.5])
    tau, x = model.equilibrium_for_posture(arm, [0.3, 0.6], tau_link, tau_motor)
    np.testing.assert_allclose(model.dynamics(arm, x, tau, tau_link, tau_motor), 0.0,
                               atol=1e-10)


def test_equilibrium_for_torque_inverts_posture(arm):
    q = np.array([0.3, 0.8])
    tau, x_ref = model.equilibrium_for_posture(arm, q)
    x = model.equilibrium_for_torque(arm, tau, q_guess=q + 0.1)
    np.testing.assert_allclose(x, x_ref, atol=1e-9)
    np.testing.assert_allclose(model.dynamics(arm, x, tau), 0.0, atol=1e-8)
    with pytest.raises(ValueError):
        model.equilibrium_for_torque(arm, [1e5, 0.0])


def coupled_linear_poles(arm, q0):
    """Independent 4-mass linear model about rest at q0: M ddx + D dx + K x = 0.

    C(q, qd) is quadratic in qd and qdd = 0 at rest, so only J(q0), friction, the shaft and
    the gravity stiffness dG/dq remain.
    """
    n = 2
    M = np.zeros((4, 4))
    M[:2, :2] = model.inertia(arm, q0)
    M[2:, 2:] = np.diag(arm.J_M)
    D = np.diag(np.concatenate([arm.B, arm.B_M]))
    Kf = np.diag(arm.K_f)
    K = np.block([[Kf + model.gravity_jacobian(arm, q0), -Kf], [-Kf, Kf]])
    A = np.block([[np.zeros((4, 4)), np.eye(4)],
                  [-np.linalg.solve(M, K), -np.linalg.solve(M, D)]])
    assert A.shape == (4 * n, 4 * n)
    return np.linalg.eigvals(A)


def match_poles(p, ref):
    p, ref = list(p), list(ref)
    worst = 0.0
    for r in ref:
        k = int(np.argmin([abs(x - r) for x in p]))
        worst = max(worst, abs(p[k] - r) / max(abs(r), 1.0))
        p.pop(k)
    return worst


@pytest.mark.parametrize('q0', [[0.0, math.pi / 2], [0.5, 0.3]])
@pytest.mark.parametrize('g', [9.8, 0.0])
def test_linearisation_matches_coupled_linear_model(arm, q0, g):
    a = replace(model.with_payload(arm, 4.0), g=g)
    sys = model.linearise(a, q0)
    assert sys.ninputs == 2 and sys.noutputs == 2 and sys.nstates == 8
    assert match_poles(sys.poles(), coupled_linear_poles(a, q0)) < 1e-6


def test_full_linearisation_low_frequency_is_rigid_arm(arm):
    # g = 0: below the shaft modes the linearised arm is (J(q0) + J_M) s^2 + (B + B_M) s.
    q0 = [0.0, math.pi / 2]
    a = replace(arm, g=0.0)
    sys = model.linearise(a, q0)
    s = 1e-3j
    G = sys(s)
    rigid = np.linalg.inv((model.inertia(a, q0) + np.diag(a.J_M)) * s ** 2
                          + np.diag(a.B + a.B_M) * s)
    np.testing.assert_allclose(G, rigid, rtol=1e-4)


def test_dynamics_rejects_mismatched_counts_and_steps_other_ones(arm):
    three = replace(arm, joints=arm.joints + arm.joints[:1])
    with pytest.raises(ValueError, match='one link per joint'):
        model.inertia(three, [0.0, 0.0])
    with pytest.raises(ValueError, match='two-link'):
        model.coefficients(three)
    # three links and three joints: the generic chain of dob_common.plant.arms
    three = replace(three, links=arm.links + arm.links[1:])
    assert model.inertia(three, [0.0, 0.0, 0.0]).shape == (3, 3)
