"""Tests of dob_common.dob: observer bank, bumpless swap, anti-windup, closed loops."""

import numpy as np
import pytest
import scipy.linalg

from dob_common import paper
from dob_common.control_law import ControlLaw, pd_torque
from dob_common.dob import DobBank
from dob_common.qfilter import discretise, QFilter
from dob_common.signals.reference import JointReference, Reference

DT = 1e-3
# The paper's filters, eqs. (25)/(26), and the binomial filters of the same a_2 (wc = a_2/3).
OPT = tuple(QFilter(*paper.Q_OPT[j], name=j) for j in paper.JOINTS)
BIN = tuple(QFilter(*paper.binomial_filter(3, 1, 2, paper.BINOMIAL_CUTOFF[j]), name=j)
            for j in paper.JOINTS)
# Paper joints (Tables B-I, C-I), cycled to make n-joint arms.
J_N = (200.0, 130.0)
KP = (1200.0, 1800.0)
KD = (1000.0, 900.0)
B_N = 80.0


def _cycle(seq, n):
    return [seq[i % len(seq)] for i in range(n)]


def _bank(n, filters=OPT, d_limit=1e4):
    return DobBank(_cycle(filters, n), _cycle(J_N, n), B_N, DT, d_limit)


def _law(n, dob_enabled=True, torque_limit=1e5, d_limit=1e4, ref=None):
    ref = ref or Reference([JointReference('hold')] * n)
    return ControlLaw(_cycle(KP, n), _cycle(KD, n), _bank(n, d_limit=d_limit), ref,
                      torque_limit, dob_enabled=dob_enabled)


class RigidPlant:
    """Simulate P_n = 1/(J_n s^2 + B_n s) per joint: exact ZOH, net torque tau - d."""

    def __init__(self, j_n, b_n, dt):
        self.Ad, self.Bd = [], []
        for jn in j_n:
            M = np.zeros((3, 3))
            M[0, 1] = 1.0
            M[1, 1] = -b_n / jn
            M[1, 2] = 1.0 / jn
            E = scipy.linalg.expm(M * dt)
            self.Ad.append(E[:2, :2])
            self.Bd.append(E[:2, 2])
        self.Ad, self.Bd = np.array(self.Ad), np.array(self.Bd)
        self.x = np.zeros((len(j_n), 2))

    def step(self, tau_net):
        self.x = np.einsum('jab,jb->ja', self.Ad, self.x) + self.Bd * tau_net[:, None]
        return self.x[:, 0].copy(), self.x[:, 1].copy()


def _run(law, plant, n_steps, disturbance, t0=0.0):
    """Run the closed loop with ``disturbance(t) -> array``; return q and diagnostics."""
    q, qd = plant.x[:, 0].copy(), plant.x[:, 1].copy()
    qs, diags = [], []
    for k in range(n_steps):
        t = t0 + k * DT
        tau, diag = law.update(t, q, qd, q, qd)
        q, qd = plant.step(tau - disturbance(t))
        qs.append(q)
        diags.append(diag)
    return np.array(qs), diags


class TestDobBank:

    @pytest.mark.parametrize('n', [1, 2, 6])
    def test_vectorised_bank_equals_per_joint_filters(self, n):
        bank = _bank(n)
        blocks = [discretise(f, None, DT, jn, B_N)
                  for f, jn in zip(_cycle(OPT, n), _cycle(J_N, n))]
        xs = [np.zeros(b[0].shape[0]) for b in blocks]
        rng = np.random.default_rng(0)
        for _ in range(200):
            omega, tau = rng.normal(size=n), 100.0 * rng.normal(size=n)
            d = bank.step(omega, tau)
            assert d.shape == (n,)
            for i, (A, B, C, D) in enumerate(blocks):
                u = np.array([omega[i], tau[i]])
                assert d[i] == pytest.approx(float(C[0] @ xs[i] + D[0] @ u), rel=1e-9,
                                             abs=1e-9)
                xs[i] = A @ xs[i] + B @ u

    def test_estimate_is_saturated_at_d_limit(self):
        bank = DobBank(OPT, J_N, B_N, DT, d_limit=[5.0, 7.0])
        for _ in range(3000):
            d = bank.step(np.zeros(2), np.array([100.0, -100.0]))
        np.testing.assert_allclose(d, [5.0, -7.0])
        assert bank.d_raw[0] > 90.0 and bank.d_raw[1] < -90.0

    def test_reset_zeroes_state(self):
        bank = _bank(2)
        bank.step(np.ones(2), np.ones(2))
        bank.reset()
        assert not np.any(bank.state)

    def test_rejects_wrong_lengths(self):
        with pytest.raises(ValueError, match='length 2'):
            DobBank(OPT, [1.0, 2.0, 3.0], B_N, DT, 10.0)
        with pytest.raises(ValueError, match='2 filters given for 3 joints'):
            _bank(3).swap(OPT, np.zeros(3), np.zeros(3))


