"""Marginal likelihood, GCV and cross-validation as tuning criteria: held-out fit and cost.

Two data sets:

* ``cd-arm``: the CD-player arm (DaISy 96-007; u = column 1, y = column 3). Estimation on
  the first N samples (edges="valid"), validation on samples 1024..2047 (the simulated
  output ``Phi(u_val) theta`` against the measured one, fit% = 100 (1 - ||e|| / ||y - mean||)).
* ``case1``: Case I of the paper (``ffid.cases.case1``), N = 1000, n_ac = n_c = 200, white
  noise of variance 0.3; the fit of the impulse response, 100 (1 - ||theta - theta0|| / ||theta0||).

Each row: kernel, criterion, median fit, median seconds per tuning and evaluations of the
criterion (all starts). Run:

    PYTHONPATH=src python benchmarks/tuning_criteria.py cd-arm [path; default tests/data/cd_player_arm.dat]
    PYTHONPATH=src python benchmarks/tuning_criteria.py case1 [runs]
"""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

import numpy as np

import ffid
from ffid.signals import fit_percent

CRITERIA = ("ml", "gcv", "cv")


def _fit(u, y, kernel, criterion, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        res = ffid.fit_fir(u, y, kernel=kernel, tune=criterion, **kw)
        return res, time.perf_counter() - t0


def cd_arm(path: str | Path = Path(__file__).resolve().parents[1] / "tests" / "data" / "cd_player_arm.dat") -> None:
    d = np.loadtxt(path)
    u, y = d[:, 0], d[:, 2]
    uv, yv = u[1024:], y[1024:]
    print("| N (rows, n_theta) | kernel | criterion | held-out fit % | s | evaluations |")
    print("|---|---|---|---:|---:|---:|")
    for n, lag in ((1024, 100), (512, 125)):
        for name, kernel in (("TC", ffid.TC()), ("DC", ffid.kernels.DC()), ("Ridge", ffid.Ridge())):
            for criterion in CRITERIA:
                res, sec = _fit(u[:n], y[:n], kernel, criterion, n_ac=lag, n_c=lag, edges="valid")
                pred = res.predict(uv, edges="valid")
                fit = fit_percent(yv[lag: yv.size - lag], pred)
                nfev = sum(r.n_evaluations for r in res.tuning.starts)
                print(f"| {n} ({res.n_samples}, {res.window.n_theta}) | {name} | {criterion} | {fit:.1f} | "
                      f"{sec:.2f} | {nfev} |", flush=True)


def case1(runs: int = 20) -> None:
    from ffid.cases.case1 import Case1Setup, _true_response, simulate_case1  # noqa: PLC2701 (benchmark)

    setup = Case1Setup()
    h_long = _true_response(setup)
    half = setup.sim_half_length
    theta0 = h_long[half - setup.n_ac: half + setup.n_c + 1]
    print("| kernel | criterion | median fit % | mean fit % | median s | median evaluations |")
    print("|---|---|---:|---:|---:|---:|")
    for name, kernel in (("TC", ffid.TC()), ("DC", ffid.kernels.DC())):
        for criterion in CRITERIA:
            fits, secs, nfevs = [], [], []
            for run in range(runs):
                y, r = simulate_case1(np.random.default_rng([0, run]), setup, h_long)
                res, sec = _fit(y, r, kernel, criterion, n_ac=setup.n_ac, n_c=setup.n_c)
                fits.append(fit_percent(theta0, res.coef, centred=False))
                secs.append(sec)
                nfevs.append(sum(s.n_evaluations for s in res.tuning.starts))
            print(f"| {name} | {criterion} | {np.median(fits):.1f} | {np.mean(fits):.1f} | {np.median(secs):.2f} | "
                  f"{int(np.median(nfevs))} |", flush=True)


if __name__ == "__main__":
    which = sys.argv[1] if len(sys.argv) > 1 else "case1"
    if which == "cd-arm":
        cd_arm(*sys.argv[2:])
    else:
        case1(int(sys.argv[2]) if len(sys.argv) > 2 else 20)
