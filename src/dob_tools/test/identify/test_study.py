"""The data bounds and the deployed-loop data certificate of :mod:`dob_tools.identify.study`.

Checked against independent computations on a family of eq. (20) flexible joints whose
responses are known in closed form: the bound of (11) is below ``||W_U T0||`` of a fitted
weight that bounds the family, the deployed-loop quantity ``M`` reduces to ``Delta T`` of (5)
for a rigid plant, and where the certificate holds the closed loop as deployed
(:func:`dob_tools.loop_analysis.closed_loop_matrix`) is stable.
"""

from dob_common.plant.joint import flexible_joint_tf, loop_tf
from dob_common.qfilter import QFilter
import numpy as np

from dob_tools.design._lti import freqresp
from dob_tools.identify import fit as F
from dob_tools.identify import study as S
from dob_tools.identify.frf import FRF
from dob_tools.loop_analysis import closed_loop_matrix, two_mass_ss

W = np.arange(0.5, 150.0, 1.0)           # odd-harmonic lines of the default multisine
JOINT = {'K_f': 12000.0, 'B': 40.0, 'B_M': 40.0, 'J_M': 100.0}
BIN = ([8.2, 22.413333333333334, 20.421037037037038],
       [1.0, 8.2, 22.413333333333334, 20.421037037037038])


def _idents(links, rigid=False):
    """Measured-like responses of a family: link angle and motor velocity per torque."""
    out = []
    s = 1j * W
    for J in links:
        if rigid:
            gq = 1.0 / ((JOINT['J_M'] + J) * s ** 2 + 80.0 * s)
            gv = s * gq
        else:
            gq = freqresp(*flexible_joint_tf(JOINT['K_f'], JOINT['B'], JOINT['B_M'],
                                             JOINT['J_M'], J), W)
            # motor angle = link angle (J s^2 + B s + K_f)/K_f (eq. (19), link row)
            gv = s * gq * (J * s ** 2 + JOINT['B'] * s + JOINT['K_f']) / JOINT['K_f']
        ones = np.ones(W.size)
        out.append({'fit': {'joints': [{'k_g': 0.0}]},
                    'siso': [{'link_angle': FRF(W, gq, ones, ones),
                              'motor_velocity': FRF(W, gv, ones, ones)}]})
    return out


def test_bound_of_11_is_below_any_bounding_weight():
    """||W_U T0|| of a W_U fitted above the family >= the data bound max |Delta T0|."""
    idents = _idents([30.0, 60.0, 120.0])
    J_n, B_n, kp, kd = 200.0, 80.0, 1200.0, 1000.0
    bound = S.paper_bound(idents, 0, J_n, B_n, kp, kd)
    w, d = S.measured_perturbations(idents, 0, J_n, B_n)
    env = np.max([np.abs(dq) for dq, _ in d.values()], axis=0)
    wu = F.fit_wu(w, env, order=4, margin=0.1)
    L = freqresp(*loop_tf(J_n, B_n, kp, kd), w)
    wu_t0 = np.abs(freqresp(*wu, w) * L / (1 + L))
    assert np.max(wu_t0) >= bound['peak'] > 1.0      # the paper arm's gains: (11) fails
    # independent: the largest |Delta T0| over the family on the lines
    dq = [freqresp(*flexible_joint_tf(JOINT['K_f'], JOINT['B'], JOINT['B_M'], JOINT['J_M'], J),
                   w) * (J_n * (1j * w) ** 2 + B_n * 1j * w) - 1 for J in (30.0, 60.0, 120.0)]
    assert np.isclose(bound['peak'], np.max(np.abs(np.array(dq) * L / (1 + L))))


def test_deployed_quantity_is_delta_t_for_a_rigid_plant():
    """Delta_q = Delta_v (rigid shaft): M of the deployed loop equals Delta T of (5)."""
    idents = _idents([30.0, 90.0], rigid=True)
    J_n, B_n, kp, kd = 200.0, 80.0, 1200.0, 1000.0
    cert = S.deployed_certificate(idents, 0, J_n, B_n, kp, kd, *BIN)
    w, d = S.measured_perturbations(idents, 0, J_n, B_n)
    L = freqresp(*loop_tf(J_n, B_n, kp, kd), w)
    T = (L + freqresp(*[np.asarray(a) for a in BIN], w)) / (1 + L)
    expected = max(float(np.max(np.abs(dq * T))) for dq, _ in d.values())
    assert np.isclose(cert['peak'], expected, rtol=1e-12)


def test_certificate_holds_only_where_the_deployed_loop_is_stable():
    """Where max |M| < 1 on the lines, the deployed closed loop of every member is stable."""
    links = [30.0, 60.0, 120.0]
    idents = _idents(links)
    J_n, B_n = 200.0, 80.0
    holds = 0
    for scale in (1.0, 0.3, 0.1, 0.05):
        kp, kd = 1200.0 * scale, 1000.0 * scale
        for q in (None, BIN):
            cert = S.deployed_certificate(idents, 0, J_n, B_n, kp, kd,
                                          *(q if q else (None, None)))
            if not cert['holds']:
                continue
            holds += 1
            qf = None if q is None else QFilter(list(q[0]), list(q[1]))
            for J in links:
                plant = two_mass_ss(J, JOINT['J_M'], JOINT['K_f'], JOINT['B'], JOINT['B_M'])
                A = closed_loop_matrix(plant, kp, kd, qf, J_n, B_n, 'motor', 'motor')
                assert np.max(np.linalg.eigvals(A).real) < 0.0, (scale, q, J)
    assert holds >= 1           # the test saw the certificate hold somewhere


def test_sweeps_and_subsets():
    """The nominal sweep, the gain sweep and the payload subsets return one entry each."""
    idents = _idents([30.0, 60.0, 120.0])
    sweep = S.nominal_sweep(idents, 0, 1200.0, 1000.0, 80.0, [150.0, 250.0])
    assert [j for j, _ in sweep] == [150.0, 250.0]
    gains = S.gain_scale_sweep(idents, 0, 200.0, 80.0, 1200.0, 1000.0, (1.0, 0.1))
    assert gains[0][1]['peak'] > gains[1][1]['peak']       # the bound scales with the gains
    subs = S.subset_bounds(idents, 0, 200.0, 80.0, 1200.0, 1000.0, [0.0, 10.0, 10.0])
    assert set(subs) == {(0.0,), (10.0,), (0.0, 10.0)}
    assert subs[(0.0, 10.0)]['peak'] == max(subs[(0.0,)]['peak'], subs[(10.0,)]['peak'])