class TestBumplessSwap:

    @pytest.mark.parametrize('n', [1, 2, 6])
    def test_swap_output_equals_old_output_at_switch_tick(self, n):
        # Claim (d): d_hat is continuous when Q_opt -> Q_b replaces the filter at tick k.
        bank, ref_bank = _bank(n), _bank(n)
        rng = np.random.default_rng(1)
        t = np.arange(3000) * DT
        omega = np.sin(np.outer(t, 1.0 + np.arange(n)))          # moving joints
        tau = 300.0 * np.cos(np.outer(t, 0.5 + np.arange(n))) + rng.normal(size=n)
        d = []
        for k in range(len(t)):
            if k == 1500:
                bank.swap(_cycle(BIN, n), omega[k], tau[k])
            d.append(bank.step(omega[k], tau[k]))
            if k == 1500:
                d_old = ref_bank.step(omega[k], tau[k])
            elif k < 1500:
                ref_bank.step(omega[k], tau[k])
        d = np.array(d)
        np.testing.assert_allclose(d[1500], d_old, rtol=1e-9, atol=1e-9)
        # No jump: the change across the switch is as small as the neighbouring changes.
        jump = np.abs(d[1500] - d[1499])
        typical = np.max(np.abs(np.diff(d[1490:1500], axis=0)), axis=0)
        assert np.all(jump <= 3.0 * typical + 1e-9)
        assert [f.structure for f in bank.filters] == [(3, 1, 2)] * n
        assert bank.filters == tuple(_cycle(BIN, n))

    def test_swap_from_zero_state_would_jump(self):
        # Contrast: a fresh bank (zero state) at the switch gives a different output.
        bank = _bank(2)
        omega, tau = np.array([0.3, -0.2]), np.array([250.0, 100.0])
        for _ in range(2000):
            bank.step(omega, tau)
        before = bank.output(omega, tau).copy()
        fresh = DobBank(BIN, J_N, B_N, DT, 1e4).output(omega, tau)
        assert np.max(np.abs(fresh - before)) > 10.0
        bank.swap(BIN, omega, tau)
        np.testing.assert_allclose(bank.output(omega, tau), before, rtol=1e-9)

    def test_unchanged_joints_keep_their_state(self):
        bank = _bank(2)
        for k in range(500):
            bank.step(np.array([0.1, 0.2]), np.array([10.0, 20.0 * k]))
        x0 = bank.state
        bank.swap([OPT[0], BIN[1]], np.array([0.1, 0.2]), np.array([10.0, 0.0]))
        np.testing.assert_array_equal(bank.state[:3], x0[:3])

    def test_swap_of_nominal_model_is_bumpless(self):
        bank = _bank(2)
        omega, tau = np.array([0.5, -0.1]), np.array([50.0, 80.0])
        for _ in range(700):
            bank.step(omega, tau)
        before = bank.output(omega, tau).copy()
        bank.swap(OPT, omega, tau, j_n=[250.0, 100.0], b_n=[60.0, 90.0])
        np.testing.assert_allclose(bank.output(omega, tau), before, rtol=1e-9)
        np.testing.assert_allclose(bank.j_n, [250.0, 100.0])

    def test_control_law_request_swap_keeps_torque_continuous(self):
        n = 2
        law = _law(n, ref=Reference.sine(n))
        plant = RigidPlant(_cycle(J_N, n), B_N, DT)
        _, d1 = _run(law, plant, 3000, lambda t: np.full(n, 50.0))
        law.request_swap(_cycle(BIN, n))
        _, d2 = _run(law, plant, 100, lambda t: np.full(n, 50.0), t0=3.0)
        d_hat = np.array([d.d_hat for d in d1[-5:] + d2[:5]])
        steps = np.abs(np.diff(d_hat, axis=0))
        assert steps[4].max() <= 3.0 * steps[:4].max() + 1e-9
        assert law.dob.filters == tuple(BIN)


