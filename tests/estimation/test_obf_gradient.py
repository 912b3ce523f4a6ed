"""The marginal-likelihood gradient of OBF kernels with free poles: analytic basis derivatives
(ffid.kernels.basis.basis_derivatives) chained to the tuner's coordinates, against central
differences of the objective itself."""

import numpy as np
import pytest

from ffid import OBF
from ffid.estimation.tuning import _objective, _Parametrisation
from tests.estimation.common import rational_data

CASE_I = (0.895 + 0.285j, 0.895 - 0.285j) * 2 + (1.054 + 0.153j, 1.054 - 0.153j) * 2

KERNELS = {
    "pairs twice (Case I)": OBF(CASE_I, poles_bounds=None),
    "real poles both sides, n_inf": OBF((0.7, -0.4, 1.6, -2.5), n_inf=2, poles_bounds=None),
    "repeated real and pair": OBF((0.7, 0.7, 0.6 + 0.3j, 0.6 - 0.3j, 1.3 + 0.4j, 1.3 - 0.4j), n_inf=1,
                                  poles_bounds=None),
}


@pytest.fixture(scope="module")
def rational():
    num = np.poly([0.3, -0.5]) * 0.5
    den = np.poly([0.75 + 0.3j, 0.75 - 0.3j, 1.5]).real
    return rational_data(1, num, den)


@pytest.mark.parametrize("name", list(KERNELS))
@pytest.mark.parametrize("tune_noise", [False, True])
def test_gradient_matches_central_differences(rational, name, tune_noise):
    data, _ = rational
    par = _Parametrisation(KERNELS[name], 0.02, tune_noise)
    fun = _objective(par, data, "ml")
    rng = np.random.default_rng(3)
    x = np.clip(par.x0 + rng.uniform(-0.05, 0.05, par.x0.size), par.lower, par.upper)
    _, grad = fun(x)
    for i in range(x.size):
        step = np.zeros(x.size)
        step[i] = 1e-5
        fd = (fun(x + step)[0] - fun(x - step)[0]) / 2e-5
        assert grad[i] == pytest.approx(fd, rel=1e-5, abs=1e-5), par.coords[i].label
