"""The kernel contract: every registered kernel (tests/kernels/cases.py) on every window.

A symmetric PSD matrix; a factor form of the registered class whose factor
reproduces it; the solve routes of the registry; exact round trips through
``to_dict``/``kernel_from_dict`` and ``get_params``/``with_params``; analytic
gradients against central differences.
"""

from __future__ import annotations

import json

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ffid.estimation.solvers import choose_route
from ffid.estimation.tuning import _Parametrisation, tuning_route
from ffid.kernels import DC, SS, TC, Hyperparameter, Kernel, Ridge, kernel_from_dict
from ffid.kernels.factors import Diagonalised, LowRank, UpperTriangular
from ffid.regression import LagWindow, RegressionData
from tests.kernels.cases import WINDOWS, Case, assert_symmetric_psd, blocks, redrawn_kernels, window_params
from tests.kernels.cases import case_params as _case_params
from tests.kernels.cases import kernel_params as _kernel_params


KINDS = {"positive", "unit", "correlation", "poles"}


def _size(kernel: Kernel, window: LagWindow) -> int:
    """The kernel matrix's size: n_theta, times the number of inputs of a block kernel
    (ffid.kernels.Repeated, BlockDiagonal)."""
    return getattr(kernel, "n_blocks", 1) * window.n_theta
kernel_params = _kernel_params(blocks=True)


@kernel_params
@window_params
def test_matrix_symmetric_psd(kernel: Kernel, window: LagWindow) -> None:
    d = kernel.matrix(window)
    n = _size(kernel, window)
    assert d.shape == (n, n)
    assert d.dtype == np.float64
    assert_symmetric_psd(d)


@kernel_params
@window_params
def test_factor_reproduces_matrix(kernel: Kernel, window: LagWindow) -> None:
    d = kernel.matrix(window)
    f = kernel.factor(window)
    assert f.ndim == 2 and f.shape[0] == _size(kernel, window)
    assert np.all(np.isfinite(f))
    assert np.linalg.norm(f @ f.T - d) <= 1e-10 * np.linalg.norm(d)


@kernel_params
@window_params
def test_hyperparameter_round_trip(kernel: Kernel, window: LagWindow) -> None:
    again = kernel.with_params(**kernel.get_params())
    assert type(again) is type(kernel)
    np.testing.assert_array_equal(again.matrix(window), kernel.matrix(window))
    np.testing.assert_array_equal(again.factor(window), kernel.factor(window))
    assert [h.name for h in again.hyperparameters] == [h.name for h in kernel.hyperparameters]
    assert [(h.bounds, h.fixed) for h in again.hyperparameters] == [
        (h.bounds, h.fixed) for h in kernel.hyperparameters
    ]


@kernel_params
def test_with_no_params_is_identity(kernel: Kernel) -> None:
    w = WINDOWS["both"]
    np.testing.assert_array_equal(kernel.with_params().matrix(w), kernel.matrix(w))


@kernel_params
def test_to_dict_is_json(kernel: Kernel) -> None:
    text = json.dumps(kernel.to_dict())
    back = json.loads(text)
    assert isinstance(back, dict)
    assert "name" in back


@kernel_params
def test_hyperparameter_declarations(kernel: Kernel) -> None:
    hps = kernel.hyperparameters
    assert len(hps) >= 1
    names = [h.name for h in hps]
    assert len(set(names)) == len(names)
    assert set(kernel.get_params()) == set(names)
    for h in hps:
        assert isinstance(h, Hyperparameter)
        assert h.kind in KINDS
        assert isinstance(h.fixed, bool)
        low, high = h.bounds
        assert np.isfinite(low) and np.isfinite(high)  # strict JSON, finite transforms
        if h.fixed:
            assert low <= high
            continue
        assert low < high
        if h.kind == "poles":
            p = np.asarray(h.value)
            radii = np.where(np.abs(p) < 1, np.abs(p), 1 / np.abs(p))
            assert np.all((low <= radii) & (radii <= high))
        else:
            assert low <= h.value <= high


# ------------------------------------------------------------------ property tests


windows = st.builds(LagWindow, st.integers(0, 12), st.integers(0, 12))


@settings(deadline=None, max_examples=80)
@given(kernel=redrawn_kernels(), window=windows)
def test_property_standard_kernels_symmetric_psd(kernel: Kernel, window: LagWindow) -> None:
    d = kernel.matrix(window)
    assert d.shape == (_size(kernel, window),) * 2
    assert_symmetric_psd(d)
    ac, c = blocks(window)
    if not isinstance(kernel, Ridge):
        assert np.all(d[np.ix_(ac, c)] == 0.0)
    f = kernel.factor(window)
    assert np.all(np.isfinite(f))
    assert np.linalg.norm(f @ f.T - d) <= 1e-10 * np.linalg.norm(d)