@pytest.mark.slow
class TestControlLaw:

    @pytest.mark.parametrize('n', [1, 2, 6])
    def test_constant_disturbance_gives_zero_steady_state_error(self, n):
        # Claim (b): nominal rigid plant, discrete DOB + PD, step disturbance -> e -> 0.
        d = np.linspace(50.0, 150.0, n)
        law = _law(n)
        q, _ = _run(law, RigidPlant(_cycle(J_N, n), B_N, DT), 30000,
                    lambda t: d * (t >= 0.5))
        assert np.max(np.abs(q[-1])) < 1e-6
        assert np.max(np.abs(q)) > 1e-3          # the disturbance did move the link
        # Without the DOB the PD alone keeps the offset d / K_p (sign: torque tau - d).
        law_off = _law(n, dob_enabled=False)
        q_off, _ = _run(law_off, RigidPlant(_cycle(J_N, n), B_N, DT), 30000,
                        lambda t: d * (t >= 0.5))
        np.testing.assert_allclose(q_off[-1], -d / np.array(_cycle(KP, n)), rtol=1e-3)

    def test_ramp_disturbance_is_rejected_too(self):
        # q = 2: 1 - Q has 3 zeros at s = 0, so even a ramp disturbance leaves no error.
        n = 2
        law = _law(n)
        q, _ = _run(law, RigidPlant(J_N, B_N, DT), 40000, lambda t: np.array([10.0, 5.0]) * t)
        assert np.max(np.abs(q[-1])) < 1e-5

    @pytest.mark.parametrize('n', [1, 2, 6])
    def test_saturation_does_not_wind_up(self, n):
        # A disturbance above the torque limit for 3 s, then gone. The observer, fed the
        # applied (saturated) torque, stays bounded and the loop recovers; the same bank
        # fed the unsaturated command winds up far beyond the disturbance.
        lim, d_big = 300.0, 450.0
        dist = (lambda t: np.full(n, d_big) * ((t >= 0.5) & (t < 3.5)))
        law = _law(n, torque_limit=lim, d_limit=1e6)
        q, diags = _run(law, RigidPlant(_cycle(J_N, n), B_N, DT), 20000, dist)
        d_raw = np.array([g.d_estimate for g in diags])
        assert np.max(np.abs(d_raw)) < 2.0 * d_big
        assert np.max(np.abs(q[-1])) < 1e-3

        bank = _bank(n, d_limit=1e6)
        plant = RigidPlant(_cycle(J_N, n), B_N, DT)
        qv, qdv = np.zeros(n), np.zeros(n)
        kp, kd = np.array(_cycle(KP, n)), np.array(_cycle(KD, n))
        tau_unsat = np.zeros(n)
        worst = 0.0
        for k in range(20000):
            dh = bank.step(qdv, tau_unsat)
            tau_unsat = pd_torque(kp, kd, -qv, -qdv) + dh
            worst = max(worst, float(np.max(np.abs(dh))))
            qv, qdv = plant.step(np.clip(tau_unsat, -lim, lim) - dist(k * DT))
        assert worst > 5.0 * d_big

    def test_enabling_dob_is_bumpless_and_then_removes_the_offset(self):
        n = 2
        d = np.array([100.0, 60.0])
        law = _law(n, dob_enabled=False)
        plant = RigidPlant(J_N, B_N, DT)
        _, d_off = _run(law, plant, 10000, lambda t: d)
        assert np.any(np.abs(d_off[-1].d_estimate) > 50.0)   # observer tracked while off
        law.set_dob_enabled(True)
        q, d_on = _run(law, plant, 30000, lambda t: d, t0=10.0)
        np.testing.assert_allclose(d_on[0].d_hat, 0.0, atol=1e-9)
        assert np.max(np.abs(d_on[1].d_hat)) < 1.0
        assert np.max(np.abs(q[-1])) < 1e-6

    def test_update_returns_diagnostics_consistent_with_the_law(self):
        n = 3
        law = _law(n, ref=Reference.sine(n), torque_limit=50.0)
        q, qd = np.full(n, 0.1), np.full(n, -0.2)
        q_m, qd_m = np.full(n, 0.12), np.full(n, -0.25)
        tau, g = law.update(1.0, q, qd, q_m, qd_m)
        np.testing.assert_allclose(g.reference, np.sin(0.4))
        np.testing.assert_allclose(g.error, np.sin(0.4) - 0.1)
        np.testing.assert_allclose(g.tau_pd, pd_torque(np.array(_cycle(KP, n)),
                                                       np.array(_cycle(KD, n)),
                                                       g.error, 0.4 * np.cos(0.4) + 0.25))
        np.testing.assert_allclose(tau, np.clip(g.tau_pd + g.d_hat, -50.0, 50.0))
        assert tau is g.tau_total

    def test_non_finite_measurement_is_refused_without_touching_state(self):
        law = _law(2)
        law.update(0.0, np.ones(2), np.ones(2), np.ones(2), np.ones(2))
        x = law.dob.state
        with pytest.raises(ValueError, match='non-finite'):
            law.update(0.001, np.array([np.nan, 0.0]), np.ones(2), np.ones(2), np.ones(2))
        np.testing.assert_array_equal(law.dob.state, x)
