r"""Q-filters of the disturbance observer: structure, validation, realisation, c2d.

Yun & Su 2014, Sec. II-III, eqs. (16) and (18). Coefficient arrays follow the numpy /
python-control convention: highest power first, ``den = [a_n, ..., a_1, a_0]`` and
``num = [b_m, ..., b_0]``.

The observer filter realised here is the two-input, one-output system

.. math:: \hat d = Q(s)\,\tau - Q(s)\,(J_n s + B_n)\,\omega,

inputs ordered ``(omega, tau)``, which is proper for every relative order ``k >= 1``.

"""

# qfilter.py - Q-filter values, validation, state-space realisation and discretisation.

import dataclasses

import numpy as np

__all__ = [
    'QFilter', 'filter_structure', 'validate_qfilter', 'observer_ss', 'discretise',
    'frequency_response_error', 'DISCRETISATION_METHODS',
]

#: Accepted ``method`` names of :func:`discretise` (``'bilinear'`` is an alias of Tustin).
DISCRETISATION_METHODS = ('tustin', 'bilinear', 'zoh')


def _trim(coeffs):
    """Return ``coeffs`` as a float array with leading zeros removed (at least one entry)."""
    c = np.atleast_1d(np.asarray(coeffs, dtype=float))
    nz = np.flatnonzero(c)
    return c[nz[0]:] if nz.size else c[-1:]


def filter_structure(num, den, rtol=1e-9):
    r"""Return the structure ``(n, k, q)`` of ``Q(s) = M(s)/N(s)`` as in eq. (16).

    Parameters
    ----------
    num, den : array_like
        Numerator and denominator, highest power first.
    rtol : float >= 0
        Relative tolerance for :math:`a_l = b_l`.

    Returns
    -------
    n : int
        Whole order (degree of the denominator).
    k : int
        Relative order ``n - m``.
    q : int
        Internal model order: the largest ``q`` with :math:`a_l = b_l` for ``l = 0..q``,
        i.e. ``1 - Q`` has ``q + 1`` zeros at ``s = 0``; ``-1`` when even ``a_0 != b_0``.

    Examples
    --------
    >>> filter_structure([3.0, 3.0, 1.0], [1.0, 3.0, 3.0, 1.0])
    (3, 1, 2)

    """
    b = _trim(num)[::-1]   # ascending powers
    a = _trim(den)[::-1]
    n = a.size - 1
    m = b.size - 1
    scale = max(np.max(np.abs(a)), 1e-300)
    q = -1
    for idx in range(min(m, n) + 1):
        if abs(a[idx] - b[idx]) <= rtol * scale:
            q = idx
        else:
            break
    return n, n - m, q


def validate_qfilter(num, den, min_relative_order=1):
    """Return the reasons why ``Q = num/den`` cannot be used in the observer (empty: usable).

    Checks: finite numbers, non-empty arrays, non-zero leading denominator coefficient,
    relative order ``k >= min_relative_order`` (so ``Q (J_n s + B_n)`` is proper),
    a Hurwitz-stable denominator and unity DC gain.

    Parameters
    ----------
    num, den : array_like
        Numerator and denominator, highest power first.
    min_relative_order : int >= 0
        Smallest accepted relative order.

    Returns
    -------
    list of str
        One human-readable reason per problem found.

    """
    reasons = []
    try:
        b = np.atleast_1d(np.asarray(num, dtype=float))
        a = np.atleast_1d(np.asarray(den, dtype=float))
    except (TypeError, ValueError):
        return ['coefficients must be numbers']
    if b.ndim != 1 or a.ndim != 1 or b.size == 0 or a.size == 0:
        return ['numerator and denominator must be non-empty 1-D coefficient lists']
    if not (np.all(np.isfinite(b)) and np.all(np.isfinite(a))):
        return ['coefficients must be finite (no NaN or Inf)']
    if not np.any(a):
        return ['denominator is identically zero']
    a = _trim(a)
    b = _trim(b)
    n, k, q = filter_structure(b, a)
    if n < 1:
        reasons.append('denominator has degree 0; Q must be a dynamic low-pass filter')
    if k < min_relative_order:
        reasons.append(
            f'improper or biproper: relative order k = {k} < {min_relative_order} '
            f'(numerator degree {n - k}, denominator degree {n})')
    if n >= 1:
        poles = np.roots(a)
        worst = float(np.max(poles.real))
        if worst >= 0.0:
            reasons.append(f'unstable denominator: pole with real part {worst:.6g} >= 0')
    if a[-1] == 0.0:
        reasons.append('denominator has a root at s = 0 (a_0 = 0); DC gain undefined')
    else:
        dc = b[-1] / a[-1]
        if abs(dc - 1.0) > 1e-6:
            reasons.append(f'DC gain b_0/a_0 = {dc:.9g}, must be 1 (unity DC gain)')
    return reasons


