"""The noise-variance option, resolved in one place (ffid.estimation.noise)."""

import numpy as np
import pytest

from ffid import TC, ValidationError, fit_fir


def test_noise_estimate_needs_more_rows_than_coefficients():
    rng = np.random.default_rng(13)
    u, y = rng.standard_normal(20), rng.standard_normal(20)
    with pytest.raises(ValidationError, match="noise_variance='estimate' needs more regression rows"):
        fit_fir(u, y, n_ac=10, n_c=10, kernel=TC())
    # with a given noise variance ReLS works on short records
    res = fit_fir(u, y, n_ac=10, n_c=10, kernel=TC(), noise_variance=0.1)
    assert np.all(np.isfinite(res.coef))
    with pytest.raises(ValidationError, match="least squares needs at least n_theta=21"):
        fit_fir(u, y, n_ac=10, n_c=10, noise_variance=0.1)
