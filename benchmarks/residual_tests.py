"""Study: false-alarm rates of the residual tests of ffid.estimation.validation, at 1 %.

1. White residuals, independent of an AR(1) input (pole 0.8), 600 samples, M = 20 (whiteness)
   and M = 10 (independence): rejections of the Ljung-Box test, of the independence test
   ``S = N r^T T^{-1} r`` and of the unweighted ``N sum r(k)^2`` (which ignores the input's colour).
2. The whole route: a least-squares model with the true structure (lags -1..3) fitted on 800
   samples and checked on 800 fresh ones (the setting of
   tests/estimation/test_validation.py::test_residual_analysis_of_a_correct_model_rarely_rejects).

Run:

    .venv/bin/python benchmarks/residual_tests.py --runs 200
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy import signal, stats

from ffid import fit_fir
from ffid.estimation.validation import autocorrelation, cross_correlation, independence_test, ljung_box

THETA = np.array([0.3, 1.0, 0.5, -0.2, 0.1])  # lags -1..3


def _data(seed: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    return u, np.convolve(u, THETA)[1: n + 1] + 0.1 * rng.standard_normal(n)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=200)
    p.add_argument("--level", type=float, default=0.01)
    args = p.parse_args()
    level, runs = args.level, args.runs
    lb = ind = naive = 0
    for seed in range(runs):
        rng = np.random.default_rng([11, seed])
        e = rng.standard_normal(600)
        u = signal.lfilter([1.0], [1.0, -0.8], rng.standard_normal(600))
        lb += ljung_box(autocorrelation(e, 20), 600)[1] < level
        r = cross_correlation(e, u, 10)
        ind += independence_test(r, autocorrelation(u, 20), 600)[1] < level
        naive += stats.chi2.sf(600 * np.sum(r ** 2), r.size) < level
    limit = int(stats.binom.isf(1e-3, runs, level))
    print(f"{runs} runs at {level:g}; a correct test exceeds {limit} rejections with probability < 1e-3")
    print(f"1. white e, AR(1) u: Ljung-Box {lb}, independence S {ind}, unweighted sum {naive}")
    white = indep = 0
    for seed in range(runs):
        u, y = _data(100 + seed, 800)
        u2, y2 = _data(10_000 + seed, 800)
        ra = fit_fir(u, y, n_ac=1, n_c=3).residual_analysis(u2, y2, max_lag=20, level=level)
        white += not ra.white
        indep += not ra.independent
    print(f"2. LS model on held-out data: whiteness rejected {white}, independence rejected {indep}")


if __name__ == "__main__":
    main()