@dataclasses.dataclass(frozen=True)
class QFilter:
    """A validated Q-filter ``Q(s) = num(s)/den(s)`` of class eq. (16), a value object.

    Parameters
    ----------
    num, den : sequence of float
        Numerator and denominator, highest power first; stored as tuples of floats with
        leading zeros removed.
    name : str
        Free label (profile name, ``'Q_opt1'``, ...); not part of equality.

    Raises
    ------
    ValueError
        When :func:`validate_qfilter` finds any problem; the message lists every reason.

    Examples
    --------
    >>> QFilter([3.0, 3.0, 1.0], [1.0, 3.0, 3.0, 1.0]).structure
    (3, 1, 2)

    """

    num: tuple
    den: tuple
    name: str = dataclasses.field(default='', compare=False)

    def __post_init__(self):
        """Validate and normalise the coefficients (raises ``ValueError`` with all reasons)."""
        reasons = validate_qfilter(self.num, self.den)
        if reasons:
            label = f' {self.name!r}' if self.name else ''
            raise ValueError(f'invalid Q-filter{label}: ' + '; '.join(reasons))
        object.__setattr__(self, 'num', tuple(float(v) for v in _trim(self.num)))
        object.__setattr__(self, 'den', tuple(float(v) for v in _trim(self.den)))

    @property
    def structure(self):
        """Return ``(n, k, q)`` of eq. (16), see :func:`filter_structure`."""
        return filter_structure(self.num, self.den)

    @property
    def order(self):
        """Return the whole order ``n`` (number of observer states per joint)."""
        return len(self.den) - 1

    def tf(self):
        """Return ``Q(s)`` as a python-control transfer function."""
        import control  # local import: python-control is only needed for analysis
        return control.tf(list(self.num), list(self.den))

    def __call__(self, s):
        """Evaluate ``Q(s)`` at complex ``s`` (array_like)."""
        s = np.asarray(s, dtype=complex)
        return np.polyval(self.num, s) / np.polyval(self.den, s)


def _as_coeffs(q_or_num, den):
    """Return ``(num, den)`` float arrays from a :class:`QFilter` or a coefficient pair."""
    if isinstance(q_or_num, QFilter):
        return np.asarray(q_or_num.num, dtype=float), np.asarray(q_or_num.den, dtype=float)
    return _trim(q_or_num), _trim(den)


def _balance(A, B, C):
    """Return a balanced similarity transform ``(A, B, C)`` or the input if not minimal."""
    import scipy.linalg   # lazy: parameter-time only, keeps the 1 kHz modules numpy-only

    try:
        Wc = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
        Wo = scipy.linalg.solve_continuous_lyapunov(A.T, -C.T @ C)
        Lc = scipy.linalg.cholesky(0.5 * (Wc + Wc.T), lower=True)
        Lo = scipy.linalg.cholesky(0.5 * (Wo + Wo.T), lower=True)
        U, sv, Vt = scipy.linalg.svd(Lo.T @ Lc)
        if sv[-1] <= 1e-12 * sv[0]:
            return A, B, C
        T = Lc @ Vt.T / np.sqrt(sv)
        Ti = (U / np.sqrt(sv)).T @ Lo.T
    except (np.linalg.LinAlgError, ValueError):
        return A, B, C
    return Ti @ A @ T, Ti @ B, C @ T


