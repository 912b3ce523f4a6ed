"""Real non-causal rational orthonormal basis functions (paper section V, eq. 6).

The functions live on the lag axis of the non-causal FIR model: lag ``k`` is
the coefficient of ``z^-k`` (``F(z) = sum_k theta_k z^-k``), the window is
``k = -n_ac, ..., n_c`` and rows are ordered by increasing lag (see
``docs/conventions.md``).

* Causal functions (poles ``|p| < 1``, parameters ``xi_s = p``) are the
  strictly causal Takenaka--Malmquist functions, supported on ``k >= 1``.
* Anti-causal functions (poles ``|p| > 1``, parameters ``xi_u = 1/p``; paper
  note 2) are the causal construction on ``xi_u`` time-reversed and shifted,
  ``phi_ac(k) = phi_c(1 - k)`` for ``k <= 0`` (paper note 4), so they include
  the direct term ``k = 0``.
* ``n_inf`` poles "at infinity" are extra anti-causal parameters ``xi_u = 0``
  (paper note 2); they give the unit impulses at ``k = 0, -1, ..., -(n_inf-1)``.

On ``k >= 1`` the functions are real-valued versions of the
Takenaka--Malmquist functions of eq. (6), with the conjugate in the all-pass
factor of paper note 3,

.. math::

    \\psi_j(z) = \\frac{\\sqrt{1-|\\xi_j|^2}}{z-\\xi_j}
                \\prod_{m<j} \\frac{1-\\bar\\xi_m z}{z-\\xi_m},

with conjugate pairs replaced by the real Kautz pair of paper note 5 and the
product replaced by the real all-pass of the previous sections. The
anti-causal functions are this construction on the parameters
``(0, ..., 0, xi_u)`` (``n_inf`` zeros first) reflected in time as above,
i.e. ``z^-1 psi(1/z)``, which is the ``k <= 0`` branch of eq. (6). Because the
zeros come first, the at-infinity functions are exactly the unit impulses,
and the anti-causal functions of the poles are orthogonal to them.

The functions are orthonormal on the infinite lag axis,
``sum_{k in Z} phi_i(k) phi_j(k) = delta_ij``; causal and anti-causal
functions have disjoint supports. ``Psi`` (:func:`orthonormal_basis`) is their
restriction to the window, so ``Psi^T Psi = I`` only up to the energy outside
the window (about ``|xi|^(2 n)`` times a polynomial in ``n`` for a pole of
multiplicity > 1); a pole at radius 0.999 needs tens of thousands of lags for
``1e-12``. No warning is issued: the kernel (7), ``D = Psi Psi^T``, is the
restriction of the infinite-axis kernel and is what the estimator uses.

Complex poles enter as conjugate pairs, and the functions are made real with
either of two constructions (paper note 5), selected by ``construction``. Both
span the same space, so ``D`` does not depend on the construction, nor on the
order of the poles (paper note 5):

``"statespace"``
    Each real parameter is a first-order and each conjugate pair a
    second-order all-pass section with an orthogonal system matrix; the
    cascade has ``A A^T + B B^T = I`` (input-normal form; Ninness and
    Gustafsson 1997; Heuberger, Van den Hof and Wahlberg 2005) and the
    functions are the state trajectories ``x(k) = A^(k-1) B``, computed by
    iterating ``x(k+1) = A x(k)``.
``"kautz"``
    Closed-form first- and second-order Kautz functions: each function is its
    section's filter applied, with :func:`scipy.signal.lfilter`, to the
    impulse response of the all-pass of the previous sections.
"""

from __future__ import annotations

from typing import Any, Callable, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ffid.util.validation import ValidationError, as_choice, as_nonneg_int, as_poles, renamed_keyword

__all__ = ["split_poles", "orthonormal_basis", "basis_derivatives"]

Construction = Literal["statespace", "kautz"]
CONSTRUCTIONS: tuple[str, ...] = ("statespace", "kautz")


