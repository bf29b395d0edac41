r"""The PD + DOB control law of ``n`` flexible joints (Yun & Su 2014, Fig. 2, App. B).

:math:`\tau^{cmd} = K_p (r - q) + K_d (\dot r - \dot q_M)` plus the estimate of the observer
bank (:class:`dob_common.dob.DobBank`), saturated; one :meth:`ControlLaw.update` per tick.
"""

# control_law.py - ControlLaw (PD + DOB), its per-tick Diagnostics and pd_torque.

import typing

import numpy as np

from dob_common.dob import as_filter, CHOSEN_DOB_VELOCITY, CHOSEN_PD_VELOCITY, joint_vector

__all__ = ['ControlLaw', 'Diagnostics', 'pd_torque']


def pd_torque(kp, kd, error, error_rate):
    r"""Return the PD command :math:`\tau^{cmd} = K_p e + K_d \dot e` (App. B), arrays [N m]."""
    return kp * error + kd * error_rate


class Diagnostics(typing.NamedTuple):
    """Per-tick values of :meth:`ControlLaw.update`, arrays of length ``n_joints``."""

    reference: np.ndarray       #: r [rad]
    reference_rate: np.ndarray  #: r_dot [rad/s]
    error: np.ndarray           #: r - q [rad]
    tau_pd: np.ndarray          #: PD command [N m]
    d_hat: np.ndarray           #: estimate added to the command (0 when the DOB is off) [N m]
    d_estimate: np.ndarray      #: saturated observer output, also while off [N m]
    tau_total: np.ndarray       #: saturated total torque sent to the motor [N m]
    excitation: np.ndarray = None   #: identification excitation in tau_total (None: off) [N m]


