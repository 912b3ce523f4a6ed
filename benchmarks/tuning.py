"""Benchmark: marginal-likelihood tuning, ffid's compressed form against the direct N x N form.

For each size (Case I: N = 1000, n_theta = 401; Case II: N = 3000,
n_theta = 1001) and kernel (OBF with tuned scale and poles; TC and DC on both
sides with tuned scale, decay and correlation), both implementations start from the same point in
the same coordinates, in the same process:

* ffid: :func:`ffid.estimation.tuning.tune_kernel` on QR-compressed regression data, with
  its own optimiser;
* direct: L-BFGS-B with analytic gradients on the log-density of N(0, Phi D Phi^T + s I_N) by a Cholesky
  factorisation of the N x N covariance, and its gradient
  ``1/2 tr((a a^T - Sigma^-1) Phi D_h Phi^T)``.

It prints, per case, wall time of a full tuning, the number of objective
evaluations, the final log marginal likelihoods (they must agree), the
ratio direct / ffid of the wall times, and the ratio of the times per evaluation, and for TC the floor of ffid's route with its number of
evaluations: the QR compression plus, per evaluation, its two ``O(n_theta^3)`` LAPACK calls
alone (``dtpqrt``, ``dpotri``), timed in the same run. ffid's optimiser is its own choice (for two-sided TC at a
fixed noise variance, Newton with the exact Hessian; otherwise L-BFGS-B), so
the ratio includes the saving in evaluations. Run:

    .venv/bin/python benchmarks/tuning.py            # both sizes
    .venv/bin/python benchmarks/tuning.py --quick    # Case I size only
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.linalg
import scipy.optimize

import ffid
from ffid import DC, OBF, TC, LagWindow, RegressionData, regressor
from ffid.cases.case1 import CASE1_KERNEL_POLES
from ffid.estimation.tuning import _Parametrisation, tune_kernel


def _data(n, n_side, seed=0):
    rng = np.random.default_rng(seed)
    w = LagWindow(n_side, n_side)
    lags = w.lags
    theta0 = 0.2 * np.exp(-np.abs(lags) / 40.0) * np.cos(0.3 * lags)
    u = rng.standard_normal(n)
    y = regressor(u, w) @ theta0 + np.sqrt(0.3) * rng.standard_normal(n)
    return u, y, w


def _direct_objective(par, phi, y, window):
    """-log N(y; 0, Phi D Phi^T + s I) and its gradient, with N x N matrices."""
    scalar = {"log": lambda v: v, "logit": lambda v: v * (1 - v), "atanh": lambda v: 1 - v * v}
    n = len(y)

    def fun(x):
        kernel, s = par.kernel_at(x)
        sigma = phi @ kernel.matrix(window) @ phi.T
        sigma[np.diag_indices(n)] += s
        c = scipy.linalg.cho_factor(sigma, lower=True, check_finite=False)
        a = scipy.linalg.cho_solve(c, y, check_finite=False)
        logdet = 2 * np.sum(np.log(np.diag(c[0])))
        value = -0.5 * (y @ a + logdet + n * np.log(2 * np.pi))
        sig_inv = scipy.linalg.cho_solve(c, np.eye(n), check_finite=False)
        inner = phi.T @ (np.outer(a, a) - sig_inv) @ phi  # n_theta x n_theta
        grads = kernel.matrix_gradient(window)
        params = kernel.get_params()
        g = np.zeros(x.size)
        for i, co in enumerate(par.coords):
            if co.kind in scalar:
                g[i] = 0.5 * np.sum(inner * grads[co.hp]) * scalar[co.kind](params[co.hp])
            elif co.kind in ("radius", "angle"):
                step = np.zeros(x.size)
                step[i] = 1e-6
                dd = (par.kernel_at(x + step)[0].matrix(window) - par.kernel_at(x - step)[0].matrix(window)) / 2e-6
                g[i] = 0.5 * np.sum(inner * dd)
        return -value, -g

    return fun


def _lapack_per_evaluation(n, repeats=5):
    """Seconds of the two O(n^3) LAPACK calls of one TC evaluation with its Hessian, on one
    BLAS thread (as ffid runs them): dtpqrt of a triangle on a diagonal, then dpotri."""
    import scipy.linalg.lapack as lapack

    from ffid.util.blas import one_blas_thread

    rng = np.random.default_rng(0)
    b = np.asfortranarray(np.triu(rng.standard_normal((n, n + 1))))
    best = np.inf
    with one_blas_thread():
        for _ in range(repeats):
            lower = b.copy(order="F")
            top = np.zeros((n + 1, n + 1), order="F")
            top[np.arange(n), np.arange(n)] = 0.5
            t0 = time.perf_counter()
            r = lapack.dtpqrt(n, 32, top, lower, overwrite_a=1, overwrite_b=1)[0]
            lapack.dpotri(r[:n, :n], lower=0)
            best = min(best, time.perf_counter() - t0)
    return best


def _run(label, n, n_side, kernel, skip_direct=False):
    u, y, w = _data(n, n_side)
    t0 = time.perf_counter()
    data = RegressionData.from_signals(u, y, w)
    t_data = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = tune_kernel(data, kernel)
    t_ffid = time.perf_counter() - t0 + t_data
    nfev = res.starts[0].n_evaluations
    row = {"case": label, "kernel": kernel.name, "ffid_s": t_ffid, "ffid_evals": nfev, "ffid_lml": res.value,
           "build_s": t_data, "lapack_s": _lapack_per_evaluation(w.n_theta)}
    if skip_direct:
        return row
    phi = regressor(u, w)
    s0 = data.rss_ls / (data.n_samples - w.n_theta)
    par = _Parametrisation(kernel, s0, False)
    fun = _direct_objective(par, phi, y, w)
    t0 = time.perf_counter()
    out = scipy.optimize.minimize(fun, par.x0, jac=True, method="L-BFGS-B",
                                  bounds=list(zip(par.lower, par.upper)), options={"maxiter": 200})
    t_direct = time.perf_counter() - t0
    row.update(direct_s=t_direct, direct_evals=int(out.nfev), direct_lml=float(-out.fun),
               ratio=t_direct / t_ffid)
    return row


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="Case I size only")
    args = parser.parse_args()
    cases = [("Case I", 1000, 200)] + ([] if args.quick else [("Case II", 3000, 500)])
    kernels = [
        OBF(CASE1_KERNEL_POLES, poles_bounds=None),
        TC(1.0, 0.9),
        DC(1.0, 0.9, 0.5),
    ]
    import os

    print(f"ffid {ffid.__version__}; numpy {np.__version__}; times in s, same process, same start "
          f"(ffid: Newton for TC at fixed noise, else L-BFGS-B; direct: L-BFGS-B); load average at start "
          f"{' '.join(f'{v:.2f}' for v in os.getloadavg())}; OPENBLAS_NUM_THREADS="
          f"{os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}")
    header = (f"{'case':8} {'kernel':14} {'ffid s':>8} {'evals':>5} {'direct s':>9} {'evals':>5} {'ratio':>7} "
              f"{'per eval':>8}  {'lml ffid':>12} {'lml direct':>12}")
    print(header)
    print("-" * len(header))
    for label, n, side in cases:
        rows = []
        for kernel in kernels:
            r = _run(label, n, side, kernel)
            rows.append(r)
            print(f"{r['case']:8} {r['kernel']:14} {r['ffid_s']:8.3f} {r['ffid_evals']:5d} {r['direct_s']:9.2f} "
                  f"{r['direct_evals']:5d} {r['ratio']:7.1f} {r['ratio'] * r['ffid_evals'] / r['direct_evals']:8.1f}  "
                  f"{r['ffid_lml']:12.4f} {r['direct_lml']:12.4f}", flush=True)
        for r in rows:
            if r["kernel"] == "TC":
                floor = r["build_s"] + r["ffid_evals"] * r["lapack_s"]
                print(f"  {r['case']} TC floor: QR compression {r['build_s']:.3f} s + {r['ffid_evals']} evaluations x "
                      f"{1e3 * r['lapack_s']:.1f} ms (dtpqrt + dpotri alone) = {floor:.3f} s; direct / floor = "
                      f"{r['direct_s'] / floor:.1f} (the ratio if nothing but these calls took time)")
    print(f"load average at end {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    import warnings

    warnings.simplefilter("ignore", ffid.estimation.tuning.BoundaryWarning)
    main()
