r"""Discrete disturbance observer bank and the PD + DOB control law (Yun & Su 2014, Sec. IV).

Per joint ``i`` (Fig. 2, eq. (18)):

.. math:: \hat\tau_{d,i} = Q_i\,\tau_{i} - Q_i\,(J_{n,i} s + B_{n,i})\,\omega_i, \quad
          \tau_i = \mathrm{sat}_{\tau_{max}}\big(\tau^{cmd}_i
          + \mathrm{sat}_{d_{max}}(\hat\tau_{d,i})\big),

with :math:`\tau^{cmd} = K_p (r - q) + K_d (\dot r - \dot q_M)`, the observer discretised
by Tustin at the control period and fed the torque applied in the previous cycle.
All joints run in one block-diagonal state space (one matrix-vector product per tick).

"""

# dob.py - DobBank (vectorised discrete DOB with bumpless swap) and ControlLaw (PD + DOB).

import collections
import functools
import typing

import numpy as np

from dob_common.qfilter import discretise, QFilter

__all__ = ['DobBank', 'ControlLaw', 'Diagnostics', 'pd_torque', 'prepare',
           'VELOCITY_SOURCES', 'CHOSEN_PD_VELOCITY', 'CHOSEN_DOB_VELOCITY']

#: Velocity signals the simulator publishes: link ``qd`` and motor ``qd_M``.
VELOCITY_SOURCES = ('link', 'motor')
#: Velocity fed to the D term: the only stable choice over the paper's inertia range, chosen
#: offline by ``dob_tools.loop_analysis.signal_choice_rows`` (README.md of the package,
#: "Feedback signals (eigenvalue evidence)").
CHOSEN_PD_VELOCITY = 'motor'
#: Velocity fed to the observer (chosen the same way).
CHOSEN_DOB_VELOCITY = 'motor'


