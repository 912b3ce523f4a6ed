"""The analytic gradient of GCV (:func:`ffid.estimation.evidence.gcv_gradient`) and GCV tuning on it.

The value is checked against :func:`ffid.estimation.evidence.gcv_value` and a direct
``N x N`` computation with the formed regressor, the gradient against central differences
of ``log GCV`` in the optimiser's coordinates; tuning on it must reach the optimum of the
tuning by differences in fewer evaluations.
"""

import warnings

import numpy as np
import pytest

from ffid import LagWindow, RegressionData, regressor
from ffid.estimation import tuning
from ffid.estimation.evidence import gcv_gradient, gcv_value
from ffid.estimation.solvers import kernel_solve
from ffid.estimation.tuning import BoundaryWarning, _general_objective, _Parametrisation, tune_kernel
from ffid.kernels import DC, OBF, SS, TC, Ridge, TwoSided
from tests.kernels.cases import pair

#: Every kind of scalar hyperparameter, one- and two-sided, a sum, a singular D (OBF).
KERNELS = {
    "tc": TC(scale=0.8, decay=0.75),
    "dc": DC(scale=0.5, decay=0.7, corr=-0.6),
    "two-sided-tc": TwoSided(causal=TC(2.0, 0.8), anticausal=TC(0.3, 0.6)),
    "two-sided-dc": TwoSided(causal=DC(1.0, 0.8, 0.5), anticausal=DC(0.2, 0.5, 0.3)),
    "ridge": Ridge(scale=0.3),
    "ss": SS(scale=3.0, decay=0.85),
    "sum": TC(scale=0.6, decay=0.7) + Ridge(scale=0.05),
    "obf-free-poles": OBF(poles=pair(0.7, 1.0) + [1.25], n_inf=1, poles_bounds=(0.1, 0.95)),
}
#: Kernels with an invertible D (every other one here is singular or nearly so).
INVERTIBLE = {"ridge", "sum"}


def signals(seed=3, n=160):
    rng = np.random.default_rng(seed)
    w = LagWindow(4, 8)
    u = rng.standard_normal(n)
    theta = np.where(w.lags < 0, 0.3 * 0.5 ** np.abs(w.lags), 0.8 ** np.abs(w.lags) * np.cos(0.6 * w.lags))
    y = regressor(u, w) @ theta + 0.2 * rng.standard_normal(n)
    return u, y, w


@pytest.fixture(scope="module")
def problem():
    u, y, w = signals()
    return RegressionData.from_signals(u, y, w), regressor(u, w), y


def direct_gcv(phi, y, d, s, invertible):
    """``N ||y - H y||^2 / (N - tr H)^2`` with the hat matrix formed: the D-form
    ``H = Phi D Phi^T (Phi D Phi^T + s I)^{-1}`` and, for an invertible D, also
    ``Phi (Phi^T Phi + s D^{-1})^{-1} Phi^T``."""
    n_rows = phi.shape[0]
    pdp = phi @ d @ phi.T
    h = pdp @ np.linalg.inv(pdp + s * np.eye(n_rows))
    if invertible:
        h2 = phi @ np.linalg.solve(phi.T @ phi + s * np.linalg.inv(d), phi.T)
        np.testing.assert_allclose(h2, h, atol=1e-9)
    e = y - h @ y
    return n_rows * float(e @ e) / (n_rows - np.trace(h)) ** 2


@pytest.mark.parametrize("name", list(KERNELS))
@pytest.mark.parametrize("s", [0.04, 1.0])
def test_value_matches_gcv_value_and_the_direct_computation(problem, name, s):
    data, phi, y = problem
    assert phi.shape[0] == data.n_samples
    kernel = KERNELS[name]
    d = kernel.matrix(data.window)
    value, grads = gcv_gradient(data, d, s, {})
    assert grads == {}
    assert value == pytest.approx(gcv_value(kernel_solve(data, kernel, s)), rel=1e-10)
    assert value == pytest.approx(direct_gcv(phi, y, d, s, name in INVERTIBLE), rel=1e-8)


