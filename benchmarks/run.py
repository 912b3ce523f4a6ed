"""Benchmark: ffid's compressed estimation against a direct dense implementation, by size.

Sizes (N samples, n_theta = n_ac + n_c + 1 with n_ac = n_c): Case I (1000, 401),
Case II (3000, 1001), (1e5, 2001), (1e6, 4001). The data are synthetic at every
size (white-noise input, a decaying two-sided response, noise variance 0.3, seed 0),
so the sizes compare like with like; ``edges="zero"``.

Tasks, each in its own subprocess (so the peak resident memory, ``ru_maxrss``,
belongs to that task; it includes the interpreter and the data, about 100 MB):

* ``build``: the regression data. ffid: ``RegressionData.from_signals`` (compression
  "auto": QR when [Phi y] fits in 256 MiB, FFT Gram otherwise). Direct: form Phi,
  ``Phi^T Phi`` and ``Phi^T y`` (normal equations).
* ``fit TC``: ReLS with a fixed two-sided TC kernel and sigma^2 = 0.3, from the
  built data (build not timed). Direct: ``solve(D Phi^T Phi + s I, D Phi^T y)``.
* ``OBF ML``: OBF kernel on the Case I poles, scale tuned by marginal likelihood.
  Direct: the same L-BFGS-B on ``log N(y; 0, Phi D Phi^T + s I_N)`` with N x N
  matrices (``benchmarks/tuning.py``), only up to N = 3000.
* ``TC ML``: ``ffid.estimation.tuning.tune_kernel`` on a two-sided TC kernel (4 hyperparameters);
  direct as for OBF. The ``e2e`` column is build + tuning for ffid, the issue's target.

Direct runs that would need more than ~8 GB or ~5 min are skipped and marked so.
Run:

    .venv/bin/python benchmarks/run.py            # all sizes
    .venv/bin/python benchmarks/run.py --quick    # Case I and Case II sizes only
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
import warnings

import numpy as np

SIZES = [("Case I", 1000, 200), ("Case II", 3000, 500), ("1e5", 100_000, 1000), ("1e6", 1_000_000, 2000)]
TASKS = ["build", "fit TC", "OBF ML", "TC ML"]
DIRECT_MEMORY_LIMIT = 8e9      # bytes
DIRECT_FLOP_LIMIT = 1e12       # ~5 min on a shared 2-core machine
DIRECT_ML_MAX_N = 3000
TIMEOUT = {"ffid": 900, "direct": 300}
NOISE = 0.3


def _data(n, side, seed=0):
    import scipy.signal

    from ffid import LagWindow

    rng = np.random.default_rng(seed)
    w = LagWindow(side, side)
    lags = w.lags
    theta0 = 0.2 * np.exp(-np.abs(lags) / 40.0) * np.cos(0.3 * lags)
    u = rng.standard_normal(n)
    # y(t) = sum_k theta_k u(t - k), zeros outside the record (edges="zero").
    y = scipy.signal.fftconvolve(u, theta0)[side : side + n] + np.sqrt(NOISE) * rng.standard_normal(n)
    return u, y, w


def _kernels():
    from ffid import OBF, TC, TwoSided
    from ffid.cases.case1 import CASE1_KERNEL_POLES

    return {
        "fixed_tc": TwoSided(causal=TC(1e-2, 0.95), anticausal=TC(1e-2, 0.95)),
        "obf": OBF(CASE1_KERNEL_POLES, scale=1.0),  # poles fixed, scale free
        "tc": TwoSided(causal=TC(1e-2, 0.95), anticausal=TC(1e-2, 0.95)),
    }


def _maxrss_bytes():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def _child(impl, task, n, side):
    """Run one task; print a JSON line with seconds, peak RSS and a check value."""
    import scipy.linalg
    import scipy.optimize

    import ffid
    from ffid import RegressionData, estimate, regressor
    from ffid.estimation.tuning import BoundaryWarning, _Parametrisation, tune_kernel

    warnings.simplefilter("ignore", BoundaryWarning)
    k = _kernels()
    # Warm-up on a tiny problem (loads LAPACK/FFT code paths), then the timed run.
    uw, yw, ww = _data(60, 5)
    dw = RegressionData.from_signals(uw, yw, ww)
    estimate(dw, kernel=k["fixed_tc"], noise_variance=NOISE)
    regressor(uw, ww).T @ regressor(uw, ww)
    u, y, w = _data(n, side)
    out = {"impl": impl, "task": task, "n": n, "n_theta": w.n_theta}
    if impl == "ffid":
        t0 = time.perf_counter()
        data = RegressionData.from_signals(u, y, w)
        t_build = time.perf_counter() - t0
        out["method"] = data.compression
        t0 = time.perf_counter()
        if task == "build":
            out["check"] = data.yty
        elif task == "fit TC":
            out["check"] = float(np.linalg.norm(estimate(data, kernel=k["fixed_tc"], noise_variance=NOISE).coef))
        elif task == "OBF ML":
            out["check"] = tune_kernel(data, k["obf"], noise_variance=NOISE).value
        elif task == "TC ML":
            out["check"] = tune_kernel(data, k["tc"], noise_variance=NOISE).value
        t_task = time.perf_counter() - t0
        out["seconds"] = t_build if task == "build" else t_task
        out["e2e"] = t_build + (0.0 if task == "build" else t_task)
    else:
        t0 = time.perf_counter()
        phi = regressor(u, w)
        g = phi.T @ phi
        c = phi.T @ y
        t_build = time.perf_counter() - t0
        t0 = time.perf_counter()
        if task == "build":
            out["check"] = float(y @ y)
        elif task == "fit TC":
            d = k["fixed_tc"].matrix(w)
            a = d @ g
            a[np.diag_indices_from(a)] += NOISE
            out["check"] = float(np.linalg.norm(np.linalg.solve(a, d @ c)))
        else:
            sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
            from tuning import _direct_objective  # benchmarks/tuning.py

            kernel = k["obf"] if task == "OBF ML" else k["tc"]
            par = _Parametrisation(kernel, NOISE, False)
            raw = _direct_objective(par, phi, y, w)

            def fun(x):
                # Where Sigma = Phi D Phi^T + s I is not numerically positive definite (a trial
                # step to a huge scale), return a large value so the line search backs off.
                try:
                    return raw(x)
                except np.linalg.LinAlgError:
                    return 1e20, np.zeros(x.size)
            res = scipy.optimize.minimize(fun, par.x0, jac=True, method="L-BFGS-B",
                                          bounds=list(zip(par.lower, par.upper)),
                                          options={"maxiter": 200})
            out["check"] = float(-res.fun)
        t_task = time.perf_counter() - t0
        out["seconds"] = t_build if task == "build" else t_task
        out["e2e"] = t_build + (0.0 if task == "build" else t_task)
    out["peak_bytes"] = _maxrss_bytes()
    out["ffid_version"] = ffid.__version__
    print(json.dumps(out))


def _direct_skip(task, n, n_theta):
    mem = n * n_theta * 8 + 3 * n_theta**2 * 8
    flops = 2 * n * n_theta**2
    if task in ("OBF ML", "TC ML") and n > DIRECT_ML_MAX_N:
        return f"skip: N x N (N={n:.0e}) ~{8 * n * n * 3 / 1e9:.0f} GB"
    if mem > DIRECT_MEMORY_LIMIT:
        return f"skip: Phi {mem / 1e9:.0f} GB"
    if flops > DIRECT_FLOP_LIMIT:
        return f"skip: ~{flops / 1e9:.0f} GFLOP"
    return None


def _run(impl, task, n, side):
    cmd = [sys.executable, os.path.abspath(__file__), "--child", impl, task, str(n), str(side)]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT[impl])
    except subprocess.TimeoutExpired:
        return {"error": f"timeout > {TIMEOUT[impl]} s"}
    if proc.returncode != 0:
        return {"error": "failed: " + proc.stderr.strip().splitlines()[-1][:60]}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _fmt_t(r):
    return f"{r['seconds']:9.3f}" if "seconds" in r else f"{'-':>9}"


def _fmt_m(r):
    return f"{r['peak_bytes'] / 2**20:8.0f}" if "peak_bytes" in r else f"{'-':>8}"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="Case I and Case II sizes only")
    parser.add_argument("--sizes", nargs="+", choices=[label for label, _, _ in SIZES],
                        help="run only these sizes (in the order given)")
    parser.add_argument("--child", nargs=4, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        impl, task, n, side = args.child
        _child(impl, task, int(n), int(side))
        return
    sizes = SIZES[:2] if args.quick else SIZES
    if args.sizes:
        sizes = [next(s for s in SIZES if s[0] == label) for label in args.sizes]
    import ffid

    print(f"ffid {ffid.__version__}; numpy {np.__version__}; {os.cpu_count()} CPUs; "
          f"load average at start {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")
    print("times in s (task only; e2e = build + task for ffid); peak = max RSS of the task's process in MiB")
    header = (f"{'size':8} {'N':>8} {'n_th':>5} {'task':7} {'path':5} {'ffid s':>9} {'e2e s':>8} {'peak':>8} "
              f"{'direct s':>9} {'peak':>8} {'ratio':>7}  check (ffid / direct)")
    print(header)
    print("-" * len(header))
    for label, n, side in sizes:
        n_theta = 2 * side + 1
        for task in TASKS:
            f = _run("ffid", task, n, side)
            skip = _direct_skip(task, n, n_theta)
            d = {"error": skip} if skip else _run("direct", task, n, side)
            ratio = f"{d['seconds'] / f['seconds']:7.1f}" if "seconds" in f and "seconds" in d else f"{'-':>7}"
            check = f"{f.get('check', float('nan')):.6g} / " + (f"{d['check']:.6g}" if "check" in d else d["error"])
            e2e = f"{f['e2e']:8.2f}" if "e2e" in f else f"{'-':>8}"
            path = f.get("method", "-")
            line = (f"{label:8} {n:8d} {n_theta:5d} {task:7} {path:5} {_fmt_t(f)} {e2e} {_fmt_m(f)} "
                    f"{_fmt_t(d)} {_fmt_m(d)} {ratio}  {check}")
            if "error" in f:
                line += f"  [ffid {f['error']}]"
            print(line, flush=True)
    print(f"load average at end {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")


if __name__ == "__main__":
    main()
