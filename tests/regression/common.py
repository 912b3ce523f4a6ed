"""Helpers of the regression tests, independent of the library."""

import numpy as np


def phi_by_definition(u, n_ac, n_c, edges):
    """Phi[t, j] = u(t - k_j), zero outside the record (modulo its length for edges="periodic");
    independent of the library."""
    n = len(u)
    lags = range(-n_ac, n_c + 1)
    times = range(n) if edges in ("zero", "periodic") else range(n_c, n - n_ac)
    rows = []
    for t in times:
        if edges == "periodic":
            rows.append([u[(t - k) % n] for k in lags])
        else:
            rows.append([u[t - k] if 0 <= t - k < n else 0.0 for k in lags])
    return np.array(rows, dtype=float).reshape(len(times), n_ac + n_c + 1)