# --------------------------------------------------------------------------
# Poles and parameters
# --------------------------------------------------------------------------


def split_poles(
    poles: ArrayLike,
) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
    """Split poles into causal and anti-causal basis parameters.

    Parameters
    ----------
    poles : array_like of complex, shape (n,)
        Pole locations, finite, off the unit circle and closed under complex
        conjugation. Poles outside the unit circle are given by their
        location (paper note 2), not by their reciprocal. May be empty.

    Returns
    -------
    xi_s : ndarray of complex128
        Causal parameters ``xi_s = p`` for the poles with ``|p| < 1``.
    xi_u : ndarray of complex128
        Anti-causal parameters ``xi_u = 1/p`` for the poles with ``|p| > 1``.

    Raises
    ------
    ValidationError
        If a pole is not finite, lies on the unit circle or has no conjugate
        partner.

    Notes
    -----
    Eq. (6) needs every parameter in the open unit disc. A pole ``p`` of
    ``T^{-1}`` with ``|p| > 1`` enters the anti-causal functions as
    ``xi_u = 1/p`` (paper note 2). Both outputs are conjugate-closed and keep
    the order of the input; each complex value (positive imaginary part) is
    immediately followed by its exact conjugate.
    """
    p = as_poles(poles, "poles")
    inside = np.abs(p) < 1.0
    xi_s = p[inside]
    xi_u = _conj_pairs(1.0 / p[~inside])
    return xi_s, xi_u


def _conj_pairs(xi: NDArray[np.complex128]) -> NDArray[np.complex128]:
    """Re-impose "upper value, then its exact conjugate" on a paired array.

    ``1/p`` of the upper member of a pair lies in the lower half plane, so the
    members are swapped and the partner is snapped to the exact conjugate.
    """
    out = np.empty_like(xi)
    i = 0
    while i < xi.size:
        if xi[i].imag == 0.0:
            out[i] = complex(xi[i].real, 0.0)
            i += 1
        else:
            upper = complex(xi[i].real, abs(xi[i].imag))
            out[i] = upper
            out[i + 1] = upper.conjugate()
            i += 2
    return out


def _sections(xi: NDArray[np.complex128]) -> list[tuple[float, ...]]:
    """Group paired parameters into first-order (real) and second-order sections.

    A real ``xi`` gives ``(xi, sqrt(1 - xi^2))``. A conjugate pair gives the
    Kautz parameters ``(b, c, sqrt(1 - b^2), sqrt(1 - c^2))`` of paper note 5,
    with ``b = 2 Re xi / (1 + |xi|^2)`` and ``c = -|xi|^2``. The square roots
    are computed in factored form so that they keep full relative accuracy for
    parameters close to the unit circle.
    """
    out: list[tuple[float, ...]] = []
    i = 0
    while i < xi.size:
        x = complex(xi[i])
        if x.imag == 0.0:
            r = x.real
            out.append((r, float(np.sqrt((1.0 - r) * (1.0 + r)))))
            i += 1
            continue
        mod2 = x.real * x.real + x.imag * x.imag
        one_m = (1.0 - abs(x)) * (1.0 + abs(x))  # 1 - |xi|^2
        b = 2.0 * x.real / (1.0 + mod2)
        c = -mod2
        # 1 - c^2 = (1 - |xi|^2)(1 + |xi|^2)
        # 1 - b^2 = ((1 - |xi|^2)^2 + 4 (Im xi)^2) / (1 + |xi|^2)^2
        sc = float(np.sqrt(one_m * (1.0 + mod2)))
        sb = float(np.sqrt(one_m * one_m + 4.0 * x.imag * x.imag) / (1.0 + mod2))
        out.append((b, c, sb, sc))
        i += 2
    return out


# --------------------------------------------------------------------------
# Construction 1: input-normal state-space cascade
# --------------------------------------------------------------------------


