"""The multiloop disk margin of certify against independent mu computations.

- SLICOT's AB13MD (slycot.ab13md: the structured singular value upper bound, D and G scales);
- a brute force over the diagonal unitary matrices ``U`` of a 2 x 2 matrix ``M``:
  ``mu = max rho(M U)`` (exact for diagonal complex perturbations);
- python-control's ``disk_margins`` on the spinning-satellite loop (the MIMO example of
  Seiler, Packard & Gahinet 2020 and of the MathWorks documentation).
"""

import control
import numpy as np
import pytest
import slycot

from dob_tools.certify.disk import disk_gain_phase, disk_margin, dscale_bound, perron_bound

RNG = np.random.default_rng(7)


def _random(n, count):
    return RNG.normal(size=(count, n, n)) + 1j * RNG.normal(size=(count, n, n))


def _brute_force_mu(M, n_phi=20000):
    """Return ``mu`` of a 2 x 2 ``M`` over diagonal complex ``Delta`` by brute force.

    ``mu = max over diagonal unitary U of rho(M U)`` (Doyle 1982; exact for complex
    structures); with two channels ``U = diag(1, e^{j phi})`` up to a common phase.
    """
    phi = np.linspace(0.0, 2 * np.pi, n_phi, endpoint=False)
    MU = np.broadcast_to(M, (n_phi, 2, 2)).copy()
    MU[:, :, 1] *= np.exp(1j * phi)[:, None]
    return float(np.max(np.abs(np.linalg.eigvals(MU))))


@pytest.mark.parametrize('n', [2, 3, 4])
def test_dscale_bound_is_slicot_ab13md(n):
    for M in _random(n, 6):
        ref = slycot.ab13md(M, np.ones(n, dtype=int), 2 * np.ones(n, dtype=int))[0]
        mine, d = dscale_bound(M)
        assert mine == pytest.approx(ref, rel=2e-4)
        D = np.diag(d)
        assert np.linalg.norm(D @ M @ np.linalg.inv(D), 2) == pytest.approx(mine, rel=1e-12)
        assert perron_bound(M)[0] >= mine * (1 - 1e-9)       # the cheap bound is above


def test_dscale_bound_is_mu_of_two_channels_by_brute_force():
    for M in _random(2, 4):
        assert dscale_bound(M)[0] == pytest.approx(_brute_force_mu(M), rel=1e-5)


def test_diagonal_and_rank_one_cases():
    # diagonal M: mu = max |m_ii|, whatever the off-diagonal scaling could do
    M = np.diag([0.3 + 0.4j, -2.0])
    assert dscale_bound(M)[0] == pytest.approx(2.0, rel=1e-9)
    # rank one M = a b^T: mu = sum |a_i b_i| (sigma_max(M) = |a||b| is larger)
    a, b = np.array([1.0, 2.0j, -0.5]), np.array([0.5, 1.0, 3.0j])
    M = np.outer(a, b)
    assert dscale_bound(M)[0] == pytest.approx(np.sum(np.abs(a * b)), rel=1e-4)
    assert np.linalg.norm(M, 2) > 1.2 * np.sum(np.abs(a * b))


def test_spinning_satellite_is_python_control_disk_margins():
    a = 10.0
    P = control.ss([[0.0, a], [-a, 0.0]], np.eye(2), [[1.0, a], [-a, 1.0]], np.zeros((2, 2)))
    K = control.ss([], [], [], [[1.0, -2.0], [0.0, 1.0]])
    L_in = K * P                                    # the loop broken at the plant inputs
    w = np.geomspace(1e-1, 1e3, 1001)
    ref = control.disk_margins(L_in, w, skew=0.0)[0]

    S_in = control.feedback(control.ss([], [], [], np.eye(2)), L_in)   # (I + L_in)^-1

    def sens(wv):
        return np.moveaxis(S_in(1j * np.asarray(wv)), -1, 0)
    mine = disk_margin(sens, w)
    # certify refines between the grid lines: never larger than the lines-only value
    assert mine['alpha'] <= ref * (1 + 1e-6)
    assert mine['alpha'] == pytest.approx(ref, rel=1e-3)


def test_siso_disk_margin_is_the_balanced_sensitivity_peak():
    # L = 25 / (s^3 + 10 s^2 + 10 s + 10): alpha = 1 / max |S - T| / 2 = 1 / max |S - 1/2|
    L = control.tf([25.0], [1.0, 10.0, 10.0, 10.0])
    w = np.geomspace(1e-2, 1e2, 4001)
    S = 1.0 / (1.0 + L(1j * w))
    direct = 1.0 / np.max(np.abs(S - 0.5))
    mine = disk_margin(lambda wv: (1.0 / (1.0 + L(1j * np.asarray(wv))))[:, None, None], w)
    # certify refines between the grid lines: at most the lines-only value, and close to it
    assert direct * (1 - 1e-5) <= mine['alpha'] <= direct
    assert direct == pytest.approx(control.disk_margins(L, w, skew=0.0)[0], rel=1e-9)


def test_gain_and_phase_of_the_disk():
    lo, hi, pm = disk_gain_phase(0.15)
    assert lo * hi == pytest.approx(1.0)
    assert hi == pytest.approx(2.15 / 1.85)
    assert pm == pytest.approx(np.degrees(2 * np.arctan(0.075)))
