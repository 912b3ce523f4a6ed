"""Analytic derivatives of the OBF basis by its poles (ffid.kernels.basis.basis_derivatives),
against central differences of :func:`orthonormal_basis` in the tuner's coordinates."""

from __future__ import annotations

import numpy as np
import pytest

from ffid.kernels import OBF
from ffid.kernels.basis import basis_derivatives, orthonormal_basis
from ffid.regression import LagWindow
from ffid.util.validation import ValidationError

CASE_I = [0.895 + 0.285j, 0.895 - 0.285j] * 2 + [1.054 + 0.153j, 1.054 - 0.153j] * 2


def _groups(poles: list[complex]) -> list[tuple[bool, bool, complex]]:
    """(causal, pair, xi) per group in the order of `poles`; xi of a pair in the upper half plane."""
    out, i = [], 0
    while i < len(poles):
        p = complex(poles[i])
        causal = abs(p) < 1
        xi = p if causal else 1 / np.conj(p)
        pair = p.imag != 0
        out.append((causal, pair, complex(xi.real, abs(xi.imag)) if pair else complex(xi.real, 0.0)))
        i += 2 if pair else 1
    return out


def _poles(groups: list[tuple[bool, bool, complex]]) -> list[complex]:
    out: list[complex] = []
    for causal, pair, xi in groups:
        p = xi if causal else 1 / np.conj(xi)
        out += [p, np.conj(p)] if pair else [complex(p.real, 0.0)]
    return out


def _central_differences(poles: list[complex], step: float = 1e-6, **window: int) -> np.ndarray:
    """d Psi by |xi| (and arg xi for a pair) of every group, by central differences."""
    groups = _groups(poles)
    rows = []
    for g, (causal, pair, xi) in enumerate(groups):
        for what in ("radius", "angle") if pair else ("radius",):
            sides = []
            for sign in (1.0, -1.0):
                r, a = abs(xi), np.angle(xi)
                if what == "radius":
                    r += sign * step
                else:
                    a += sign * step
                moved = r * np.exp(1j * a) if pair else complex(np.copysign(r, xi.real), 0.0)
                changed = list(groups)
                changed[g] = (causal, pair, moved)
                sides.append(orthonormal_basis(_poles(changed), construction="kautz", **window))
            rows.append((sides[0] - sides[1]) / (2 * step))
    return np.array(rows)


CASES = {
    "real causal": ([0.8], dict(n_ac=0, n_c=40)),
    "real anti-causal with n_inf": ([1.25], dict(n_ac=40, n_c=3, n_inf=2)),
    "negative real poles": ([-0.7, -1.6], dict(n_ac=30, n_c=30)),
    "causal pair": ([0.6 + 0.4j, 0.6 - 0.4j], dict(n_ac=2, n_c=60)),
    "anti-causal pair, lower member first": ([2.0 - 1.0j, 2.0 + 1.0j], dict(n_ac=50, n_c=0)),
    "Case I (pairs twice)": (CASE_I, dict(n_ac=200, n_c=200)),
    "mixed with repeats": ([-0.7, 0.5 + 0.3j, 0.5 - 0.3j, -1.6, 2.0 + 1j, 2 - 1j, 0.5 - 0.3j, 0.5 + 0.3j, -0.7],
                           dict(n_ac=50, n_c=40, n_inf=1)),
    "near the unit circle": ([0.99 * np.exp(0.05j), 0.99 * np.exp(-0.05j), 0.3], dict(n_ac=3, n_c=500)),
}


@pytest.mark.parametrize("name", list(CASES))
def test_derivatives_match_central_differences(name: str) -> None:
    poles, window = CASES[name]
    psi, d_psi = basis_derivatives(poles, **window)
    assert np.array_equal(psi, orthonormal_basis(poles, construction="kautz", **window))
    ref = _central_differences(poles, **window)
    assert d_psi.shape == ref.shape
    assert np.abs(d_psi - ref).max() <= 1e-7 * max(np.abs(ref).max(), 1.0)


def test_parameter_count_and_order() -> None:
    # groups in the order of the poles: a pair gives (radius, angle), a real pole its radius
    poles = [0.5, 1.5 + 0.5j, 1.5 - 0.5j, 0.2 + 0.1j, 0.2 - 0.1j]
    _, d_psi = basis_derivatives(poles, n_ac=20, n_c=20, n_inf=1)
    assert d_psi.shape == (5, 41, 6)
    causal_rows = slice(21, None)
    # the causal real pole's derivative lives on the causal lags only, the anti-causal pair's on k <= 0
    assert np.all(d_psi[0][:21] == 0) and np.any(d_psi[0][causal_rows] != 0)
    assert np.all(d_psi[1][causal_rows] == 0) and np.any(d_psi[1][:21] != 0)
    # the impulse of the pole at infinity (column 0) does not move
    assert np.all(d_psi[:, :, 0] == 0)


def test_orthonormality_is_kept_to_first_order() -> None:
    # Psi^T Psi = I on a window long enough, so d(Psi^T Psi) = dPsi^T Psi + Psi^T dPsi = 0
    psi, d_psi = basis_derivatives(CASE_I, n_ac=600, n_c=600)
    for d in d_psi:
        sym = d.T @ psi + psi.T @ d
        assert np.abs(sym).max() < 1e-9


def test_obf_method_matches_function() -> None:
    k = OBF(CASE_I, n_inf=1)
    w = LagWindow(30, 40)
    psi, d_psi = k.basis_derivatives(w)
    ref_psi, ref_d = basis_derivatives(CASE_I, n_ac=30, n_c=40, n_inf=1)
    assert np.array_equal(psi, k.basis(w)) and np.array_equal(d_psi, ref_d) and np.array_equal(psi, ref_psi)
    form = k.low_rank(psi)
    assert np.array_equal(form.factor, k.factor_form(w).factor)


@pytest.mark.parametrize("bad, message", [
    (dict(poles=[1.0], n_ac=2, n_c=2), "unit circle"),
    (dict(poles=[0.5 + 0.1j], n_ac=2, n_c=2), "conjugate"),
    (dict(poles=[0.5], n_ac=-1, n_c=2), "n_ac"),
    (dict(poles=[], n_ac=2, n_c=2), "at least one basis function"),
])
def test_bad_input(bad: dict, message: str) -> None:
    poles = bad.pop("poles")
    with pytest.raises(ValidationError, match=message):
        basis_derivatives(poles, **bad)