def _section_matrix(sec: tuple[float, ...]) -> NDArray[np.float64]:
    """Orthogonal system matrix ``[[A, B], [C, D]]`` of one all-pass section.

    First order, parameter ``xi`` and ``s = sqrt(1 - xi^2)``::

        [[xi,  s],
         [ s, -xi]]

    realises ``x = s/(z - xi) u`` and ``y = (1 - xi z)/(z - xi) u``.

    Second order (Kautz parameters ``b``, ``c``; ``sb = sqrt(1 - b^2)``,
    ``sc = sqrt(1 - c^2)``)::

        [[  -b c,  c sb,  sc],
         [    sb,     b,   0],
         [-b sc, sb sc,  -c]]

    The states are the two Kautz functions of paper note 5,
    ``x1 = sc (z - b)/den u`` and ``x2 = sc sb/den u`` with
    ``den = z^2 + b (c - 1) z - c = z^2 + a1 z + a2``, and the output is the
    all-pass ``y = (a2 z^2 + a1 z + 1)/den u``. The last row is the cross
    product of the first two, so the matrix is orthogonal.
    """
    if len(sec) == 2:
        xi, s = sec
        return np.array([[xi, s], [s, -xi]])
    b, c, sb, sc = sec
    return np.array(
        [
            [-b * c, c * sb, sc],
            [sb, b, 0.0],
            [-b * sc, sb * sc, -c],
        ]
    )


