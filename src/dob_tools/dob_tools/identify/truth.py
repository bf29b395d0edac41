# dob_tools/identify/truth.py - what the identification should find: the linearised loop
r"""The truth of an identification run: eq. (19) linearised, with the other joints' loops.

Derived independently of the estimator, from the model and the controller only:

- the plant: central-difference Jacobian of the plant's ``dynamics`` (eq. (19), gravity
  stiffness included) about the equilibrium at the posture and payload, discretised with a
  zero-order hold at the control period (the simulator holds the torque over a period);
- the sensor delay of ``d`` samples, :math:`z^{-d}` on every measured signal;
- every other joint ``j`` held by its own discrete loop as ``dob_controller`` runs it: P on
  the link angle, D on the motor velocity and the observer of
  :func:`dob_common.qfilter.discretise` fed the motor velocity and the torque applied in
  the previous cycle, :math:`u_j = K_j(z) [q_j, \omega_j]^T`,

.. math:: K_j = \frac{[-k_p,\; H_\omega(z) - k_d]}{1 - H_\tau(z) z^{-1}}

(``H_omega``, ``H_tau``: the observer's responses to its two inputs; PD alone when the DOB is
off). With joint ``i`` excited, ``u_i`` is the recorded torque and the other torques follow
their loops, so the frequency response the estimator must find is

.. math:: P_i(e^{j\omega T}) = \frac{y_i}{u_i}, \quad y = z^{-d} C (zI - A_d)^{-1} B_d\, u,
          \quad u = e_i u_i + F y,

``F`` the block-diagonal controller with row ``i`` zeroed. Eq. (20) is the single-joint
two-mass model with ``J = J_ii(q)``: no gravity stiffness, no coupling. :func:`eq20_difference`
says how far the truth is from it.
"""

from dob_common.plant.joint import flexible_joint_tf
from dob_common.plant.model import central_difference_jacobian
from dob_common.qfilter import discretise
import numpy as np
from scipy import optimize, signal

__all__ = ['jacobian', 'joint_controller_response', 'closed_loop_truth', 'truth_scalars',
           'eq20_response', 'eq20_difference']


def jacobian(plant, q0, eps=1e-6):
    """Return ``(A, B, tau0, x0)``: central-difference Jacobian of ``plant.dynamics`` at rest."""
    tau0, x0 = plant.equilibrium(np.asarray(q0, dtype=float))
    A, B = central_difference_jacobian(plant.dynamics, x0, tau0, eps)
    return A, B, tau0, x0


def _ss_resp(A, B, C, D, z):
    """Return the response ``C (zI - A)^-1 B + D`` at each ``z``, shape ``(len(z), p, m)``."""
    z = np.asarray(z, dtype=complex).reshape(-1)
    M = z[:, None, None] * np.eye(A.shape[0]) - A
    X = np.linalg.solve(M, np.broadcast_to(B, (z.size,) + B.shape))
    return C @ X + D


def joint_controller_response(kp, kd, q_filter, j_n, b_n, dt, z, dob_enabled=True):
    """Return ``K(z)`` of one joint, shape ``(len(z), 2)``: torque per ``(q, omega_M)``."""
    z = np.asarray(z)
    if not dob_enabled:
        return np.tile(np.array([-kp, -kd], dtype=complex), (z.size, 1))
    A, B, C, D = discretise(q_filter[0], q_filter[1], dt, j_n, b_n)
    H = _ss_resp(A, B, C, D, z)[:, 0, :]           # (omega, tau_prev) -> d_hat
    den = 1.0 - H[:, 1] / z
    return np.stack([-kp / den, (H[:, 0] - kd) / den], axis=1)


