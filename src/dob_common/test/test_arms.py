"""The arm-model interface: n-link chains against independent kinematics, and the fast path."""

from dataclasses import replace
import math

import numpy as np
import pytest

from dob_common.plant import model
from dob_common.plant.arms import arm_model, ArmModel, SerialArm, TwoLinkArm
from dob_common.plant.integrators import ArmStepper, rk4_step
from dob_common.plant.model import ArmParams, JointParams, LinkParams

DT = 1e-3


@pytest.fixture(scope='module')
def paper():
    return model.paper_arm()


def chain(n, payload=0.0, g=9.8):
    """Return an n-link arm of unequal links (every length, mass and inertia differs)."""
    links = tuple(LinkParams(length=1.0 - 0.15 * i, com=0.45 - 0.05 * i, mass=30.0 - 4.0 * i,
                             inertia_com=5.0 - 0.5 * i, rotor_mass=4.0 + i,
                             rotor_inertia=0.02 + 0.01 * i) for i in range(n))
    joints = tuple(JointParams(K_f=12000.0 - 1000.0 * i, B=40.0 - 3.0 * i, B_M=35.0 + i,
                               J_M=100.0 - 10.0 * i, J_n=150.0) for i in range(n))
    return ArmParams(links=links, joints=joints, g=g, payload=payload,
                     joint_names=tuple(f'j{i}' for i in range(n)))


def bodies(arm, q):
    """Independent kinematics: (mass, position, body inertia, absolute angle) of every body."""
    out, base, theta = [], np.zeros(2), 0.0
    links = arm.links
    for i, link in enumerate(links):
        theta += q[i]
        e = np.array([math.cos(theta), math.sin(theta)])
        out.append((link.mass, base + link.com * e, link.inertia_com, theta))
        base = base + link.length * e
        if i + 1 < len(links):   # rotor of the next motor at the tip, turning with this link
            out.append((links[i + 1].rotor_mass, base, links[i + 1].rotor_inertia, theta))
    out.append((arm.payload, base, 0.0, theta))
    return out


def inertia_from_kinematics(arm, q, eps=1e-7):
    """J(q) from T = sum m |v|^2 / 2 + I w^2 / 2, Jacobians by central differences."""
    n = len(q)
    J = np.zeros((n, n))
    ref = bodies(arm, q)
    for b in range(len(ref)):
        Jv, Jw = np.zeros((2, n)), np.zeros(n)
        for k in range(n):
            dq = np.zeros(n)
            dq[k] = eps
            p, m = bodies(arm, q + dq)[b], bodies(arm, q - dq)[b]
            Jv[:, k] = (p[1] - m[1]) / (2 * eps)
            Jw[k] = (p[3] - m[3]) / (2 * eps)
        J += ref[b][0] * Jv.T @ Jv + ref[b][2] * np.outer(Jw, Jw)
    return J


def potential_from_kinematics(arm, q):
    return arm.g * sum(m * p[1] for m, p, _, _ in bodies(arm, q))


def christoffel(m, q, qd, eps=1e-6):
    n = len(q)
    dJ = [(m.inertia(q + dq) - m.inertia(q - dq)) / (2 * eps) for dq in np.eye(n) * eps]
    c = np.zeros(n)
    for i in range(n):
        for j in range(n):
            for k in range(n):
                c[i] += 0.5 * (dJ[k][i, j] + dJ[j][i, k] - dJ[i][j, k]) * qd[j] * qd[k]
    return c


ARMS = [('serial1', lambda: chain(1, 2.0)), ('serial3', lambda: chain(3, 1.5)),
        ('serial2', lambda: chain(2, 3.0)), ('two-link', lambda: chain(2, 3.0))]