@settings(deadline=None, max_examples=40)
@given(kernel=redrawn_kernels(), window=windows, factor=st.floats(0.1, 10.0))
def test_property_round_trip_and_scale(kernel: Kernel, window: LagWindow, factor: float) -> None:
    again = kernel.with_params(**kernel.get_params())
    np.testing.assert_array_equal(again.matrix(window), kernel.matrix(window))
    json.dumps(kernel.to_dict())
    if isinstance(kernel, (TC, DC, SS, Ridge)):
        scaled = kernel.with_params(scale=kernel.scale * factor)
        np.testing.assert_allclose(
            scaled.matrix(window), factor * kernel.matrix(window), rtol=1e-13, atol=1e-300
        )


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(k=redrawn_kernels(ranges={"unit": (0.05, 0.98)}), w=windows)
def test_every_kernel_matrix_is_symmetric_psd_and_factored(k, w):
    d = k.matrix(w)
    assert d.shape == (_size(k, w),) * 2
    assert np.all(np.isfinite(d))
    np.testing.assert_allclose(d, d.T, rtol=0, atol=1e-14 * max(1.0, np.abs(d).max()))
    eig = np.linalg.eigvalsh((d + d.T) / 2)
    assert eig.min() >= -1e-10 * max(eig.max(), 1e-300)
    f = k.factor(w)
    np.testing.assert_allclose(f @ f.T, d, rtol=0, atol=1e-9 * max(np.abs(d).max(), 1e-300))


# ------------------------------------------------------------------ factor forms and routes


case_params = _case_params(blocks=True)


def _moved(kernel: Kernel) -> dict[str, float]:
    """New values of every scalar hyperparameter, inside the kernel's bounds."""
    factor = {"positive": 1.5, "unit": 0.9, "correlation": 0.5}
    return {h.name: h.value * factor[h.kind] for h in kernel.hyperparameters if h.kind != "poles"}


def _declarations(kernel: Kernel) -> list[tuple]:
    return [(h.name, h.kind, np.asarray(h.value).tolist(), h.bounds, h.fixed) for h in kernel.hyperparameters]


def _given_bounds(d: dict) -> dict:
    """The ``*_bounds`` entries of a kernel's ``to_dict()``, parts of composite kernels nested."""
    return {k: _given_bounds(v) if isinstance(v, dict) else v for k, v in d.items()
            if k.endswith("_bounds") or isinstance(v, dict)}


def _assert_factor(factor: np.ndarray, d: np.ndarray) -> None:
    assert factor.ndim == 2 and factor.shape[0] == d.shape[0] and np.all(np.isfinite(factor))
    assert np.linalg.norm(factor @ factor.T - d) <= 1e-10 * np.linalg.norm(d)


@case_params
@window_params
def test_factor_form_is_the_registered_one_and_reproduces_the_matrix(case: Case, window: LagWindow) -> None:
    """L L^T = D for the form's factor; for an UpperTriangular form L is upper triangular; for a
    Diagonalised form F diag(w) F^T = D, its .upper too, and F does not depend on the
    hyperparameters; for a LowRank form with scale_of, D = scale B B^T with B fixed."""
    kernel = case.kernel
    d = kernel.matrix(window)
    form = kernel.factor_form(window)
    assert type(form) is case.form
    _assert_factor(form.matrix(), d)
    moved = kernel.with_params(**_moved(kernel)).factor_form(window)
    if isinstance(form, UpperTriangular):
        assert not np.any(np.tril(form.matrix(), -1))
        assert form.n == _size(kernel, window)
    if isinstance(form, Diagonalised):
        assert form.weights.shape == (_size(kernel, window),) and np.all(form.weights >= 0)
        assert np.linalg.norm(form.f @ np.diag(form.weights) @ form.f.T - d) <= 1e-10 * np.linalg.norm(d)
        np.testing.assert_array_equal(moved.f, form.f)
        assert not np.array_equal(moved.weights, form.weights)
        assert form.upper is not None
        upper = form.upper.matrix()
        assert not np.any(np.tril(upper, -1))
        _assert_factor(upper, d)
    if isinstance(form, LowRank):
        assert form.scale_of in (None, *case.scalar_names)
        if form.scale_of is not None:
            scale = kernel.get_params()[form.scale_of]
            np.testing.assert_allclose(scale * form.unit @ form.unit.T, d, rtol=1e-13,
                                       atol=1e-15 * np.abs(d).max())
            np.testing.assert_array_equal(moved.unit, form.unit)