def closed_loop_truth(plant, q0, controller, w, dt=1e-3, delay_samples=0):
    """Return the truth responses of every joint excited in turn.

    Parameters
    ----------
    plant : ArmPlant or PendulumJointPlant
        Plant of :mod:`.plants`.
    q0 : array_like
        Posture [rad].
    controller : dict
        ``kp, kd, j_n, b_n`` (arrays per joint), ``filters`` (list of ``(num, den)``),
        ``dob_enabled`` (bool).
    w : array_like
        Frequencies [rad/s] (below Nyquist).
    dt : float
        Control period [s].
    delay_samples : int
        Measurement delay [samples].

    Returns
    -------
    dict
        ``{'w': w, 'motor_velocity': (n, len(w)), 'link_angle': (n, len(w))}``: torque of
        joint ``i`` to its measured motor velocity and link angle, the others in their loops.

    """
    w = np.asarray(w, dtype=float)
    A, B, _, _ = jacobian(plant, q0)
    n = plant.n_joints
    Ad, Bd, _, _, _ = signal.cont2discrete((A, B, np.eye(A.shape[0]), np.zeros((A.shape[0], n))),
                                           dt, method='zoh')
    z = np.exp(1j * w * dt)
    Px = _ss_resp(Ad, Bd, np.eye(A.shape[0]), np.zeros((A.shape[0], n)), z)   # (W, 4n, n)
    # measured (q_j, omega_M,j) of every joint
    rows = np.array([[j, 3 * n + j] for j in range(n)]).reshape(-1)
    Ym = Px[:, rows, :] * (z ** -int(delay_samples))[:, None, None]           # (W, 2n, n)
    K = np.zeros((w.size, n, 2 * n), dtype=complex)
    for j in range(n):
        K[:, j, 2 * j:2 * j + 2] = joint_controller_response(
            controller['kp'][j], controller['kd'][j], controller['filters'][j],
            controller['j_n'][j], controller['b_n'][j], dt, z,
            controller.get('dob_enabled', True))
    out_v = np.empty((n, w.size), dtype=complex)
    out_q = np.empty((n, w.size), dtype=complex)
    for i in range(n):
        F = K.copy()
        F[:, i, :] = 0.0
        e = np.zeros(n)
        e[i] = 1.0
        u = np.linalg.solve(np.eye(n) - F @ Ym, np.broadcast_to(e, (w.size, n))[..., None])
        y = (Ym @ u)[..., 0]
        out_q[i] = y[:, 2 * i] / u[:, i, 0]
        out_v[i] = y[:, 2 * i + 1] / u[:, i, 0]
    return {'w': w, 'motor_velocity': out_v, 'link_angle': out_q}


def truth_scalars(plant, q0, controller, dt=1e-3, delay_samples=0, w_range=(0.5, 300.0)):
    r"""Return the scalars the identification is checked against, per joint.

    ``J_total = J_M + J_ii(q0)`` (the low-frequency inertia seen by the motor with the other
    joints held), ``B_total = B + B_M``, ``k_g = dG_ii/dq_i`` (gravity stiffness), and
    ``w_res``: the frequency of the largest peak of the truth's motor-velocity response
    divided by its rigid-body part, :math:`|P_\omega| |J_{tot} s + B_{tot} + k_g/s|` (the
    shaft resonance as the identification sees it, other loops closed; the same definition
    as :func:`dob_tools.identify.fit.resonance`), found by a bounded scalar search around the
    peak of a dense grid.
    """
    n = plant.n_joints
    jl = plant.link_inertia(q0)
    kg = plant.gravity_stiffness(q0)
    grid = np.geomspace(max(w_range[0], 1.0), w_range[1], 3000)
    out = []
    for i in range(n):
        jp = plant.joints[i]
        J_tot, B_tot = jp.J_M + jl[i], jp.B + jp.B_M

        def flex(wv, i=i, J_tot=J_tot, B_tot=B_tot):
            wv = np.atleast_1d(wv)
            g = closed_loop_truth(plant, q0, controller, wv, dt,
                                  delay_samples)['motor_velocity'][i]
            s = 1j * wv
            return np.abs(g) * np.abs(J_tot * s + B_tot + kg[i] / s)
        mag = flex(grid)
        k = int(np.argmax(mag))
        lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
        res = optimize.minimize_scalar(lambda wv: -flex(wv)[0], bounds=(lo, hi),
                                       method='bounded', options={'xatol': 1e-6 * grid[k]})
        out.append({'J_total': float(J_tot), 'J_link': float(jl[i]),
                    'J_M': float(jp.J_M), 'B_total': float(B_tot),
                    'k_g': float(kg[i]), 'K_f': float(jp.K_f), 'w_res': float(res.x)})
    return out


