"""
Pre-actuation: the inverse of a non-minimum-phase system
========================================================

A system ``T`` with a zero outside the unit circle has no stable causal inverse; its
bounded inverse is non-causal, so the feedforward ``F(q) r`` starts *before* the
reference does (pre-actuation, ``t < 0``). Here ``F`` is the exact stable inverse
(:func:`ffid.stable_inverse`), and ``T`` driven by the whole signal tracks the
reference; cut off at ``t = 0`` it does not.
"""

import numpy as np
from scipy.signal import lfilter

import ffid
from ffid.plotting import plot_feedforward, plot_signals

# %%
# ``T(z) = c (z - 1.25)(z - 0.3) / ((z - 0.8)(z - 0.5)(z + 0.2))``: one zero outside the
# circle (``T`` is non-minimum-phase), relative degree 1, ``c`` such that ``T(1) = 1``.
num = np.poly([1.25, 0.3])
den = np.poly([0.8, 0.5, -0.2])
num = num * np.polyval(den, 1.0) / np.polyval(num, 1.0)
inv = ffid.stable_inverse(num, den)
print(f"F = T^-1 on lags {inv.lags[0]}..{inv.lags[-1]}, "
      f"omitted tail energy {inv.omitted_energy:.1e}")

# %%
# A smooth move out and back (starting at ``t = 0``, at rest at the end) and its
# feedforward, on the extended axis ``t = -n_ac .. N-1+n_c``.
t = np.arange(100)
out, back = np.clip(t / 25, 0.0, 1.0), np.clip((t - 50) / 25, 0.0, 1.0)
r = out**3 * (10 - 15 * out + 6 * out**2) - back**3 * (10 - 15 * back + 6 * back**2)
ff = ffid.apply_fir(inv, r)
largest = np.abs(ff.pre_actuation).max()
print(f"{ff.pre_actuation.size} samples of pre-actuation, max |ff(t<0)| = {largest:.3f}")
fig_ff = plot_feedforward(ff.t, ff.values, reference=r)

# %%
# ``T`` applied to the feedforward, from its first sample, gives back the reference on
# ``t = 0..N-1``; without the pre-actuation (the same signal set to zero before
# ``t = 0``) the output does not follow the start of the move.
d = len(den) - len(num)                         # the delay of T (relative degree)
b = np.concatenate([np.zeros(d), num])
y_full = lfilter(b, den, ff.values)[ff.t >= 0][: r.size]
y_cut = lfilter(b, den, np.where(ff.t >= 0, ff.values, 0.0))[ff.t >= 0][: r.size]
print(f"max |r - y|: {np.abs(r - y_full).max():.1e} with pre-actuation, "
      f"{np.abs(r - y_cut).max():.3f} without")
fig_y = plot_signals(t, {"reference r": r, "y, with pre-actuation": y_full,
                                        "y, cut at t = 0": y_cut}, ylabel="output")