def _vec(value, n, name):
    """Return ``value`` broadcast to a float array of length ``n`` (ValueError otherwise)."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f'{name} must have length {n} (one per joint), got shape {arr.shape}')
    if not np.all(np.isfinite(arr)):
        raise ValueError(f'{name} must be finite')
    return arr.copy()


@functools.lru_cache(maxsize=256)
def _discrete_block(f, dt, j_n, b_n, method):
    """Return the discrete observer of one joint (cached: a swap back costs no c2d)."""
    blocks = discretise(f, None, dt, j_n, b_n, method=method)
    for arr in blocks:
        arr.setflags(write=False)
    return blocks


def _make_plan(filters, j_n, b_n, dt, method):
    """Return ``(blocks, slices, M, ns, steady)`` of a bank (read-only arrays).

    ``steady[i] = (K, C, D, C.C)`` with ``K = (I - A)^-1 B``: the steady state of joint ``i``
    for a constant input ``u`` is ``K u`` (used by :meth:`DobBank.initialise`, so that a swap
    at a tick costs no linear solve).
    """
    n = len(filters)
    blocks = [_discrete_block(f, dt, jn, bn, method) for f, jn, bn in zip(filters, j_n, b_n)]
    slices = []
    start = 0
    for blk in blocks:
        slices.append(slice(start, start + blk[0].shape[0]))
        start += blk[0].shape[0]
    ns = start
    M = np.zeros((n + ns, ns + 2 * n))
    steady = []
    for i, ((A, B, C, D), sl) in enumerate(zip(blocks, slices)):
        rows = slice(n + sl.start, n + sl.stop)
        M[i, sl] = C[0]
        M[i, ns + i] = D[0, 0]
        M[i, ns + n + i] = D[0, 1]
        M[rows, sl] = A
        M[rows, ns + i] = B[:, 0]
        M[rows, ns + n + i] = B[:, 1]
        K = np.linalg.solve(np.eye(A.shape[0]) - A, B)
        c = C[0].copy()
        for arr in (K, c):
            arr.setflags(write=False)
        steady.append((K, c, D[0].copy(), float(c @ c)))
    M.setflags(write=False)
    return blocks, slices, M, ns, steady


_PLANS = collections.OrderedDict()     # (filters, j_n, b_n, dt, method) -> plan, oldest out
_PLANS_KEPT = 64


def _plan(filters, j_n, b_n, dt, method):
    """Return the plan of a bank (:func:`_make_plan`), cached: a swap back costs no c2d."""
    key = (filters, j_n, b_n, dt, method)
    plan = _PLANS.get(key)
    if plan is None:
        plan = _PLANS[key] = _make_plan(filters, j_n, b_n, dt, method)
        while len(_PLANS) > _PLANS_KEPT:
            _PLANS.popitem(last=False)
    else:
        _PLANS.move_to_end(key)
    return plan


def prepare(filters, j_n, b_n, dt, method='tustin'):
    """Discretise ``filters`` ahead of a swap (fills the cache the next swap reads).

    Called off the control path (the parameter callbacks) so that the swap at the next tick
    only assembles matrices. Returns ``(key, plan)``.
    """
    filters = tuple(_as_filter(f) for f in filters)
    n = len(filters)
    key = (filters, tuple(float(v) for v in np.broadcast_to(j_n, n)),
           tuple(float(v) for v in np.broadcast_to(b_n, n)), float(dt), method)
    return key, _plan(*key)


def _as_filter(f):
    """Return ``f`` as a :class:`QFilter` (accepts a ``(num, den)`` pair)."""
    return f if isinstance(f, QFilter) else QFilter(*f)


class DobBank:
    """Discrete disturbance observers of ``n`` joints, vectorised.

    Parameters
    ----------
    filters : sequence of QFilter or (num, den)
        One Q-filter per joint; the joint count is ``len(filters)``.
    j_n : array_like, float > 0
        Nominal inertias :math:`J_n` [kg m^2] (scalar broadcast).
    b_n : array_like, float >= 0
        Nominal damping :math:`B_n` [N m s/rad].
    dt : float > 0
        Control period [s].
    d_limit : array_like, float >= 0
        Saturation of the estimate, ``|d_hat| <= d_limit`` [N m].
    method : str
        Discretisation rule, see :func:`dob_common.qfilter.discretise`.

    Notes
    -----
    Inputs at tick ``k`` are ``omega_k`` and ``tau_{k-1}``, the torque applied (after
    saturation) in the previous cycle. Because the observer only sees applied torque,
    saturating the command or the estimate cannot wind it up. The state is stored as
    ``xu = (x, omega, tau)`` and ``M = [[C, D], [A, B]]`` so one tick is ``M @ xu``.

    References
    ----------
    .. [1] J. N. Yun and J.-B. Su, "Design of a disturbance observer for a two-link
       manipulator with flexible joints", IEEE TCST, 2014.

    """

    def __init__(self, filters, j_n, b_n, dt, d_limit, method='tustin'):
        self.filters = tuple(_as_filter(f) for f in filters)
        n = len(self.filters)
        if n == 0:
            raise ValueError('at least one joint is needed')
        self.n_joints = n
        self.dt = float(dt)
        self.method = method
        self.j_n = _vec(j_n, n, 'j_n')
        self.b_n = _vec(b_n, n, 'b_n')
        self.d_limit = _vec(d_limit, n, 'd_limit')
        if np.any(self.j_n <= 0.0):
            raise ValueError('j_n must be > 0')
        if np.any(self.b_n < 0.0) or np.any(self.d_limit < 0.0):
            raise ValueError('b_n and d_limit must be >= 0')
        self._build()
        self.reset()

    def _build(self):
        """Take the (cached) block-diagonal tick matrix of the current filters."""
        plan = _plan(self.filters, tuple(float(v) for v in self.j_n),
                     tuple(float(v) for v in self.b_n), self.dt, self.method)
        self._blocks, self._slices, self._M, self._ns, self._ss = plan

    @property
    def state(self):
        """Return a copy of the stacked observer states of all joints."""
        return self._xu[:self._ns].copy()

    def reset(self):
        """Zero the observer state and the last estimate."""
        self._xu = np.zeros(self._ns + 2 * self.n_joints)
        self.d_raw = np.zeros(self.n_joints)

    def _load(self, omega, tau_applied_prev):
        """Copy the inputs into the ``xu`` buffer."""
        n, ns = self.n_joints, self._ns
        self._xu[ns:ns + n] = omega
        self._xu[ns + n:] = tau_applied_prev

    def output(self, omega, tau_applied_prev):
        """Return the unsaturated estimate for these inputs without advancing the state."""
        self._load(omega, tau_applied_prev)
        return self._M[:self.n_joints] @ self._xu

    def step(self, omega, tau_applied_prev):
        """Advance one tick; return the saturated estimate ``d_hat`` [N m].

        Parameters
        ----------
        omega : ndarray, shape (n_joints,)
            Measured velocity fed to the observer [rad/s].
        tau_applied_prev : ndarray, shape (n_joints,)
            Torque applied in the previous cycle, after saturation [N m].

        Returns
        -------
        ndarray, shape (n_joints,)
            ``clip(d_raw, -d_limit, d_limit)``; the unsaturated value is ``self.d_raw``.

        """
        self._load(omega, tau_applied_prev)
        z = self._M @ self._xu
        n = self.n_joints
        self.d_raw = z[:n]
        self._xu[:self._ns] = z[n:]
        return np.clip(self.d_raw, -self.d_limit, self.d_limit)

    def _steady_state(self, i, u):
        """Return ``(x_ss, y_ss)`` of joint ``i`` for the constant input ``u = (omega, tau)``."""
        K, C, D = self._ss[i][:3]
        x_ss = K @ u
        return x_ss, float(C @ x_ss + D @ u)

    def initialise(self, omega, tau_applied_prev, d_target, joints=None):
        r"""Set the state so that the output for these inputs equals ``d_target``.

        Minimum-norm correction from the steady state for the current inputs:

        .. math:: x = x_{ss} + C^T (C C^T)^{-1} (d_{target} - y_{ss}).

        Parameters
        ----------
        omega, tau_applied_prev : ndarray, shape (n_joints,)
            The inputs of the coming :meth:`step`.
        d_target : array_like, shape (n_joints,)
            Wanted unsaturated output [N m].
        joints : iterable of int, optional
            Joints to re-initialise (default all).

        """
        self._initialise(_vec(omega, self.n_joints, 'omega'),
                         _vec(tau_applied_prev, self.n_joints, 'tau_applied_prev'),
                         _vec(d_target, self.n_joints, 'd_target'), joints)

    def _initialise(self, omega, tau, d_target, joints):
        """:meth:`initialise` on checked float arrays."""
        for i in (range(self.n_joints) if joints is None else joints):
            C, cc = self._ss[i][1], self._ss[i][3]
            x_ss, y_ss = self._steady_state(i, np.array([omega[i], tau[i]]))
            self._xu[self._slices[i]] = x_ss + C * ((d_target[i] - y_ss) / cc)
        self.d_raw = self.output(omega, tau)

    def swap(self, filters, omega, tau_applied_prev, j_n=None, b_n=None):
        """Replace the filters (and optionally the nominal model) without a bump.

        Call it at tick ``k`` before :meth:`step` with the same inputs: the new filter's
        output at tick ``k`` equals the old filter's output for those inputs, so ``d_hat``
        is continuous. Joints whose filter and nominal model are unchanged keep their state.

        Parameters
        ----------
        filters : sequence of QFilter or (num, den)
            New filters, one per joint (same joint count).
        omega, tau_applied_prev : ndarray, shape (n_joints,)
            Inputs of the current tick.
        j_n, b_n : array_like, optional
            New nominal model; default unchanged.

        Raises
        ------
        ValueError
            Wrong joint count or invalid filter; the bank is left unchanged.

        """
        new = tuple(_as_filter(f) for f in filters)
        if len(new) != self.n_joints:
            raise ValueError(f'{len(new)} filters given for {self.n_joints} joints')
        new_jn = self.j_n if j_n is None else _vec(j_n, self.n_joints, 'j_n')
        new_bn = self.b_n if b_n is None else _vec(b_n, self.n_joints, 'b_n')
        if np.any(new_jn <= 0.0) or np.any(new_bn < 0.0):
            raise ValueError('j_n must be > 0 and b_n >= 0')
        omega = _vec(omega, self.n_joints, 'omega')
        tau = _vec(tau_applied_prev, self.n_joints, 'tau_applied_prev')
        d_old = self.output(omega, tau)
        old_x = [self._xu[sl].copy() for sl in self._slices]
        changed = [i for i in range(self.n_joints)
                   if (new[i] != self.filters[i] or new_jn[i] != self.j_n[i]
                       or new_bn[i] != self.b_n[i])]
        self.filters, self.j_n, self.b_n = new, new_jn, new_bn
        self._build()
        self._xu = np.zeros(self._ns + 2 * self.n_joints)
        for i, sl in enumerate(self._slices):
            if i not in changed:
                self._xu[sl] = old_x[i]
        self._initialise(omega, tau, d_old, changed)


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
        self.kp = _vec(kp, n, 'kp')
        self.kd = _vec(kd, n, 'kd')
        self.torque_limit = _vec(torque_limit, n, 'torque_limit')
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
        self.kp, self.kd = _vec(kp, self.n_joints, 'kp'), _vec(kd, self.n_joints, 'kd')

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
        filters = tuple(_as_filter(f) for f in filters)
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