def eq20_response(plant, q0, joint, w):
    """Return eq. (20) for ``joint`` with ``J = J_ii(q0)``: ``(link angle, motor velocity)``."""
    jp = plant.joints[joint]
    J = float(plant.link_inertia(q0)[joint])
    num, den = flexible_joint_tf(jp.K_f, jp.B, jp.B_M, jp.J_M, J)
    s = 1j * np.asarray(w, dtype=float)
    g_q = np.polyval(num, s) / np.polyval(den, s)
    # motor angle = q (J s^2 + B s + K_f) / K_f, eq. (19) link row
    g_v = s * g_q * (J * s ** 2 + jp.B * s + jp.K_f) / jp.K_f
    return g_q, g_v


def eq20_difference(plant, q0, truth, joint, w_lo=0.5, w_hi=None):
    """Return ``max |P_truth / P_eq20 - 1|`` (link angle and motor velocity) on a band."""
    w = truth['w']
    sel = (w >= w_lo) & (w <= (w_hi if w_hi is not None else w[-1]))
    g_q, g_v = eq20_response(plant, q0, joint, w[sel])
    # the truth includes the zero-order hold and the sensor delay: compare magnitudes
    rq = np.abs(truth['link_angle'][joint, sel]) / np.abs(g_q)
    rv = np.abs(truth['motor_velocity'][joint, sel]) / np.abs(g_v)
    iq, iv = int(np.argmax(np.abs(rq - 1))), int(np.argmax(np.abs(rv - 1)))
    return {'link_angle_max_rel': float(abs(rq[iq] - 1)), 'link_angle_w': float(w[sel][iq]),
            'motor_velocity_max_rel': float(abs(rv[iv] - 1)),
            'motor_velocity_w': float(w[sel][iv]),
            'low_frequency_ratio_link': float(rq[0])}


def open_loop_truth(plant, q0, w, dt=1e-3, delay_samples=0):
    """Return the open-loop truth matrices ``(motor velocity, link angle)``, ``(n, n, W)``.

    ZOH-discretised Jacobian of eq. (19) and the sensor delay, every torque an input (what
    :func:`dob_tools.identify.frf.estimate_mimo_frf` estimates).
    """
    w = np.asarray(w, dtype=float)
    A, B, _, _ = jacobian(plant, q0)
    n = plant.n_joints
    nx = A.shape[0]
    Ad, Bd, _, _, _ = signal.cont2discrete((A, B, np.eye(nx), np.zeros((nx, n))), dt,
                                           method='zoh')
    z = np.exp(1j * w * dt)
    Px = _ss_resp(Ad, Bd, np.eye(nx), np.zeros((nx, n)), z) * (z ** -int(delay_samples))[
        :, None, None]
    return (np.moveaxis(Px[:, 3 * n:, :], 0, -1), np.moveaxis(Px[:, :n, :], 0, -1))


def locked_resonance(J_link, J_M, K_f, k_g=0.0):
    """Return the shaft mode of one joint with the other joints locked [rad/s] (undamped).

    Two masses ``J_link`` and ``J_M`` on the shaft ``K_f``, the link also on the gravity
    spring ``k_g``: the larger root of ``J J_M w^4 - (J_M (K_f + k_g) + J K_f) w^2 + K_f k_g``.
    """
    a = J_link * J_M
    b = -(J_M * (K_f + k_g) + J_link * K_f)
    c = K_f * k_g
    roots = np.roots([a, b, c])
    return float(np.sqrt(np.max(roots.real)))
