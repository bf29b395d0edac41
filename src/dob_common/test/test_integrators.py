"""Tests of dob_common.plant.integrators: agreement, convergence order, substep choice."""

from dataclasses import replace
import math

import numpy as np
import pytest

from dob_common.plant import model
from dob_common.plant.integrators import ArmStepper, DEFAULT_SUBSTEPS, rk4_step

DT = 1e-3                              # 1 kHz control period [s]
KP = np.array([1200.0, 1800.0])        # Table B-I
KD = np.array([1000.0, 900.0])         # Table B-I


@pytest.fixture(scope='module')
def arm():
    return model.paper_arm()


def pd_run(arm, substeps, t_end=3.0):
    """Motor PD of Table B-I, 1 N m link-side step on both joints at t = 0.5 s."""
    stepper = ArmStepper(arm, substeps)
    q_ref = np.array([0.0, math.pi / 2])
    x = model.pack_state(q_ref)
    out = np.empty((int(round(t_end / DT)), 2))
    for k in range(out.shape[0]):
        t = k * DT
        tau = KP * (q_ref - x[:2]) - KD * x[6:8]
        x = stepper.step(x, tau, DT, tau_link=np.ones(2) if t >= 0.5 else np.zeros(2))
        out[k] = x[:2]
    return out


def test_fast_stepper_matches_reference_dynamics(arm):
    a = model.with_payload(arm, 3.0)
    rng = np.random.default_rng(5)
    for substeps in (1, 3):
        stepper = ArmStepper(a, substeps)
        for _ in range(10):
            x = rng.uniform(-1.0, 1.0, 8)
            u, el, em = rng.uniform(-100.0, 100.0, (3, 2))
            ref = rk4_step(lambda z: model.dynamics(a, z, u, el, em), x, DT, substeps)
            np.testing.assert_allclose(stepper.step(x, u, DT, el, em), ref, rtol=1e-12,
                                       atol=1e-13)


def test_rk4_is_fourth_order_on_harmonic_oscillator():
    # x'' = -x, exact cos t: error ratio for halved steps ~ 16.
    f = lambda z: np.array([z[1], -z[0]])  # noqa: E731
    errs = [abs(rk4_step(f, [1.0, 0.0], 1.0, n)[0] - math.cos(1.0)) for n in (10, 20)]
    assert 14.0 < errs[0] / errs[1] < 18.0


def test_substep_choice_converged(arm):
    # Halving the step (N -> 2N) changes the closed-loop response by < 1e-7 rad.
    runs = {n: pd_run(arm, n) for n in (DEFAULT_SUBSTEPS, 2 * DEFAULT_SUBSTEPS)}
    assert np.max(np.abs(runs[DEFAULT_SUBSTEPS] - runs[2 * DEFAULT_SUBSTEPS])) < 1e-7
    # the response is not trivial: the disturbance and gravity move the arm
    assert np.ptp(runs[DEFAULT_SUBSTEPS][:, 0]) > 0.1


def test_convergence_order_of_closed_loop(arm):
    r1, r2, r4 = (pd_run(arm, n, t_end=1.0) for n in (1, 2, 4))
    ratio = np.max(np.abs(r1 - r2)) / np.max(np.abs(r2 - r4))
    assert 10.0 < ratio < 22.0


def test_small_input_response_matches_linearisation(arm):
    # Small motor-torque step about the gravity equilibrium: nonlinear RK4 vs linear model.
    import control
    q0 = [0.0, math.pi / 2]
    tau0, x = model.equilibrium_for_posture(arm, q0)
    sys = model.linearise(arm, q0)
    du = np.array([0.5, -0.3])
    stepper = ArmStepper(arm)
    n = 300
    q = np.empty((n + 1, 2))
    q[0] = x[:2]
    for k in range(n):
        x = stepper.step(x, tau0 + du, DT)
        q[k + 1] = x[:2]
    t = np.arange(n + 1) * DT
    resp = control.forced_response(sys, t, np.tile(du[:, None], (1, n + 1)))
    lin = resp.outputs.T
    dq = q - np.asarray(q0)
    assert np.max(np.abs(dq)) > 1e-4
    assert np.max(np.abs(dq - lin)) < 1e-3 * np.max(np.abs(dq))


def test_energy_drift_shrinks_with_step(arm):
    a = replace(arm, joints=tuple(replace(j, B=0.0, B_M=0.0) for j in arm.joints))
    x0 = model.pack_state([0.2, 1.0], [0.5, -0.3], [0.25, 0.95], [0.0, 0.4])
    e0 = model.total_energy(a, x0)
    drifts = []
    for n in (1, 2):
        stepper, x = ArmStepper(a, n), x0
        for _ in range(1000):
            x = stepper.step(x, [0.0, 0.0], 4 * DT)
        drifts.append(abs(model.total_energy(a, x) - e0))
    assert drifts[1] < drifts[0] / 8.0


def test_invalid_substeps(arm):
    with pytest.raises(ValueError):
        ArmStepper(arm, 0)