def _statespace_realization(
    xi: NDArray[np.complex128],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(A, B)`` of the cascade of orthogonal all-pass sections for ``xi``.

    Section ``j`` is driven by the all-pass output of section ``j - 1``. The
    system matrix of the cascade is a product of (embedded) orthogonal
    matrices, so ``[A B]`` has orthonormal rows: ``A A^T + B B^T = I``, the
    controllability Gramian is the identity and the state impulse responses
    ``x(k) = A^(k-1) B`` are orthonormal on ``k >= 1``.
    """
    m = xi.size
    A = np.zeros((m, m))
    B = np.zeros(m)
    # Coefficients of the current section's input in terms of [x; u].
    u_row = np.zeros(m + 1)
    u_row[m] = 1.0
    i = 0
    for sec in _sections(xi):
        S = _section_matrix(sec)
        d = S.shape[0] - 1
        rows = slice(i, i + d)
        A[rows, :] += np.outer(S[:d, d], u_row[:m])
        A[rows, rows] += S[:d, :d]
        B[rows] = S[:d, d] * u_row[m]
        u_row = S[d, d] * u_row
        u_row[rows] += S[d, :d]
        i += d
    return A, B


def _statespace_responses(xi: NDArray[np.complex128], n: int) -> NDArray[np.float64]:
    """State impulse responses ``x(k)``, ``k = 1, ..., n``, shape ``(n, m)``."""
    A, B = _statespace_realization(xi)
    X = np.empty((n, xi.size))
    if n == 0:
        return X
    X[0] = B
    AT = A.T
    # Iterate x(k+1) = A x(k) (rows: x(k+1)^T = x(k)^T A^T); no matrix powers.
    for k in range(1, n):
        np.dot(X[k - 1], AT, out=X[k])
    return X


# --------------------------------------------------------------------------
# Construction 2: closed-form Kautz functions filtered with lfilter
# --------------------------------------------------------------------------


def _zinv(num: NDArray[np.float64], den: NDArray[np.float64]) -> NDArray[np.float64]:
    """Coefficients in ``z^-1`` of ``num(z)/den(z)`` (descending powers of z).

    Multiplying by ``z^-deg(den)`` turns the numerator into its coefficients
    left-padded to the length of ``den``.
    """
    out = np.zeros(den.size)
    out[den.size - num.size :] = num
    return out


def _kautz_responses(xi: NDArray[np.complex128], n: int) -> NDArray[np.float64]:
    """Kautz / Takenaka--Malmquist impulse responses, ``k = 1, ..., n``.

    Each section's functions are obtained by filtering the impulse response
    of the all-pass of all previous sections, so only first- and second-order
    polynomials are ever formed.
    """
    import scipy.signal  # imported here: it costs ~1 s, and `import ffid` need not pay it
    # Numerical note: forming the full transfer functions with numpy.polymul
    # (all-pass products times the section, one lfilter per function) is
    # exact in theory but useless in double precision for repeated poles: the
    # expanded denominator of (z^2 + a1 z + a2)^m has large coefficients and
    # clustered roots. Measured orthonormality error: 5e-2 for a Case I pair
    # repeated 4 times, overflow for 8 repetitions, against 1e-14 for the
    # cascade of second-order filters used here.
    m = xi.size
    out = np.empty((n, m))
    if n == 0:
        return out
    signal = np.zeros(n + 1)  # lags 0, ..., n
    signal[0] = 1.0
    j = 0
    for sec in _sections(xi):
        if len(sec) == 2:
            # psi = sqrt(1 - xi^2)/(z - xi) * (all-pass before), real xi
            x, s = sec
            den = np.array([1.0, -x])
            out[:, j] = scipy.signal.lfilter(_zinv(np.array([s]), den), den, signal)[1:]
            allpass = np.array([-x, 1.0])  # (1 - xi z)/(z - xi)
            j += 1
        else:
            # paper note 5, checked numerically (orthonormal to 1e-15 on
            # Case I poles; also follows from the orthogonal realisation in
            # _section_matrix): the pair is
            #   sqrt(1-c^2)(z - b)/den  and  sqrt((1-c^2)(1-b^2))/den,
            # den = z^2 + a1 z + a2, a1 = -2 Re xi = b (c - 1), a2 = |xi|^2 = -c.
            b, c, sb, sc = sec
            a1, a2 = b * (c - 1.0), -c
            den = np.array([1.0, a1, a2])
            out[:, j] = scipy.signal.lfilter(
                _zinv(sc * np.array([1.0, -b]), den), den, signal
            )[1:]
            out[:, j + 1] = scipy.signal.lfilter(
                _zinv(np.array([sc * sb]), den), den, signal
            )[1:]
            # Real all-pass of the pair, (1 - conj(xi) z)(1 - xi z)/den.
            allpass = np.array([a2, a1, 1.0])
            j += 2
        signal = scipy.signal.lfilter(_zinv(allpass, den), den, signal)
    return out


# --------------------------------------------------------------------------
# Derivatives of the Kautz construction by the pole parameters
# --------------------------------------------------------------------------


def _section_filters(sec: tuple[float, ...]) -> tuple[NDArray[np.float64], list[NDArray[np.float64]], NDArray[np.float64]]:
    """Denominator, the functions' numerators and the all-pass numerator of a section, in ``z^-1``
    (as :func:`_kautz_responses` filters them)."""
    if len(sec) == 2:
        x, s = sec
        den = np.array([1.0, -x])
        return den, [_zinv(np.array([s]), den)], _zinv(np.array([-x, 1.0]), den)
    b, c, sb, sc = sec
    a1, a2 = b * (c - 1.0), -c
    den = np.array([1.0, a1, a2])
    nums = [_zinv(sc * np.array([1.0, -b]), den), _zinv(np.array([sc * sb]), den)]
    return den, nums, _zinv(np.array([a2, a1, 1.0]), den)


def _section_filter_derivatives(xi: complex, pair: bool) -> list[tuple[NDArray[np.float64], list[NDArray[np.float64]],
                                                                        NDArray[np.float64]]]:
    """Derivatives of :func:`_section_filters` by the section's parameters.

    A real parameter ``xi`` has one, ``d/dxi``; a conjugate pair ``xi = rho e^{i phi}``
    (upper member) two, ``d/drho`` and ``d/dphi``. Each is ``(d den, [d num], d allpass)``.

    Notes
    -----
    First order: ``den = [1, -xi]``, ``num = [0, s]``, ``allpass = [-xi, 1]`` with
    ``s = sqrt(1 - xi^2)``, ``ds/dxi = -xi / s``. Second order (paper note 5, as in
    :func:`_sections`): ``b = 2 rho cos(phi) / (1 + rho^2)``, ``c = -rho^2``,
    ``den = [1, -2 rho cos(phi), rho^2]``, ``num_1 = [0, sc, -sc b]``, ``num_2 = [0, 0, sc sb]``,
    ``allpass = [rho^2, -2 rho cos(phi), 1]``, with ``sc = sqrt(1 - rho^4)`` and
    ``sb = sqrt(q) / (1 + rho^2)``, ``q = (1 - rho^2)^2 + 4 rho^2 sin^2(phi)``.
    """
    if not pair:
        x = float(xi.real)
        s = float(np.sqrt((1.0 - x) * (1.0 + x)))
        ds = -x / s
        return [(np.array([0.0, -1.0]), [np.array([0.0, ds])], np.array([-1.0, 0.0]))]
    rho, phi = abs(xi), abs(float(np.angle(xi)))  # the upper member's angle
    cos, sin = np.cos(phi), np.sin(phi)
    rho2 = rho * rho
    one_m = (1.0 - rho) * (1.0 + rho)  # 1 - rho^2
    b = 2.0 * rho * cos / (1.0 + rho2)
    sc = float(np.sqrt(one_m * (1.0 + rho2)))
    q = one_m * one_m + 4.0 * rho2 * sin * sin
    sq = float(np.sqrt(q))
    sb = sq / (1.0 + rho2)
    # d/drho and d/dphi of (b, sc, sb, a1 = -2 rho cos(phi), a2 = rho^2)
    db = (2.0 * cos * one_m / (1.0 + rho2) ** 2, -2.0 * rho * sin / (1.0 + rho2))
    dsc = (-2.0 * rho2 * rho / sc, 0.0)
    dq = (-4.0 * rho * one_m + 8.0 * rho * sin * sin, 8.0 * rho2 * sin * cos)
    dsb = (dq[0] / (2.0 * sq) / (1.0 + rho2) - sq * 2.0 * rho / (1.0 + rho2) ** 2,
           dq[1] / (2.0 * sq) / (1.0 + rho2))
    da1 = (-2.0 * cos, 2.0 * rho * sin)
    da2 = (2.0 * rho, 0.0)
    out = []
    for i in range(2):
        d_den = np.array([0.0, da1[i], da2[i]])
        d_nums = [np.array([0.0, dsc[i], -(dsc[i] * b + sc * db[i])]),
                  np.array([0.0, 0.0, dsc[i] * sb + sc * dsb[i]])]
        out.append((d_den, d_nums, np.array([da2[i], da1[i], 0.0])))
    return out


def _filter_derivative(d_num: NDArray[np.float64], d_den: NDArray[np.float64], den: NDArray[np.float64],
                       x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
    """``dy`` of ``y = lfilter(num, den, x)`` for a change of the coefficients only (``x`` fixed).

    From ``den(q) y = num(q) x``: ``den dy = d_num x - d_den y``, so
    ``dy = lfilter(1, den, d_num * x - d_den * y)`` (``*``: convolution, truncated).
    """
    import scipy.signal

    n = x.shape[0]
    drive = np.convolve(d_num, x)[:n] - np.convolve(d_den, y)[:n]
    return scipy.signal.lfilter([1.0], den, drive)


def _kautz_responses_with_derivatives(xi: NDArray[np.complex128], n: int,
                                      ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:func:`_kautz_responses` and their derivatives by every section's parameters.

    Returns ``out`` of shape ``(n, m)`` and ``d_out`` of shape ``(p, n, m)``, ``p`` the number
    of section parameters in section order (a real ``xi``: ``d/dxi``; a pair: ``d/d|xi|``,
    ``d/d arg xi``). Forward differentiation of the cascade: a section's own parameters
    change its filters (:func:`_filter_derivative`), and the derivative of its all-pass
    output is filtered by every later section like the signal itself, all derivatives
    side by side in one :func:`scipy.signal.lfilter` call per filter.
    """
    import scipy.signal

    m = xi.size
    secs = _sections(xi)
    n_par = sum(1 if len(sec) == 2 else 2 for sec in secs)
    out = np.empty((n, m))
    d_out = np.zeros((n_par, n, m))
    if n == 0:
        return out, d_out
    signal = np.zeros(n + 1)
    signal[0] = 1.0
    d_signal = np.zeros((n + 1, n_par))
    j = p = 0
    i = 0
    for sec in secs:
        pair = len(sec) == 4
        den, nums, allpass = _section_filters(sec)
        derivs = _section_filter_derivatives(complex(xi[i]), pair)
        own = len(derivs)
        for f, num in enumerate(nums):
            y = scipy.signal.lfilter(num, den, signal)
            out[:, j + f] = y[1:]
            if p:
                d_out[:p, :, j + f] = scipy.signal.lfilter(num, den, d_signal[:, :p], axis=0)[1:].T
            for k, (d_den, d_nums, _) in enumerate(derivs):
                d_out[p + k, :, j + f] = _filter_derivative(d_nums[f], d_den, den, signal, y)[1:]
        new = scipy.signal.lfilter(allpass, den, signal)
        if p:
            d_signal[:, :p] = scipy.signal.lfilter(allpass, den, d_signal[:, :p], axis=0)
        for k, (d_den, _, d_ap) in enumerate(derivs):
            d_signal[:, p + k] = _filter_derivative(d_ap, d_den, den, signal, new)
        signal = new
        j += len(nums)
        p += own
        i += 2 if pair else 1
    return out, d_out


def basis_derivatives(
    poles: ArrayLike,
    *,
    n_ac: int,
    n_c: int,
    n_inf: int = 0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The basis of :func:`orthonormal_basis` (Kautz construction) and its derivatives by the poles.

    Parameters
    ----------
    poles : array_like of complex, shape (n,)
        As in :func:`orthonormal_basis`.
    n_ac, n_c, n_inf : int
        As in :func:`orthonormal_basis`.

    Returns
    -------
    Psi : ndarray of float64, shape (n_ac + n_c + 1, n_funcs)
        ``orthonormal_basis(poles, ..., construction="kautz")``.
    dPsi : ndarray of float64, shape (n_params, n_ac + n_c + 1, n_funcs)
        Derivatives of ``Psi`` by the coordinates of the pole groups, groups in the order of
        `poles` (a real pole, or a conjugate pair given as two consecutive entries): for a
        pair, by the radius ``|xi|`` and then by the angle ``arg xi`` of its basis parameter in
        the upper half plane; for a real pole, by the radius ``|xi|`` (``xi`` keeps its sign).
        ``xi = p`` for a causal pole and ``xi = 1/conj(p)`` for an anti-causal one
        (:func:`split_poles`), the coordinates the tuner moves
        (:mod:`ffid.estimation.tuning`). The poles at infinity are not parameters.

    Raises
    ------
    ValidationError
        As :func:`orthonormal_basis`.

    Notes
    -----
    Each section of the cascade (module docstring) is a first- or second-order filter
    whose coefficients are explicit functions of its parameter;
    ``d y = lfilter(1, den, d_num * x - d_den * y)`` for a filter ``y = lfilter(num, den, x)``
    whose coefficients move, and a change of its input is filtered like the input. All
    derivatives are carried through the cascade together, so the cost is a few times
    that of the basis, whatever the number of poles; the derivatives are exact up to
    rounding (tested against central differences).
    """
    p = as_poles(poles, "poles")
    xi_s, xi_u = split_poles(p)
    n_ac = as_nonneg_int(n_ac, "n_ac")
    n_c = as_nonneg_int(n_c, "n_c")
    n_inf = as_nonneg_int(n_inf, "n_inf")
    xi_ac = np.concatenate([np.zeros(n_inf, dtype=np.complex128), xi_u])
    if xi_ac.size + xi_s.size == 0:
        raise ValidationError(
            "poles and n_inf must give at least one basis function; got no poles and n_inf=0"
        )
    n_a, n_s = xi_ac.size, xi_s.size
    n_theta = n_ac + n_c + 1
    Psi = np.zeros((n_theta, n_a + n_s))
    # derivatives of each side's responses, one row per section parameter, in section order
    d_side: dict[bool, NDArray[np.float64]] = {}
    if n_a:
        resp, d_resp = _kautz_responses_with_derivatives(xi_ac, n_ac + 1)
        Psi[: n_ac + 1, :n_a] = resp[::-1]
        d_side[False] = d_resp[n_inf:, ::-1, :]  # the poles at infinity (first sections) are no parameters
    else:
        d_side[False] = np.zeros((0, n_ac + 1, 0))
    if n_s and n_c:
        resp, d_resp = _kautz_responses_with_derivatives(xi_s, n_c)
        Psi[n_ac + 1 :, n_a:] = resp
        d_side[True] = d_resp
    else:
        d_side[True] = np.zeros((2 * n_s, n_c, n_s))
    # the groups of `poles` in their order, each mapped to its rows of d_side
    rows: list[tuple[bool, int, bool]] = []  # (causal, first row, pair)
    next_row = {True: 0, False: 0}
    signs: list[float] = []
    i = 0
    while i < p.size:
        causal = bool(abs(p[i]) < 1.0)
        pair = p[i].imag != 0.0
        xi = p[i] if causal else 1.0 / np.conj(p[i])
        rows.append((causal, next_row[causal], pair))
        signs.append(1.0 if pair or xi.real >= 0 else -1.0)
        next_row[causal] += 2 if pair else 1
        i += 2 if pair else 1
    n_params = sum(2 if pair else 1 for _, _, pair in rows)
    dPsi = np.zeros((n_params, n_theta, n_a + n_s))
    k = 0
    for (causal, first, pair), sign in zip(rows, signs):
        d = d_side[causal]
        for r in range(2 if pair else 1):
            if causal:
                dPsi[k, n_ac + 1 :, n_a:] = sign * d[first + r]
            else:
                dPsi[k, : n_ac + 1, n_inf:n_a] = sign * d[first + r][:, n_inf:]
            k += 1
    return Psi, dPsi


# --------------------------------------------------------------------------
# Public basis
# --------------------------------------------------------------------------

_RESPONSES = {"statespace": _statespace_responses, "kautz": _kautz_responses}


def orthonormal_basis(
    poles: ArrayLike,
    *,
    n_ac: int,
    n_c: int,
    n_inf: int = 0,
    construction: Construction = "statespace",
    **deprecated: Any,
) -> NDArray[np.float64]:
    """Real non-causal orthonormal basis functions sampled on the lag window.

    Parameters
    ----------
    poles : array_like of complex, shape (n,)
        Pole locations (see :func:`split_poles`): poles inside the unit
        circle give causal functions, poles outside give anti-causal
        functions. Complex poles must come in conjugate pairs; repeated poles
        are allowed. May be empty if ``n_inf > 0``.
    n_ac : int
        Number of anti-causal lags; the window starts at ``k = -n_ac``.
    n_c : int
        Number of strictly causal lags; the window ends at ``k = n_c``.
    n_inf : int, default 0
        Number of poles "at infinity" (anti-causal parameters ``xi_u = 0``).
        An improper inverse of relative degree ``d`` needs ``d + 1``.
    construction : {"statespace", "kautz"}, default "statespace"
        (Formerly ``method``, which still works with a DeprecationWarning.) Real construction: orthogonal state-space
        cascade, or closed-form Kautz functions filtered with :func:`scipy.signal.lfilter`.

    Returns
    -------
    Psi : ndarray of float64, shape (n_ac + n_c + 1, n_funcs)
        Column ``j`` is basis function ``j`` at the lags ``-n_ac, ..., n_c``
        (rows by increasing lag); ``n_funcs = n_inf + (number of poles)``.
        Columns: the ``n_inf`` at-infinity functions (the unit impulses at
        ``k = 0, -1, ..., -(n_inf - 1)``, in this order), then the anti-causal
        functions of the poles ``|p| > 1`` (in the order of ``xi_u`` from
        :func:`split_poles`), then the causal ones (order of ``xi_s``); a
        conjugate pair gives two consecutive real columns.

    Raises
    ------
    ValidationError
        If a pole is not finite, lies on the unit circle or has no conjugate
        partner, if ``n_ac``, ``n_c`` or ``n_inf`` is not a non-negative
        integer, if ``construction`` is unknown, or if there are no functions at
        all (no poles and ``n_inf == 0``).

    See Also
    --------
    split_poles : the parameters ``xi_s``, ``xi_u``.

    Notes
    -----
    The functions of eq. (6), made real (paper notes 3-5) and restricted to
    the window: ``Psi^T Psi = I`` only up to their energy outside it, and
    ``D = Psi Psi^T`` (eq. 7) is the same for both constructions. The maths
    and the constructions are in the module docstring (:mod:`ffid.kernels.basis`).

    Examples
    --------
    >>> Psi = orthonormal_basis([0.8, 1.25], n_ac=2, n_c=2, n_inf=1)
    >>> Psi.shape
    (5, 3)
    >>> Psi[:, 0]                     # the impulse at k = 0
    array([0., 0., 1., 0., 0.])
    """
    xi_s, xi_u = split_poles(poles)
    n_ac = as_nonneg_int(n_ac, "n_ac")
    n_c = as_nonneg_int(n_c, "n_c")
    n_inf = as_nonneg_int(n_inf, "n_inf")
    construction = renamed_keyword(deprecated, "method", "construction", construction, "statespace",
                                   where="orthonormal_basis")
    construction = as_choice(construction, "construction", CONSTRUCTIONS)  # type: ignore[assignment]
    xi_ac = np.concatenate([np.zeros(n_inf, dtype=np.complex128), xi_u])
    if xi_ac.size + xi_s.size == 0:
        raise ValidationError(
            "poles and n_inf must give at least one basis function; "
            "got no poles and n_inf=0"
        )
    return _on_window(_RESPONSES[construction], xi_ac, xi_s, n_ac, n_c)


def _on_window(
    responses: Callable[[NDArray[np.complex128], int], NDArray[np.float64]],
    xi_ac: NDArray[np.complex128],
    xi_s: NDArray[np.complex128],
    n_ac: int,
    n_c: int,
) -> NDArray[np.float64]:
    """The anti-causal functions of `xi_ac` (reflected in time) and the causal ones of `xi_s`
    on the lags ``-n_ac, ..., n_c``, in that column order."""
    n_a, n_s = xi_ac.size, xi_s.size
    Psi = np.zeros((n_ac + n_c + 1, n_a + n_s))
    if n_a:
        # Rows k = -n_ac, ..., 0 hold phi_c(1 - k), i.e. k' = n_ac + 1, ..., 1.
        Psi[: n_ac + 1, :n_a] = responses(xi_ac, n_ac + 1)[::-1]
    if n_s and n_c:
        Psi[n_ac + 1 :, n_a:] = responses(xi_s, n_c)
    return Psi