class ControlLaw:
    """PD + DOB control law of ``n`` flexible joints, one :meth:`update` per tick.

    Parameters
    ----------
    kp, kd : array_like
        PD gains per joint [N m/rad], [N m s/rad].
    dob : DobBank
        The observers (sets the joint count).
    reference : dob_common.signals.reference.Reference
        Reference generator.
    torque_limit : array_like, float > 0
        ``|tau_total| <= torque_limit`` [N m].
    dob_enabled : bool
        Add ``d_hat`` to the command.
    pd_velocity, dob_velocity : {'motor', 'link'}
        Velocity used by the D term and by the observer. Default: motor velocity for both,
        the only choice that is stable over the whole inertia range with the paper's
        gains (see :mod:`dob_tools.loop_analysis`). The P term always uses the link
        angle ``q``.

    Notes
    -----
    DOB on/off: while off the observer keeps running on the applied torque (so it stays
    a valid estimate of the torque the PD is fighting) but ``d_hat = 0`` is added. Switching
    on is bumpless: the observer is re-initialised so its output for the current inputs is
    0, and the estimate then grows with the filter's own dynamics. Switching off drops the
    estimate at once (the safe direction).

    Filter swaps requested with :meth:`request_swap` (from any thread) are applied at the
    start of the next :meth:`update` with that tick's inputs (bumpless, see
    :meth:`DobBank.swap`).

    """

    def __init__(self, kp, kd, dob, reference, torque_limit, dob_enabled=True,
                 pd_velocity=CHOSEN_PD_VELOCITY, dob_velocity=CHOSEN_DOB_VELOCITY,
                 excitation=None):
        n = dob.n_joints
        if reference.n_joints != n:
            raise ValueError(f'reference has {reference.n_joints} joints, DOB has {n}')
        for name, val in (('pd_velocity', pd_velocity), ('dob_velocity', dob_velocity)):
            if val not in ('motor', 'link'):
                raise ValueError(f"{name} must be 'motor' or 'link', got {val!r}")
        self.n_joints = n
        self.dob = dob
        self.reference = reference
        self.kp = joint_vector(kp, n, 'kp')
        self.kd = joint_vector(kd, n, 'kd')
        self.torque_limit = joint_vector(torque_limit, n, 'torque_limit')
        if np.any(self.torque_limit <= 0.0):
            raise ValueError('torque_limit must be > 0')
        self.pd_velocity = pd_velocity
        self.dob_velocity = dob_velocity
        self.dob_enabled = bool(dob_enabled)
        self._pending_enable = None
        self._pending_swap = None
        self.tau_applied = np.zeros(n)
        self.set_excitation(excitation)

    def set_excitation(self, excitation):
        """Set the identification excitation (``dob_common.signals.excitation``; None: off).

        Its value at the law's time ``t`` is added to the motor torque before the
        saturation (the observer sees it as applied torque, so it does not fight it).
        """
        if excitation is not None and excitation.n_joints != self.n_joints:
            raise ValueError(f'excitation has {excitation.n_joints} joints, not {self.n_joints}')
        self.excitation = excitation

    def set_gains(self, kp, kd):
        """Replace the PD gains (taken from the next tick)."""
        self.kp = joint_vector(kp, self.n_joints, 'kp')
        self.kd = joint_vector(kd, self.n_joints, 'kd')

    def set_reference(self, reference):
        """Replace the reference generator (same joint count)."""
        if reference.n_joints != self.n_joints:
            raise ValueError(f'reference has {reference.n_joints} joints, not {self.n_joints}')
        self.reference = reference

    def set_dob_enabled(self, enabled):
        """Switch the DOB on or off at the next tick (switching on is bumpless)."""
        self._pending_enable = bool(enabled)

    def request_swap(self, filters, j_n=None, b_n=None):
        """Swap filters / nominal model at the start of the next tick (bumpless).

        Validates by building the filters now (raises ``ValueError`` on bad input).

        """
        filters = tuple(as_filter(f) for f in filters)
        if len(filters) != self.n_joints:
            raise ValueError(f'{len(filters)} filters given for {self.n_joints} joints')
        self._pending_swap = (filters, j_n, b_n)

    def reset(self):
        """Zero the observer and the remembered applied torque."""
        self.dob.reset()
        self.tau_applied = np.zeros(self.n_joints)

    def update(self, t, q, qd, q_m, qd_m, tau_applied_prev=None):
        """Compute one tick; return ``(tau_total, Diagnostics)``.

        Parameters
        ----------
        t : float
            Time [s] for the reference.
        q, qd : ndarray, shape (n_joints,)
            Link angle [rad] and velocity [rad/s].
        q_m, qd_m : ndarray, shape (n_joints,)
            Motor angle [rad] and velocity [rad/s] (referred to the joint side).
        tau_applied_prev : ndarray, optional
            Torque actually applied last cycle if the hardware reports it; default the
            ``tau_total`` this law returned last tick.

        Returns
        -------
        tau_total : ndarray
            Saturated torque command [N m].
        diagnostics : Diagnostics

        Raises
        ------
        ValueError
            A non-finite measurement; the state is left untouched.

        """
        if not np.isfinite(np.sum(q) + np.sum(qd) + np.sum(qd_m) + np.sum(q_m)):
            raise ValueError('non-finite measurement')
        tau_prev = self.tau_applied if tau_applied_prev is None else tau_applied_prev
        omega = qd_m if self.dob_velocity == 'motor' else qd
        if self._pending_swap is not None:
            filters, j_n, b_n = self._pending_swap
            self._pending_swap = None
            self.dob.swap(filters, omega, tau_prev, j_n, b_n)
        if self._pending_enable is not None:
            enable, self._pending_enable = self._pending_enable, None
            if enable and not self.dob_enabled:
                self.dob.initialise(omega, tau_prev, np.zeros(self.n_joints))
            self.dob_enabled = enable
        r, r_dot = self.reference.evaluate(t)
        error = r - q
        v_pd = qd_m if self.pd_velocity == 'motor' else qd
        tau_pd = self.kp * error + self.kd * (r_dot - v_pd)
        d_est = self.dob.step(omega, tau_prev)
        d_hat = d_est if self.dob_enabled else np.zeros(self.n_joints)
        lim = self.torque_limit
        if self.excitation is None:
            tau = np.clip(tau_pd + d_hat, -lim, lim)
            exc = None
        else:
            exc = self.excitation.evaluate(t)
            tau = np.clip(tau_pd + d_hat + exc, -lim, lim)
        self.tau_applied = tau
        return tau, Diagnostics(r, r_dot, error, tau_pd, d_hat, d_est, tau, exc)
