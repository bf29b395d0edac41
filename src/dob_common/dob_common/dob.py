r"""Discrete disturbance observer bank (Yun & Su 2014, Sec. IV, Fig. 2, eq. (18)).

Per joint ``i`` (Fig. 2, eq. (18)):

.. math:: \hat\tau_{d,i} = Q_i\,\tau_{i} - Q_i\,(J_{n,i} s + B_{n,i})\,\omega_i, \quad
          \tau_i = \mathrm{sat}_{\tau_{max}}\big(\tau^{cmd}_i
          + \mathrm{sat}_{d_{max}}(\hat\tau_{d,i})\big),

with :math:`\tau^{cmd} = K_p (r - q) + K_d (\dot r - \dot q_M)`, the observer discretised
by Tustin at the control period and fed the torque applied in the previous cycle.
All joints run in one block-diagonal state space (one matrix-vector product per tick). The PD +
DOB law around it is :mod:`dob_common.control_law`.

"""

# dob.py - DobBank: the vectorised discrete DOB with bumpless swap.

import collections
import functools

import numpy as np

from dob_common.qfilter import discretise, QFilter

__all__ = ['DobBank', 'prepare', 'joint_vector', 'as_filter',
           'VELOCITY_SOURCES', 'CHOSEN_PD_VELOCITY', 'CHOSEN_DOB_VELOCITY']

#: Velocity signals the simulator publishes: link ``qd`` and motor ``qd_M``.
VELOCITY_SOURCES = ('link', 'motor')
#: Velocity fed to the D term: the only stable choice over the paper's inertia range, chosen
#: offline by ``dob_tools.loop_analysis.signal_choice_rows`` (README.md of the package,
#: "Feedback signals (eigenvalue evidence)").
CHOSEN_PD_VELOCITY = 'motor'
#: Velocity fed to the observer (chosen the same way).
CHOSEN_DOB_VELOCITY = 'motor'


def joint_vector(value, n, name):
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
    filters = tuple(as_filter(f) for f in filters)
    n = len(filters)
    key = (filters, tuple(float(v) for v in np.broadcast_to(j_n, n)),
           tuple(float(v) for v in np.broadcast_to(b_n, n)), float(dt), method)
    return key, _plan(*key)


def as_filter(f):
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
        self.filters = tuple(as_filter(f) for f in filters)
        n = len(self.filters)
        if n == 0:
            raise ValueError('at least one joint is needed')
        self.n_joints = n
        self.dt = float(dt)
        self.method = method
        self.j_n = joint_vector(j_n, n, 'j_n')
        self.b_n = joint_vector(b_n, n, 'b_n')
        self.d_limit = joint_vector(d_limit, n, 'd_limit')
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
        self._initialise(joint_vector(omega, self.n_joints, 'omega'),
                         joint_vector(tau_applied_prev, self.n_joints, 'tau_applied_prev'),
                         joint_vector(d_target, self.n_joints, 'd_target'), joints)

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
        new = tuple(as_filter(f) for f in filters)
        if len(new) != self.n_joints:
            raise ValueError(f'{len(new)} filters given for {self.n_joints} joints')
        new_jn = self.j_n if j_n is None else joint_vector(j_n, self.n_joints, 'j_n')
        new_bn = self.b_n if b_n is None else joint_vector(b_n, self.n_joints, 'b_n')
        if np.any(new_jn <= 0.0) or np.any(new_bn < 0.0):
            raise ValueError('j_n must be > 0 and b_n >= 0')
        omega = joint_vector(omega, self.n_joints, 'omega')
        tau = joint_vector(tau_applied_prev, self.n_joints, 'tau_applied_prev')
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
