"""Data shared by test modules of several packages: a short seeded record of a FIR system
with one preview tap, ``y(t) = 0.4 u(t+1) + u(t) + 0.5 u(t-1) + 0.25 u(t-2) + noise``."""

import numpy as np

N = 120
_RNG = np.random.default_rng(7)
U = _RNG.standard_normal(N)
Y = np.convolve(U, [0.4, 1.0, 0.5, 0.25])[1 : 1 + N] + 0.05 * _RNG.standard_normal(N)
