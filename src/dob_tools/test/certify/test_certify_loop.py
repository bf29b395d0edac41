"""The closed-loop pole count of certify against an independent linearisation of the loop.

Independent of :mod:`dob_tools.certify.loop`: the plant is the simulator's own one-period
step (:class:`dob_tools.identify.plants.ArmPlant`, RK4 on eq. (19)), the controller the
deployed :class:`dob_common.dob.DobBank` and the PD law of
:class:`dob_common.control_law.ControlLaw` (P on the link angle, D and the observer on the motor
velocity, the observer fed the previous torque), the measurements one tick late; the one-tick
map of the whole loop is differentiated by central differences and its eigenvalues counted.
"""

from dob_common import paper
from dob_common.dob import DobBank
from flexible_arm_sim.params import load_arm_params
import numpy as np
import pytest

from dob_tools.certify.loop import closed_loop, Controller, plant_jacobian, unstable_count
from dob_tools.identify.plants import ArmPlant

ARM = load_arm_params()
DT = 1e-3
KP, KD = (1200.0, 1800.0), (1000.0, 900.0)
JN, BN = (200.0, 130.0), (80.0, 80.0)
OPT = [paper.Q_OPT[j] for j in paper.JOINTS]
BIN = [paper.binomial_filter(3, 1, 2, paper.BINOMIAL_CUTOFF[j]) for j in paper.JOINTS]


def _tick_map_eigenvalues(filters, payload, q0, eps=1e-6, arm=ARM, gains=(KP, KD, JN, BN)):
    """Return the eigenvalues of the one-tick map of the loop, by central differences."""
    plant = ArmPlant(arm, payload)
    n = plant.n_joints
    tau0, x0 = plant.equilibrium(np.asarray(q0, dtype=float))
    bank = DobBank(filters, gains[2], gains[3], DT, d_limit=1e12)
    ns = bank.state.size
    kp, kd = np.array(gains[0]), np.array(gains[1])
    # loop state: plant deviation (4n), observer (ns), previous torque (n), last measurement (4n)
    sizes = (4 * n, ns, n, 4 * n)
    cuts = np.cumsum((0,) + sizes)

    def tick(s):
        dx, xo, tau_prev, meas = (s[cuts[i]:cuts[i + 1]] for i in range(4))
        bank._xu[:ns] = xo                       # the bank's stacked observer state
        q_m, qd_m = meas[:n], meas[3 * n:]       # measured one tick ago
        d_hat = bank.step(qd_m, tau_prev)
        tau = -kp * q_m - kd * qd_m + d_hat
        x_next = plant.step(x0 + dx, tau0 + tau, DT) - x0
        return np.concatenate([x_next, bank.state, tau, dx])

    N = cuts[-1]
    Phi = np.empty((N, N))
    for k in range(N):
        e = np.zeros(N)
        e[k] = eps
        Phi[:, k] = (tick(e) - tick(-e)) / (2 * eps)
    return np.linalg.eigvals(Phi)


def _certify_loop(filters, payload, q0):
    ctrl = Controller(paper.JOINTS, KP, KD, JN, BN, tuple(filters), DT, 1)
    return closed_loop(ctrl, *plant_jacobian(ARM, q0, payload))


@pytest.mark.parametrize('filters, payload, q0, expected', [
    (OPT, 20.0, (0.0, 0.0), 2),                   # the paper's optimal pair: a growing mode
    (BIN, 20.0, (0.0, 0.0), 0),                   # the paper's binomial pair: stable
    ([OPT[0], BIN[1]], 20.0, (0.0, 0.0), 0),      # optimal on joint 1 only: stable
    (OPT, 0.0, (0.0, np.pi / 2), 0),
    (BIN, 20.0, (1.0, 0.0), 2),                   # link 1 raised: gravity destabilises
])
def test_unstable_count_is_that_of_the_simulated_loop(filters, payload, q0, expected):
    eig = _tick_map_eigenvalues(filters, payload, q0)
    independent = int(np.count_nonzero(np.abs(eig) > 1.0 + 1e-9))
    loop = _certify_loop(filters, payload, q0)
    assert unstable_count(loop) == independent == expected
    # the slowest modes agree too (RK4 of the simulator vs. the exact ZOH of certify)
    mine = np.sort(np.abs(loop.eigenvalues()))[::-1][:4]
    np.testing.assert_allclose(mine, np.sort(np.abs(eig))[::-1][:4], atol=2e-6)


def test_the_growing_mode_of_the_optimal_pair_is_0_68_hz_50_s():
    eig = _tick_map_eigenvalues(OPT, 20.0, (0.0, 0.0))
    s = np.log(eig[np.abs(eig) > 1.0]) / DT
    assert s.size == 2
    assert abs(s[0].imag) / (2 * np.pi) == pytest.approx(0.68, abs=0.01)
    assert 1.0 / s[0].real == pytest.approx(50.0, rel=0.1)


