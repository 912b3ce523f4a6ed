import sys, warnings
import numpy as np
import ffid
from ffid.io import save_model
rng = np.random.default_rng(7)
u = rng.standard_normal(300)
y = np.convolve(u, [0.2, 1.0, 0.5, 0.25], mode="same") + 0.05 * rng.standard_normal(300)
out = sys.argv[1]
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    a = ffid.fit_fir(u, y, n_ac=3, n_c=6, kernel=ffid.TwoSided(causal=ffid.TC(), anticausal=ffid.DC(corr=-0.2)), tune="ml")
    save_model(a, f"{out}/format1_twosided_tuned.json", dt=0.001, command="ffid fit data.csv", include_cov=True)
    b = ffid.fit_fir(u, y, n_ac=3, n_c=6, kernel="obf-auto")
    save_model(b, f"{out}/format1_obf_auto.json", dt=0.001, command="ffid fit data.csv --poles auto")
    c = ffid.fit_fir(u, y, n_ac=3, n_c=6)
    save_model(c, f"{out}/format1_ls.json")
