"""
Fit an inverse model with a credible band
=========================================

The paper's backward setting: from a closed-loop experiment (reference ``r``, measured
output ``y``) estimate ``F ~ T^-1`` by the regression ``r = F(q) y + v`` on the lags
``-n_ac..n_c``. With the paper's OBF kernel (its scale tuned by marginal likelihood) the
estimate is the posterior mean, and ``res.std`` gives a band around it.
"""

import numpy as np

import ffid
from ffid.cases.case1 import CASE1_KERNEL_POLES, case1_inverse_system
from ffid.plotting import plot_impulse_response
from ffid.systems import two_sided_impulse_response

# %%
# Data: the true inverse ``T^-1`` of the paper's Case I (non-causal: ``T`` has zeros
# outside the unit circle), a white measured output and a noisy reference.
num, den = case1_inverse_system()          # T^-1(z), dt = 0.05 s
n_ac = n_c = 100
truth = two_sided_impulse_response(num, den, n_ac=n_ac, n_c=n_c)
h = two_sided_impulse_response(num, den, n_ac=400, n_c=400)
rng = np.random.default_rng(0)
y_meas = rng.standard_normal(600)
r = np.convolve(y_meas, h)[400:1000] + np.sqrt(0.3) * rng.standard_normal(600)

# %%
# Fit: ``u`` is the measured output, ``y`` the reference (docs/conventions.md).
res = ffid.fit_fir(y_meas, r, n_ac=n_ac, n_c=n_c, kernel=ffid.OBF(CASE1_KERNEL_POLES),
                   tune="ml", noise_variance="estimate")
ls = ffid.fit_fir(y_meas, r, n_ac=n_ac, n_c=n_c)
print(res.kernel)
for name, fit in (("least squares", ls), ("ReLS, OBF kernel", res)):
    err = np.linalg.norm(fit.coef - truth) / np.linalg.norm(truth)
    print(f"{name:18s} relative error {err:.3f}")

# %%
# The estimate with its 2-sigma band (``res.coef +- 2 res.std``, from the posterior
# covariance ``res.cov``); negative lags are the preview part of ``F``.
fig = plot_impulse_response(res, truth=truth, dt=0.05)
inside = np.mean(np.abs(res.coef - truth) <= 2 * res.std)
print(f"true taps inside the 2-sigma band: {inside:.0%}")