def test_input_sensitivity_is_that_of_the_frequency_responses():
    # S_i = (I - K P)^-1 from the joint controllers K_j(z) of dob_tools.identify.truth and the
    # ZOH plant with its one-tick measurement delay, evaluated as frequency responses
    from scipy import signal

    from dob_tools.certify.loop import input_sensitivity
    from dob_tools.identify.truth import joint_controller_response
    w = np.array([0.3, 4.3, 25.0, 700.0])
    z = np.exp(1j * w * DT)
    A, B = plant_jacobian(ARM, (0.0, np.pi / 4), 20.0)
    Ad, Bd, _, _, _ = signal.cont2discrete((A, B, np.eye(8), np.zeros((8, 2))), DT)
    rows = [0, 1, 6, 7]                                  # q1, q2, qd_M1, qd_M2
    P = np.array([np.linalg.solve(zk * np.eye(8) - Ad, Bd)[rows] / zk for zk in z])
    K = np.zeros((w.size, 2, 4), dtype=complex)
    for j in range(2):
        kj = joint_controller_response(KP[j], KD[j], BIN[j], JN[j], BN[j], DT, z)
        K[:, j, j], K[:, j, 2 + j] = kj[:, 0], kj[:, 1]
    expected = np.linalg.inv(np.eye(2) - K @ P)
    S = input_sensitivity(_certify_loop(BIN, 20.0, (0.0, np.pi / 4)), w)
    np.testing.assert_allclose(S, expected, rtol=1e-6, atol=1e-9)


THREE_LINKS = """\
gravity: 9.8
links:
  - {length: 1.0, com: 0.5, mass: 50.0, inertia_com: 10.0, rotor_mass: 5.0}
  - {length: 1.0, com: 0.5, mass: 30.0, inertia_com: 5.0, rotor_mass: 5.0}
  - {length: 0.5, com: 0.25, mass: 10.0, inertia_com: 1.0}
joints:
  - {name: j1, K_f: 12000.0, B: 40.0, B_M: 40.0, J_M: 100.0, J_n: 200.0}
  - {name: j2, K_f: 12000.0, B: 40.0, B_M: 40.0, J_M: 100.0, J_n: 130.0}
  - {name: j3, K_f: 12000.0, B: 40.0, B_M: 40.0, J_M: 50.0, J_n: 60.0}
"""


@pytest.mark.parametrize('kp3, payload, q0, expected', [
    (600.0, 5.0, (0.0, 1.0, 0.0), 0),
    (600.0, 30.0, (1.2, 0.0, 0.0), 2),
    (20.0, 0.0, (0.0, 0.0, 0.3), 0),
])
def test_three_joints(tmp_path, kp3, payload, q0, expected):
    # nothing is two-joint only: a three-link serial arm, the third joint's own gains
    path = tmp_path / 'arm3.yaml'
    path.write_text(THREE_LINKS)
    arm = load_arm_params(path)
    gains = ((1200.0, 1800.0, kp3), (1000.0, 900.0, 400.0), (200.0, 130.0, 60.0),
             (80.0, 80.0, 80.0))
    filters = tuple(BIN) + (BIN[1],)
    eig = _tick_map_eigenvalues(filters, payload, q0, arm=arm, gains=gains)
    ctrl = Controller(('j1', 'j2', 'j3'), *gains, filters, DT, 1)
    loop = closed_loop(ctrl, *plant_jacobian(arm, q0, payload))
    assert unstable_count(loop) == int(np.count_nonzero(np.abs(eig) > 1.0 + 1e-9)) == expected
    np.testing.assert_allclose(np.sort(np.abs(loop.eigenvalues()))[::-1][:4],
                               np.sort(np.abs(eig))[::-1][:4], atol=2e-6)


def test_gains_inside_the_disk_keep_the_loop_stable():
    # alpha guarantees stability for every input gain pair in [(2 - a)/(2 + a), (2 + a)/(2 - a)]
    # (Seiler, Packard & Gahinet 2020); PD + binomial at 20 kg, q2 = 0: the gains are applied
    # to the plant inputs, the loop recounted; halving a gain (outside the disk) breaks it
    from dob_tools.certify.disk import disk_gain_phase
    from dob_tools.certify.model_form import certify_condition
    ctrl = Controller(paper.JOINTS, KP, KD, JN, BN, tuple(BIN), DT, 1)
    row = certify_condition(ctrl, ARM, 20.0, (0.0, 0.0))
    lo, hi, _ = disk_gain_phase(row['alpha'])
    A, B = plant_jacobian(ARM, (0.0, 0.0), 20.0)
    for f1 in np.linspace(lo, hi, 5):
        for f2 in np.linspace(lo, hi, 5):
            assert unstable_count(closed_loop(ctrl, A, B @ np.diag([f1, f2]))) == 0
    assert unstable_count(closed_loop(ctrl, A, B @ np.diag([0.5, lo]))) > 0