@pytest.mark.parametrize('name, make', ARMS, ids=[a[0] for a in ARMS])
def test_rigid_terms_match_independent_kinematics(name, make):
    params = make()
    m = TwoLinkArm(params) if name == 'two-link' else SerialArm(params)
    n = m.n_joints
    rng = np.random.default_rng(11)
    for _ in range(10):
        q, qd = rng.uniform(-math.pi, math.pi, n), rng.uniform(-3.0, 3.0, n)
        J = m.inertia(q)
        np.testing.assert_allclose(J, inertia_from_kinematics(params, q), rtol=1e-7, atol=1e-7)
        assert np.array_equal(J, J.T) and np.min(np.linalg.eigvalsh(J)) > 0.0
        np.testing.assert_allclose(m.coriolis(q, qd), christoffel(m, q, qd), rtol=1e-6,
                                   atol=1e-6)
        grad = [(potential_from_kinematics(params, q + dq)
                 - potential_from_kinematics(params, q - dq)) / 2e-6 for dq in np.eye(n) * 1e-6]
        np.testing.assert_allclose(m.gravity(q), grad, rtol=1e-6, atol=1e-6)
        assert m.potential(q) == pytest.approx(potential_from_kinematics(params, q), abs=1e-9)
        jac = np.column_stack([(m.gravity(q + dq) - m.gravity(q - dq)) / 2e-6
                               for dq in np.eye(n) * 1e-6])
        np.testing.assert_allclose(m.gravity_jacobian(q), jac, rtol=1e-6, atol=1e-5)


def test_serial_chain_of_two_is_the_closed_form_of_app_a(paper):
    # the same equations written twice: generic chain vs App. A constants, to rounding
    for payload in (0.0, 7.5):
        p = model.with_payload(paper, payload)
        two, ser = TwoLinkArm(p), SerialArm(p)
        rng = np.random.default_rng(12)
        for _ in range(50):
            q, qd = rng.uniform(-math.pi, math.pi, (2, 2))
            np.testing.assert_allclose(ser.inertia(q), two.inertia(q), rtol=1e-14, atol=1e-12)
            np.testing.assert_allclose(ser.coriolis(q, qd), two.coriolis(q, qd), atol=1e-11)
            np.testing.assert_allclose(ser.gravity(q), two.gravity(q), atol=1e-11)
            np.testing.assert_allclose(ser.gravity_jacobian(q), two.gravity_jacobian(q),
                                       atol=1e-11)


def pd_trajectory(stepper, n, t_end, tau_motor=False):
    """Motor PD about the gravity hold at q_ref with a disturbance: the states at every step."""
    m = stepper.model
    q_ref = np.linspace(0.3, -0.4, n)
    hold, x = model.equilibrium_for_posture(m, q_ref)
    x = x + np.concatenate([0.2 * np.ones(n), np.zeros(3 * n)])
    out = []
    for k in range(int(round(t_end / DT))):
        tau = hold + 1500.0 * (q_ref - x[:n]) - 900.0 * x[3 * n:]
        ext = 4.0 * math.sin(9.0 * k * DT) * np.ones(n)
        x = stepper.step(x, tau, DT, *((None, ext) if tau_motor else (ext, None)))
        out.append(x)
    return np.array(out)


@pytest.mark.slow
@pytest.mark.parametrize('substeps', [1, 2])
def test_generic_path_steps_the_paper_arm_like_the_fast_path(paper, substeps):
    # the fast kernel of TwoLinkArm and RK4 over the SerialArm derivative, 2 s closed loop
    p = model.with_payload(paper, 2.0)
    fast = ArmStepper(TwoLinkArm(p), substeps)
    generic = ArmStepper(SerialArm(p), substeps)
    assert fast.step is not generic.step
    for motor_side in (False, True):
        a = pd_trajectory(fast, 2, 2.0, motor_side)
        b = pd_trajectory(generic, 2, 2.0, motor_side)
        assert np.ptp(a[:, 0]) > 0.1
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * np.max(np.abs(a)))