@case_params
def test_choose_route_gives_the_registered_routes(case: Case) -> None:
    """On every window: the fit route (also GCV's), and the ML route with the kernel's free
    hyperparameters, with and without the noise variance, and with the tuner's own free set."""
    u = np.random.default_rng(3).standard_normal(60)
    for window in WINDOWS.values():
        form = case.kernel.factor_form(window)
        assert choose_route(form) == case.fit_route
        assert choose_route(form, criterion="gcv", free=case.free) == case.fit_route
        for free in (case.free, [*case.free, "noise_variance"]):
            assert choose_route(form, criterion="ml", free=free) == case.ml_route
        data = RegressionData.from_signals(u, np.roll(u, 1), window)
        free = [c.hp for c in _Parametrisation(case.kernel, 0.1, True).coords]
        assert set(free) == {*case.free, "noise_variance"}
        assert tuning_route(data, case.kernel, "ml", free)[0] == case.ml_route


@case_params
def test_to_dict_and_kernel_from_dict_round_trip_exactly(case: Case) -> None:
    kernel = case.kernel
    back = kernel_from_dict(json.loads(json.dumps(kernel.to_dict(), allow_nan=False)))
    assert type(back) is type(kernel)
    assert back == kernel
    assert _declarations(back) == _declarations(kernel)
    assert back.to_dict() == kernel.to_dict()
    for window in WINDOWS.values():
        np.testing.assert_array_equal(back.matrix(window), kernel.matrix(window))


@case_params
def test_with_params_and_get_params_round_trip(case: Case) -> None:
    kernel = case.kernel
    params = kernel.get_params()
    assert kernel.with_params(**params) == kernel
    moved = _moved(kernel)
    other = kernel.with_params(**moved)
    assert type(other) is type(kernel) and other != kernel
    got = other.get_params()
    assert list(got) == list(params)
    for name, value in got.items():
        if name in moved:
            assert value == moved[name]
        else:
            np.testing.assert_array_equal(value, params[name])
    # the bounds as given and the flags are kept (default bounds widen to contain a value)
    assert _given_bounds(other.to_dict()) == _given_bounds(kernel.to_dict())
    assert [(h.name, h.kind, h.fixed) for h in other.hyperparameters] == \
        [(h.name, h.kind, h.fixed) for h in kernel.hyperparameters]
    assert other.with_params(**params) == kernel


def _central_difference(make, value: float) -> tuple[np.ndarray, float]:
    """``(f(v + h) - f(v - h)) / 2h`` with ``h = 1e-6 |v|``, and ``h``."""
    h = 1e-6 * abs(value)
    return (make(value + h) - make(value - h)) / (2 * h), h


@case_params
@window_params
def test_matrix_gradient_against_central_differences(case: Case, window: LagWindow) -> None:
    kernel = case.kernel
    grads = kernel.matrix_gradient(window)
    assert set(grads) == set(case.scalar_names)
    params = kernel.get_params()
    d = kernel.matrix(window)
    for name in case.scalar_names:
        v = params[name]
        fd, _ = _central_difference(lambda x: kernel.with_params(**{name: x}).matrix(window), v)
        assert grads[name].shape == d.shape
        scale = max(np.abs(fd).max(), np.abs(d).max() / abs(v))
        np.testing.assert_allclose(grads[name], fd, rtol=1e-6, atol=1e-7 * scale, err_msg=name)


@_case_params(where=lambda c: c.form is Diagonalised)
@window_params
def test_weight_gradients_against_central_differences(case: Case, window: LagWindow) -> None:
    """dw/dh of a Diagonalised form against differences of its weights (F is fixed)."""
    kernel = case.kernel
    form = kernel.factor_form(window)
    assert set(form.gradients) == set(case.scalar_names)
    params = kernel.get_params()
    for name in case.scalar_names:
        v = params[name]
        fd, _ = _central_difference(lambda x: kernel.with_params(**{name: x}).factor_form(window).weights, v)
        scale = max(np.abs(fd).max(), np.abs(form.weights).max() / abs(v))
        np.testing.assert_allclose(form.gradients[name], fd, rtol=1e-6, atol=1e-7 * scale, err_msg=name)
