"""Benchmark: each BLAS-heavy operation of ffid on 1 and 2 BLAS threads, idle and under a competing load.

The data are the Case II stand-in (the printer loop, ``ffid.cases.printer``; the
estimation task's smooth reference, N = 3000, n_ac = n_c = 500, 1001 taps). Each
operation runs with the policy of ``ffid.util.blas`` set to the thread count of its
column (and the process limited to it with threadpoolctl); a cell is the median of
``--repeat`` runs in milliseconds. "loaded": two busy processes (``python -c "while
True: pass"``) started by this script compete for the 2 cores. docs/threads.md
holds the table measured with it and the policy chosen from it.

Run:

    .venv/bin/python benchmarks/blas_threads.py            # 5 repeats
    .venv/bin/python benchmarks/blas_threads.py --quick    # 3 repeats
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings
from collections.abc import Callable

import numpy as np
from threadpoolctl import threadpool_limits

from _load import competing_load, load_average
from realistic import printer_record


def operations() -> list[tuple[str, str, Callable[[], object]]]:
    """``(policy operation, label, call)`` of each measured operation, on the Case II data."""
    from ffid.cases.case2 import Case2Setup, case2_kernel
    from ffid.cases.printer import printer_loop
    from ffid.estimation.solvers import TriangularData, kernel_solve
    from ffid.estimation.uncertainty import hyperparameter_uncertainty
    from ffid.frequency_band import frequency_band
    from ffid.kernels import SS, TC, TwoSided
    from ffid.kernels.factors import eig_factor
    from ffid.regression import RegressionData
    from ffid.regression.gram import regression_statistics
    from ffid.systems import fir_frequency_response

    u, y, window = printer_record()
    loop = printer_loop(Case2Setup().printer)
    s = 1e-3
    data = RegressionData.from_signals(u, y, window, compression="qr")
    tc = TwoSided(causal=TC(), anticausal=TC())
    ss = TwoSided(causal=SS(), anticausal=SS())
    obf = case2_kernel(loop)
    form = tc.factor_form(window)
    tri = TriangularData(data, form.f)
    sol_tc, sol_obf = kernel_solve(data, tc, s), kernel_solve(data, obf, s)
    cov = sol_tc.covariance()
    d_ss = ss.matrix(window)
    d_tc = tc.matrix(window) + 1e-9 * np.eye(window.n_theta)
    w = np.linspace(0, np.pi, 2000)
    return [
        ("qr", "QR compression, 3000 x 1002", lambda: RegressionData.from_signals(u, y, window, compression="qr")),
        ("gram", "FFT Gram statistics", lambda: regression_statistics(u, y, window)),
        ("solve", "solve, upper route (fixed TC)", lambda: kernel_solve(data, tc, s).coef),
        ("solve", "solve, triangular route (a TC-ML evaluation)", lambda: tri.solve(form.weights, s).log_ml),
        ("solve", "solve, low-rank route (OBF)", lambda: kernel_solve(data, obf, s).coef),
        ("solve", "solve, dense route (two-sided SS)", lambda: kernel_solve(data, ss, s).coef),
        ("covariance", "posterior covariance (TC, upper)", lambda: sol_tc.covariance()),
        ("covariance", "posterior covariance (OBF, low-rank)", lambda: sol_obf.covariance()),
        ("hessian", "ML Hessian + sigma points (TC, 4 hp)", lambda: hyperparameter_uncertainty(data, tc, s)),
        ("factor", "eigen factor, 1001 x 1001 (SS)", lambda: eig_factor(d_ss)),
        ("factor", "Cholesky, 1001 x 1001 (TC)", lambda: np.linalg.cholesky(d_tc)),
        ("frequency_response", "frequency response, 2000 frequencies", lambda: fir_frequency_response(sol_tc.coef, window.lags, w)),
        ("frequency_response", "frequency band, 2000 frequencies", lambda: frequency_band(window.lags, sol_tc.coef, cov, w)),
    ]


def timed(call: Callable[[], object], threads: int, op: str, repeat: int) -> float:
    """Median wall time in ms of `call` with `threads` BLAS threads for the process and for `op`."""
    from ffid.util.blas import blas_policy

    times = []
    with threadpool_limits(limits=threads, user_api="blas"), blas_policy({op: threads}):
        call()  # warm-up (caches, thread start-up)
        for _ in range(repeat):
            t0 = time.perf_counter()
            call()
            times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="3 repeats instead of --repeat")
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--load", type=int, default=2, help="busy processes of the loaded columns (default 2)")
    args = p.parse_args()
    repeat = 3 if args.quick else args.repeat
    warnings.simplefilter("ignore")
    ops = operations()
    rows: dict[str, list[float]] = {label: [] for _, label, _ in ops}
    print(f"load average before the idle runs: {load_average()}")
    for threads in (1, 2):
        for op, label, call in ops:
            rows[label].append(timed(call, threads, op, repeat))
    with competing_load(args.load):
        print(f"load average under the synthetic load ({args.load} busy processes), at its start: {load_average()}")
        for threads in (1, 2):
            for op, label, call in ops:
                rows[label].append(timed(call, threads, op, repeat))
        print(f"load average at its end: {load_average()}")
    print(f"\nmedian of {repeat} runs, ms\n")
    print("| operation (policy name) | idle, 1 thread | idle, 2 threads | loaded, 1 thread | loaded, 2 threads |")
    print("|---|---:|---:|---:|---:|")
    for op, label, _ in ops:
        i1, i2, l1, l2 = rows[label]
        print(f"| {label} (`{op}`) | {i1:.1f} | {i2:.1f} | {l1:.1f} | {l2:.1f} |")


if __name__ == "__main__":
    main()