@pytest.mark.parametrize("name", [n for n in KERNELS if n != "obf-free-poles"])
def test_natural_gradient_matches_the_direct_computation(problem, name):
    """``d log GCV / dh`` against central differences of the direct N x N GCV in ``h``."""
    data, phi, y = problem
    kernel = KERNELS[name]
    s = 0.04
    _, grads = gcv_gradient(data, kernel.matrix(data.window), s, kernel.matrix_gradient(data.window))
    params = kernel.get_params()
    for h, g in grads.items():
        step = 1e-4 * abs(params[h])
        up = kernel.with_params(**{h: params[h] + step}).matrix(data.window)
        dn = kernel.with_params(**{h: params[h] - step}).matrix(data.window)
        fd = (np.log(direct_gcv(phi, y, up, s, False)) - np.log(direct_gcv(phi, y, dn, s, False))) / (2 * step)
        assert g == pytest.approx(fd, rel=1e-4, abs=1e-6), h


@pytest.mark.parametrize("name", list(KERNELS))
@pytest.mark.parametrize("shift", [0.0, 0.4, -0.7])
def test_objective_gradient_matches_central_differences_in_the_optimiser_coordinates(problem, name, shift):
    data, _, _ = problem
    s = 0.04
    par = _Parametrisation(KERNELS[name], s, False)
    fun = _general_objective(par, data, "gcv")
    assert getattr(fun, "log_gradient", False)
    x = np.clip(par.x0 + shift, par.lower + 1e-3, par.upper - 1e-3)
    value, grad = fun(x)
    kernel, _ = par.kernel_at(x)
    exact = gcv_value(kernel_solve(data, kernel, s))
    assert value == pytest.approx(exact, rel=1e-10)  # GCV itself, up to rounding
    assert fun.value(x) == exact  # the value a tuning keeps: as before

    def log_gcv(z):
        k, _ = par.kernel_at(z)
        return np.log(gcv_value(kernel_solve(data, k, s)))

    for i in range(x.size):
        step = np.zeros(x.size)
        step[i] = 1e-5
        fd = (log_gcv(x + step) - log_gcv(x - step)) / 2e-5
        assert grad[i] == pytest.approx(fd, rel=1e-4, abs=1e-7), par.coords[i].label


def test_kernels_without_a_matrix_gradient_keep_differences(problem, monkeypatch):
    data, _, _ = problem

    def missing(self, window):
        raise NotImplementedError("no analytic matrix gradient")

    monkeypatch.setattr(TC, "matrix_gradient", missing)
    par = _Parametrisation(KERNELS["tc"], 0.04, False)
    fun = _general_objective(par, data, "gcv")
    assert not getattr(fun, "log_gradient", False)
    assert isinstance(fun(par.x0), float)
    # and tuning still runs, on differences
    assert np.isfinite(tuned(data, KERNELS["tc"]).value)


def tuned(data, kernel):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        return tune_kernel(data, kernel, criterion="gcv")


@pytest.mark.parametrize("name", ["tc", "dc", "two-sided-tc", "two-sided-dc", "ss", "sum"])
def test_tuning_reaches_the_optimum_of_differences_in_fewer_evaluations(problem, name, monkeypatch):
    data, _, _ = problem
    kernel = KERNELS[name]
    new = tuned(data, kernel)
    with monkeypatch.context() as m:
        m.setattr(tuning, "_has_gcv_gradient", lambda par, window: False)
        old = tuned(data, kernel)
    assert new.value == pytest.approx(old.value, rel=1e-6)
    assert all(r.converged for r in new.starts)
    assert sum(r.n_evaluations for r in new.starts) < sum(r.n_evaluations for r in old.starts)
    # the stored value is GCV itself (lower is better) at the tuned kernel
    assert new.value == pytest.approx(gcv_value(kernel_solve(data, new.kernel, new.noise_variance)), rel=1e-10)


@pytest.mark.parametrize("name", ["two-sided-dc", "obf-free-poles"])
def test_stationarity_check_uses_the_analytic_gradient(problem, name, monkeypatch):
    """The projected gradient of ``N/2 log GCV`` is the analytic one; it agrees with the
    central differences that the check used before."""
    data, _, _ = problem
    par = _Parametrisation(KERNELS[name], 0.04, False)
    x = np.clip(par.x0 + 0.3, par.lower + 1e-3, par.upper - 1e-3)
    analytic = tuning._StartEvaluations(_general_objective(par, data, "gcv"))
    assert analytic.log_gradient
    with monkeypatch.context() as m:
        m.setattr(tuning, "_has_gcv_gradient", lambda par, window: False)
        differences = tuning._StartEvaluations(_general_objective(par, data, "gcv"))
    assert not differences.log_gradient
    pg = tuning._projected_gradient(analytic, par, x, "gcv", data.n_samples)
    ref = tuning._projected_gradient(differences, par, x, "gcv", data.n_samples)
    assert pg > 1e-2
    assert pg == pytest.approx(ref, rel=1e-4)