def observer_ss(num, den=None, j_n=1.0, b_n=0.0, balance=True):
    r"""Return the continuous observer filter ``(A, B, C, D)`` of one joint.

    The filter maps the inputs ``u = (omega, tau)`` to the disturbance estimate of eq. (18),

    .. math:: \hat\tau_d = Q(s)\,\tau - Q(s)\,(J_n s + B_n)\,\omega,

    i.e. ``Q (tau - P_n^{-1} q)`` with :math:`P_n = 1/(J_n s^2 + B_n s)` and
    :math:`\omega = s q`.

    Parameters
    ----------
    num : array_like or QFilter
        Numerator of ``Q`` (highest power first), or a :class:`QFilter` (then omit ``den``).
    den : array_like, optional
        Denominator of ``Q``.
    j_n : float > 0
        Nominal inertia :math:`J_n` [kg m^2].
    b_n : float >= 0
        Nominal viscous damping :math:`B_n` [N m s/rad].
    balance : bool
        Return a balanced realisation (Hankel-singular-value scaling; equal controllability
        and observability gramians) instead of the observer canonical form.

    Returns
    -------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, 2)
        Columns for ``omega`` [rad/s] and ``tau`` [N m].
    C : ndarray, shape (1, n)
    D : ndarray, shape (1, 2)
        Direct feedthrough; ``D[0, 1] = 0`` for ``k >= 1`` and ``D[0, 0] = -J_n b_m/a_n``
        when ``k = 1``.

    Raises
    ------
    ValueError
        When ``Q`` is invalid (see :func:`validate_qfilter`).

    Notes
    -----
    Built in observer canonical form from the common denominator ``den`` (order ``n``,
    minimal whenever ``Q`` has no pole-zero cancellation), then balanced.

    """
    b, a = _as_coeffs(num, den)
    reasons = validate_qfilter(b, a)
    if reasons:
        raise ValueError('; '.join(reasons))
    lead = a[0]
    a = a / lead
    b = b / lead
    n = a.size - 1
    nums = [-np.polymul(b, [j_n, b_n]), b]   # (omega, tau) numerators over a
    A = np.zeros((n, n))
    A[:, 0] = -a[1:]
    A[:-1, 1:] = np.eye(n - 1)
    B = np.zeros((n, 2))
    D = np.zeros((1, 2))
    for col, nu in enumerate(nums):
        full = np.zeros(n + 1)
        full[n + 1 - nu.size:] = nu
        D[0, col] = full[0]
        B[:, col] = full[1:] - full[0] * a[1:]
    C = np.zeros((1, n))
    C[0, 0] = 1.0
    if balance:
        A, B, C = _balance(A, B, C)
    return A, B, C, D


