"""Study: OBF poles found from the data, by the impulse route and by the FRF route, side by side.

Case I (paper VI-A): for each Monte Carlo run ``i`` (data from
``default_rng([seed, i])``, as in ``ffid reproduce case1``) both routes of
:func:`ffid.estimation.polesearch.find_obf_kernel` run on the same data, and the fit% of the
resulting ReLS estimate against the true response is recorded, with the
order chosen (``(n_causal, n_anticausal, n_inf)`` for the impulse route,
``(n_poles, n_inf)`` for the FRF route) and the wall time of the search.
Beside them: the OBF kernel at the true
poles of ``T^{-1}`` (scale tuned) and at the paper's poles (fixed).

Case II (the printer stand-in): one experiment (seed 0, as
``ffid reproduce case2``); ``||e||_2`` of the feedforward of each route on
both tasks, beside least squares.

Run:

    .venv/bin/python benchmarks/pole_routes.py --runs 20 --jobs 2
    .venv/bin/python benchmarks/pole_routes.py --runs 200 --jobs 2 --no-case2
    .venv/bin/python benchmarks/pole_routes.py --runs 20 --criterion ml --no-case2   # no BIC penalty
"""

from __future__ import annotations

import argparse
import functools
import time
import warnings
from collections import Counter

import numpy as np

from ffid.cases.case1 import Case1Setup, _true_response, case1_inverse_system, case1_kernel, fit_percent, simulate_case1
from ffid.estimation import estimate
from ffid.kernels import OBF
from ffid.montecarlo import monte_carlo
from ffid.estimation.polesearch import find_obf_kernel
from ffid.estimation.frf import frf_estimate
from ffid.regression import RegressionData
from ffid.estimation.tuning import BoundaryWarning


def _case1_run(i, rng, *, setup, h_long, theta0, criterion):
    y, r = simulate_case1(rng, setup, h_long)
    data = RegressionData.from_signals(y, r, setup.window)
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        for route in ("impulse", "frf"):
            t0 = time.perf_counter()
            search = find_obf_kernel(data, frf=frf_estimate(y, r) if route == "frf" else None,
                                     criterion=criterion)
            res = estimate(data, kernel=search.kernel, noise_variance=search.noise_variance)
            out[route] = (fit_percent(res.coef, theta0), time.perf_counter() - t0,
                          search.best.order + (search.best.n_inf,))
        _, den = case1_inverse_system(dt=setup.dt)
        true = estimate(data, kernel=OBF(tuple(np.roots(den))), tune="ml")
        out["true poles (scale ML)"] = (fit_percent(true.coef, theta0), np.nan, None)
        paper = estimate(data, kernel=case1_kernel())
        out["paper poles (fixed)"] = (fit_percent(paper.coef, theta0), np.nan, None)
    return out


def case1(runs: int, jobs: int, seed: int, criterion: str) -> None:
    setup = Case1Setup()
    h_long = _true_response(setup)
    half = setup.sim_half_length
    theta0 = h_long[half - setup.n_ac : half + setup.n_c + 1]
    t0 = time.perf_counter()
    rows = monte_carlo(functools.partial(_case1_run, setup=setup, h_long=h_long, theta0=theta0,
                                         criterion=criterion), runs, seed=seed, jobs=jobs)
    wall = time.perf_counter() - t0
    print(f"Case I, {runs} runs (seed {seed}, {jobs} job(s), order criterion {criterion!r}, {wall:.0f} s wall)")
    print(f"{'kernel':<24} {'median fit %':>12} {'mean fit %':>10} {'min fit %':>9} {'s / run':>8}  orders chosen")
    for name in rows[0]:
        fits = np.array([row[name][0] for row in rows])
        secs = np.array([row[name][1] for row in rows])
        orders = Counter(row[name][2] for row in rows if row[name][2] is not None)
        top = ", ".join(f"{o}: {c}" for o, c in orders.most_common(3))
        sec = "-" if np.all(np.isnan(secs)) else f"{np.median(secs):.2f}"
        print(f"{name:<24} {np.median(fits):12.2f} {np.mean(fits):10.2f} {np.min(fits):9.2f} "
              f"{sec:>8}  {top}")


def case2() -> None:
    from ffid.cases.case2 import LS, Case2Setup, run_case2
    from ffid.cases.printer import printer_loop
    from ffid.feedforward.loop import closed_loop_experiment

    setup = Case2Setup()
    loop = printer_loop(setup.printer)
    r1 = setup.estimation_task.reference(setup.dt)
    # the same experiment as run_case2(seed=0)
    exp = closed_loop_experiment(loop, r1, noise="reference", noise_variance=setup.noise_variance,
                                 rng=np.random.default_rng([0, 0]))
    frf = frf_estimate(exp.y, exp.r_measured)
    seconds = {}

    def timed(name, fn):
        def run(data):
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", BoundaryWarning)
                res = fn(data)
            seconds[name] = time.perf_counter() - t0
            return res
        return run

    estimators = {
        LS: timed(LS, lambda d: estimate(d)),
        "OBF from data, impulse": timed("OBF from data, impulse", lambda d: estimate(d, kernel="obf-auto")),
        "OBF from data, frf": timed("OBF from data, frf", lambda d: estimate(d, kernel="obf-auto", frf=frf)),
    }
    study = run_case2(seed=0, setup=setup, estimators=estimators)
    tasks = list(study.tracking)
    print("Case II (seed 0): ||e||_2 of the feedforward")
    print(f"{'feedforward':<24} " + " ".join(f"{t:>18}" for t in tasks) + f" {'fit s':>7}  order")
    for name in estimators:
        res = study.estimates[name]
        order = "" if res.pole_search is None else str(res.pole_search.best.order + (res.pole_search.best.n_inf,))
        print(f"{name:<24} " + " ".join(f"{study.norm2(t, name):18.4g}" for t in tasks)
              + f" {seconds[name]:7.1f}  {order}")
    for name in list(estimators)[1:]:
        ratios = [study.norm2(t, name) / study.norm2(t, LS) for t in tasks]
        print(f"  {name}: ratio to LS " + ", ".join(f"{x:.3f}" for x in ratios))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=20)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--criterion", choices=("bic", "ml"), default="bic", help="order criterion (Case I)")
    p.add_argument("--no-case2", action="store_true")
    args = p.parse_args()
    case1(args.runs, args.jobs, args.seed, args.criterion)
    if not args.no_case2:
        case2()


if __name__ == "__main__":
    main()
