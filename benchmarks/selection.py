"""Study: kernel="auto" (the prior chosen by cross-validation) on real and simulated data.

For each data set: one ``fit_fir(kernel="auto")`` on the estimation rows, its wall time
against one two-sided TC fit tuned by marginal likelihood on the same data, and the
validation fit % (``100 (1 - ||y - y_hat|| / ||y - mean y||)`` on held-out data of the
same system) of every candidate (refitted on all estimation rows at its tuned
hyperparameters), of the one chosen, and of scikit-learn's BayesianRidge on the same
regressor (``ffid.regression.regressor``, no intercept).

Data sets:

* ``cd``: the DaISy CD-player arm (``tests/data/cd_player_arm.dat``), inverse-model pair
  u = column 3 (first output), y = column 1 (first input); estimation on the first half,
  validation on the second, and the other way round; windows -20..40 and -100..100;
* ``case1``: Case I of the paper (N = 1000, -200..200), estimation seed [0, 0], validation
  data a second realisation [0, 1];
* ``case2``: the printer stand-in at Case II size (N = 3000, -500..500, 1001 taps),
  estimation on the estimation-task experiment, validation on the second task.

``--cv-tuning per-fold`` re-tunes every candidate on each training fold (the honest and
costlier variant) instead of using the all-rows hyperparameters.

Run:

    .venv/bin/python benchmarks/selection.py                 # cd and case1
    .venv/bin/python benchmarks/selection.py --sets cd --cv-tuning per-fold
    .venv/bin/python benchmarks/selection.py --sets case2
"""

from __future__ import annotations

import argparse
import math
import time
import warnings
from pathlib import Path

import numpy as np

from ffid.estimation import estimate, fit_fir
from ffid.estimation.selection import CANDIDATES, select_kernel
from ffid.kernels import TC, TwoSided
from ffid.regression import LagWindow, RegressionData, regressor
from ffid.regression.folds import Folds

CD_PLAYER = Path(__file__).resolve().parents[1] / "tests" / "data" / "cd_player_arm.dat"


def _fit(u, y, window, coef):
    e = y - regressor(u, window) @ coef
    d = y - y.mean()
    return 100 * (1 - math.sqrt(float(e @ e) / float(d @ d)))


def _bayesian_ridge(u, y, window):
    from sklearn.linear_model import BayesianRidge

    return BayesianRidge(fit_intercept=False).fit(regressor(u, window), y).coef_


def run(name, u_est, y_est, u_val, y_val, n_ac, n_c, cv_tuning):
    window = LagWindow(n_ac, n_c)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        estimate(RegressionData.from_signals(u_est, y_est, window), kernel=TwoSided(causal=TC(), anticausal=TC()),
                 tune="ml")
        t_tc = time.perf_counter() - t0
        t0 = time.perf_counter()
        if cv_tuning == "once":
            res = fit_fir(u_est, y_est, n_ac=n_ac, n_c=n_c, kernel="auto", rng=0)
            sel = res.selection
        else:
            data = RegressionData.from_signals(u_est, y_est, window)
            out = select_kernel(data, Folds.from_signals(u_est, y_est, window), cv_tuning="per-fold", rng=0)
            sel = out.selection
            res = estimate(data, kernel=out.kernel, noise_variance=out.noise_variance)
        t_auto = time.perf_counter() - t0
        br = _fit(u_val, y_val, window, _bayesian_ridge(u_est, y_est, window))
        data = RegressionData.from_signals(u_est, y_est, window)
        print(f"\n== {name}: window -{n_ac}..{n_c}, {data.n_samples} rows; kernel='auto' {t_auto:.1f} s, "
              f"one TC-ML fit {t_tc:.2f} s (ratio {t_auto / t_tc:.0f}); cv_tuning={cv_tuning}")
        print(f"{'candidate':14s} {'CV fit %':>9s} {'val fit %':>9s} {'time s':>7s} {'of it CV':>8s}")
        for c in sel.candidates:
            if c.failed:
                print(f"{c.name:14s} failed: {c.error}")
                continue
            coef = (fit_fir(u_est, y_est, n_ac=n_ac, n_c=n_c).coef if c.kernel is None else
                    estimate(data, kernel=c.kernel, noise_variance=c.noise_variance).coef)
            mark = " *" if c.chosen else ""
            print(f"{c.name:14s} {c.cv_fit:9.2f} {_fit(u_val, y_val, window, coef):9.2f} {c.seconds:7.2f} "
                  f"{c.cv_seconds:8.2f}{mark}")
        auto = _fit(u_val, y_val, window, res.coef)
        print(f"{'chosen':14s} {'':9s} {auto:9.2f}   ({sel.chosen.name})")
        print(f"{'BayesianRidge':14s} {'':9s} {br:9.2f}   auto - BayesianRidge = {auto - br:+.2f} points")


def cd_player(cv_tuning):
    d = np.loadtxt(CD_PLAYER)
    u, y = d[:, 2], d[:, 0]
    h = u.size // 2
    for n_ac, n_c in ((20, 40), (100, 100)):
        run("CD-player arm, first half -> second", u[:h], y[:h], u[h:], y[h:], n_ac, n_c, cv_tuning)
        run("CD-player arm, second half -> first", u[h:], y[h:], u[:h], y[:h], n_ac, n_c, cv_tuning)


def case1(cv_tuning):
    from ffid.cases.case1 import Case1Setup, _true_response, simulate_case1

    setup = Case1Setup()
    h = _true_response(setup)
    y_e, r_e = simulate_case1(np.random.default_rng([0, 0]), setup, h)
    y_v, r_v = simulate_case1(np.random.default_rng([0, 1]), setup, h)
    run("Case I", y_e, r_e, y_v, r_v, setup.n_ac, setup.n_c, cv_tuning)


def case2(cv_tuning):
    from ffid.cases.case2 import Case2Setup
    from ffid.cases.printer import printer_loop
    from ffid.feedforward import closed_loop_experiment

    setup = Case2Setup()
    loop = printer_loop(setup.printer)
    exps = [closed_loop_experiment(loop, task.reference(setup.dt), noise="reference",
                                   noise_variance=setup.noise_variance, rng=np.random.default_rng([0, i]))
            for i, task in enumerate(setup.tasks)]
    run("printer stand-in (Case II size)", exps[0].y, exps[0].r_measured, exps[1].y, exps[1].r_measured,
        setup.n_ac, setup.n_c, cv_tuning)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sets", default="cd,case1", help="comma-separated: cd, case1, case2")
    p.add_argument("--cv-tuning", choices=("once", "per-fold"), default="once")
    args = p.parse_args()
    print(f"candidates: {', '.join(CANDIDATES)}")
    for name in args.sets.split(","):
        {"cd": cd_player, "case1": case1, "case2": case2}[name.strip()](args.cv_tuning)


if __name__ == "__main__":
    main()
