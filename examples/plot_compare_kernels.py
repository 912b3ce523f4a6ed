"""
Compare kernels on validation data
==================================

Least squares against ReLS with the two-sided TC kernel (tuned by marginal likelihood),
the two-sided DC kernel (tuned by GCV) and the OBF kernel whose poles and order are found
from the data (``kernel="obf-auto"``), scored on a second experiment the models were not
fitted on.
"""

import numpy as np

import ffid
from ffid.cases.case1 import case1_inverse_system
from ffid.plotting import plot_compare
from ffid.systems import two_sided_impulse_response

num, den = case1_inverse_system()
h = two_sided_impulse_response(num, den, n_ac=400, n_c=400)
rng = np.random.default_rng(1)


def experiment(n):
    """One closed-loop record: measured output and noisy reference."""
    y_meas = rng.standard_normal(n)
    noise = np.sqrt(0.3) * rng.standard_normal(n)
    return y_meas, np.convolve(y_meas, h)[400:400 + n] + noise


(u, y), (u_val, y_val) = experiment(500), experiment(400)

# %%
# Four priors on the same window.
window = dict(n_ac=60, n_c=60)
models = {
    "LS": ffid.fit_fir(u, y, **window),
    "TC (ML)": ffid.fit_fir(u, y, **window, kernel=ffid.TC(), tune="ml"),
    "DC (GCV)": ffid.fit_fir(u, y, **window, kernel=ffid.DC(), tune="gcv"),
    "OBF from data": ffid.fit_fir(u, y, **window, kernel="obf-auto"),
}

# %%
# The table is best first; the figure shows measured against predicted on the
# validation record.
comparison = ffid.compare(models, u_val, y_val)
print(comparison)
fig = plot_compare(comparison, dt=0.05)