def test_fast_kernel_is_rk4_over_the_interface(paper):
    m = TwoLinkArm(model.with_payload(paper, 3.0))
    kernel = m.rk4_kernel(3)
    rng = np.random.default_rng(13)
    for _ in range(10):
        x = rng.uniform(-1.0, 1.0, 8)
        u, el, em = rng.uniform(-100.0, 100.0, (3, 2))
        ref = rk4_step(lambda z: m.derivative(z, u, el, em), x, DT, 3)
        np.testing.assert_allclose(kernel(x, u, DT, el, em), ref, rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize('n', [1, 3])
def test_other_joint_counts_conserve_energy_and_hold_equilibria(n):
    params = chain(n, 1.0)
    free = tuple(replace(j, B=0.0, B_M=0.0) for j in params.joints)
    frictionless = replace(params, joints=free)
    stepper = ArmStepper(frictionless)
    assert isinstance(stepper.model, SerialArm) and stepper.n_joints == n
    x = model.pack_state(np.linspace(0.2, 1.0, n), np.linspace(0.5, -0.3, n),
                         np.linspace(0.25, 0.9, n), np.linspace(0.0, 0.4, n))
    e0 = model.total_energy(frictionless, x)
    worst = 0.0
    for _ in range(500):
        x = stepper.step(x, np.zeros(n), DT)
        worst = max(worst, abs(model.total_energy(frictionless, x) - e0))
    assert worst / abs(e0) < 1e-8
    assert np.ptp(x) > 0.1
    # power balance along (19): dE/dt = input power - friction losses
    rng = np.random.default_rng(14)
    for _ in range(5):
        z = rng.uniform(-1.0, 1.0, 4 * n)
        u, el, em = rng.uniform(-50.0, 50.0, (3, n))
        f = model.dynamics(params, z, u, el, em)
        dE = (model.total_energy(params, z + 1e-6 * f)
              - model.total_energy(params, z - 1e-6 * f)) / 2e-6
        q, qd, q_M, qd_M = model.split_state(z)
        expected = (u + em) @ qd_M + el @ qd - params.B @ qd ** 2 - params.B_M @ qd_M ** 2
        assert dE == pytest.approx(expected, rel=1e-6, abs=1e-6)
    # rest at a posture under the equilibrium torque
    q = np.linspace(0.4, -0.7, n)
    tau, x = model.equilibrium_for_posture(params, q)
    np.testing.assert_allclose(model.dynamics(params, x, tau), 0.0, atol=1e-10)
    x_end = x
    for _ in range(300):
        x_end = ArmStepper(params).step(x_end, tau, DT)
    np.testing.assert_allclose(x_end, x, atol=1e-10)
    np.testing.assert_allclose(model.equilibrium_for_torque(params, tau, q_guess=q + 0.05), x,
                               atol=1e-9)


class Pendulum(ArmModel):
    """A one-link arm written by hand from the interface alone (no chain code)."""

    def __init__(self, params):
        super().__init__(params)
        link = params.links[0]
        self.j = (link.inertia_com + link.mass * link.com ** 2
                  + params.payload * link.length ** 2)
        self.w = params.g * (link.mass * link.com + params.payload * link.length)

    def inertia(self, q):
        return np.array([[self.j]])

    def coriolis(self, q, qd):
        return np.zeros(1)

    def gravity(self, q):
        return np.array([self.w * math.cos(q[0])])

    def gravity_jacobian(self, q):
        return np.array([[-self.w * math.sin(q[0])]])

    def potential(self, q):
        return self.w * math.sin(q[0])


def test_a_hand_written_one_link_model_steps_like_the_chain_of_one():
    params = chain(1, 4.0)
    pend, ser = Pendulum(params), SerialArm(params)
    a = pd_trajectory(ArmStepper(pend), 1, 1.0)
    b = pd_trajectory(ArmStepper(ser), 1, 1.0)
    assert np.ptp(a[:, 0]) > 0.05
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * np.max(np.abs(a)))
    # every helper of model.py takes a model too
    assert model.with_payload(pend, 1.0).j < pend.j
    assert model.total_energy(pend, a[-1]) == pytest.approx(model.total_energy(ser, a[-1]))


def test_arm_model_picks_the_closed_form_for_two_links(paper):
    assert type(arm_model(paper)) is TwoLinkArm and arm_model(paper) is arm_model(paper)
    assert type(arm_model(chain(3))) is SerialArm
    assert ArmStepper(paper).model.rk4_kernel(2) is not None
    assert SerialArm(chain(3)).rk4_kernel(2) is None
    one = chain(1)
    assert arm_model(one).joint_names == ('j0',)


def test_mismatched_or_empty_arms_are_refused(paper):
    with pytest.raises(ValueError, match='one link per joint'):
        arm_model(replace(paper, joints=paper.joints + paper.joints[:1]))
    with pytest.raises(ValueError, match='one link per joint'):
        SerialArm(replace(paper, links=(), joints=()))
    with pytest.raises(ValueError, match='two-link'):
        TwoLinkArm(chain(3))
    with pytest.raises(ValueError, match='8 entries'):
        SerialArm(chain(2)).derivative(np.zeros(12))
    with pytest.raises(ValueError, match='3 angles'):
        model.equilibrium_for_posture(chain(3), [0.0, 0.0])
    with pytest.raises(TypeError):
        ArmModel(paper)       # the interface alone is abstract