def discretise(num, den, dt, j_n, b_n, method='tustin', balance=True):
    r"""Return the discrete observer filter ``(A, B, C, D)`` of one joint at period ``dt``.

    Discretises :func:`observer_ss` with Tustin (bilinear, default) or zero-order hold:

    .. math:: x_{k+1} = A x_k + B u_k, \quad \hat\tau_{d,k} = C x_k + D u_k,
              \quad u_k = (\omega_k, \tau_{k-1}).

    Parameters
    ----------
    num, den : array_like
        ``Q(s)`` coefficients, highest power first (``num`` may be a :class:`QFilter`, then
        ``den`` is ignored and may be ``None``).
    dt : float > 0
        Control period [s].
    j_n : float > 0
        Nominal inertia [kg m^2].
    b_n : float >= 0
        Nominal damping [N m s/rad].
    method : {'tustin', 'bilinear', 'zoh'}
        Discretisation rule.
    balance : bool
        Balance the continuous realisation first (a similarity transform commutes with
        both rules, so this only changes the numerical scaling of the state).

    Returns
    -------
    A, B, C, D : ndarray
        Shapes ``(n, n)``, ``(n, 2)``, ``(1, n)``, ``(1, 2)``; inputs ``(omega, tau)``.

    Raises
    ------
    ValueError
        Invalid filter, non-positive ``dt`` or unknown ``method``.

    Notes
    -----
    Tustin maps the open left half plane into the unit disc (a stable ``Q`` stays stable
    for every ``dt``), keeps the DC gain and the ``q + 1`` zeros of ``1 - Q`` at ``s = 0``
    (they map to ``z = 1``: the internal model survives), and matches the continuous
    frequency response up to frequency warping, well below Nyquist. ZOH would add about half
    a sample of phase lag. Tustin has direct feedthrough from ``tau``; the observer is fed
    the torque applied in the *previous* cycle, which removes the algebraic loop and pairs
    each velocity sample with the torque that produced it.

    """
    if not (np.isfinite(dt) and dt > 0.0):
        raise ValueError(f'dt must be finite and > 0, got {dt!r}')
    if method not in DISCRETISATION_METHODS:
        raise ValueError(f'unknown method {method!r}; use one of {DISCRETISATION_METHODS}')
    Ac, Bc, Cc, Dc = observer_ss(num, den, j_n, b_n, balance=balance)
    rule = 'zoh' if method == 'zoh' else 'bilinear'
    import scipy.signal   # lazy: parameter-time only, keeps the 1 kHz modules numpy-only
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((Ac, Bc, Cc, Dc), dt, method=rule)
    return Ad, Bd, Cd, Dd


def _freq_resp(A, B, C, D, lam):
    """Return ``C (lam I - A)^-1 B + D`` for each complex ``lam``, shape (len(lam), 2)."""
    eye = np.eye(A.shape[0])
    return np.array([(C @ np.linalg.solve(z * eye - A, B) + D)[0] for z in lam])


def frequency_response_error(num, den, dt, j_n, b_n, fraction=0.1, method='tustin',
                             n_points=400, w_min=None):
    r"""Return the worst relative error of the discrete observer filter vs. the continuous one.

    .. math:: e = \max_{\omega,\,i} \frac{|H_{d,i}(e^{j\omega\,dt}) - H_{c,i}(j\omega)|}
                                       {|H_{c,i}(j\omega)|},
              \quad \omega \in [\omega_{min},\ \mathrm{fraction}\cdot\pi/dt],

    over both channels ``i`` (``omega`` and ``tau``) of :func:`observer_ss` /
    :func:`discretise`, on a log grid.

    Parameters
    ----------
    num, den : array_like
        ``Q(s)`` coefficients, highest power first.
    dt : float > 0
        Control period [s].
    j_n, b_n : float
        Nominal inertia [kg m^2] and damping [N m s/rad].
    fraction : float in (0, 1]
        Upper end of the grid as a fraction of the Nyquist frequency ``pi/dt``.
    method : str
        See :func:`discretise`.
    n_points : int
        Grid size.
    w_min : float, optional
        Lower end [rad/s]; default ``1e-4 * pi/dt``.

    Returns
    -------
    float
        Worst relative error (``0.01`` = 1 %).

    Notes
    -----
    The one-sample shift of the torque input (previous-cycle torque, see
    :func:`discretise`) is a property of the loop, not of the filter, and is not included.

    """
    w_nyq = np.pi / dt
    w_lo = 1e-4 * w_nyq if w_min is None else w_min
    w = np.logspace(np.log10(w_lo), np.log10(fraction * w_nyq), n_points)
    Hc = _freq_resp(*observer_ss(num, den, j_n, b_n), 1j * w)
    Hd = _freq_resp(*discretise(num, den, dt, j_n, b_n, method=method), np.exp(1j * w * dt))
    return float(np.max(np.abs(Hd - Hc) / np.abs(Hc)))
