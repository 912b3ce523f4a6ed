"""Benchmark: the OBF routes against two-sided TC tuned by marginal likelihood, in one run.

Issue 17's targets, measured side by side on the same data:

* **printer-like data** (Case II size: N = 3000, n_ac = n_c = 500, the smooth point-to-point
  reference of :mod:`ffid.cases.case2` through the printer stand-in :mod:`ffid.cases.printer`,
  seed ``[seed, 0]``): ``kernel="obf-auto"`` against ``TwoSided(causal=TC(), anticausal=TC())``
  by ML; target ratio <= 2.
* **Case I** (N = 1000, n_ac = n_c = 200, white-noise input, seed ``[seed, 0]``): the OBF kernel
  with free poles from the paper's start (``CASE1_KERNEL_POLES``, pairs twice,
  ``poles_bounds=None``) against ``TC(scale=1, decay=0.9)`` by ML, the Case I study's
  estimators; target ratio <= 3. ``obf-auto`` is timed there too.

Every fit is :func:`ffid.estimate` with ``tune="ml"`` (the call a user makes; the noise
variance from the LS residuals), timed ``--repeats`` times, the fits of one data set in turn
(A, B, A, B, ...: each meets the machine's load and memory in the same states); the table
gives the median and the fastest, the ratios are of medians. Beside the times it prints what the fits found (the chosen order, ``n_inf``,
the log marginal likelihood; on Case I the coefficient fit in % against the true response on
the window; on the printer, whose true inverse has a sampling-zero mode the smooth reference
never excites, the Case II measure instead: ``||e||_2`` of the feedforward on the estimation
task and on the second task, :func:`ffid.cases.case2.run_case2`), so that a faster search
can be checked to choose as well.

Run (the venv of the main repository)::

    PYTHONPATH=src .venv/bin/python benchmarks/obf_speed.py [--repeats 3] [--seed 0] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
import warnings

import numpy as np


def _case1_data(seed: int):
    from ffid.cases.case1 import Case1Setup, simulate_case1
    from ffid.regression import RegressionData
    import ffid.cases.case1 as case1

    setup = Case1Setup()
    h_long = case1._true_response(setup)  # benchmark only: the study's own truth
    half = setup.sim_half_length
    truth = h_long[half - setup.n_ac: half + setup.n_c + 1]
    y, r = simulate_case1(np.random.default_rng([seed, 0]), setup, h_long)
    return RegressionData.from_signals(y, r, setup.window), truth


def _timed(fn, repeats: int):
    times, res = [], None
    for _ in range(repeats):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t0 = time.perf_counter()
            res = fn()
            times.append(time.perf_counter() - t0)
    return res, times


def _describe(res, truth) -> dict:
    from ffid.signals import fit_percent

    out = {"log_ml": res.log_marginal_likelihood,
           "coef_fit": None if truth is None else fit_percent(truth, res.coef, centred=False)}
    if res.pole_search is not None:
        best = res.pole_search.best
        out["order"] = list(best.order)
        out["n_inf"] = best.n_inf
        out["candidates"] = len(res.pole_search.candidates)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None, help="also write the results to this JSON file")
    args = ap.parse_args(argv)

    import ffid
    from ffid import estimate
    from ffid.cases.case1 import CASE1_KERNEL_POLES
    from ffid.kernels import OBF, TC, TwoSided

    print(f"ffid {ffid.__version__} from {os.path.dirname(ffid.__file__)}; repeats {args.repeats}, "
          f"seed {args.seed}", file=sys.stderr)
    from ffid.cases.case2 import run_case2

    rows = []

    def alternately(fits, data):
        """Time the fits in turn, `repeats` rounds (fit A, fit B, fit A, ...), so that every fit
        meets the machine (its load, its memory) in the same states; the times and last results."""
        times = {name: [] for name in fits}
        results = {}
        for _ in range(args.repeats):
            for name, fn in fits.items():
                res, (t,) = _timed(lambda: fn(data), 1)
                times[name].append(t)
                results[name] = res
        return times, results

    printer_fits = {
        "TC-ML (two-sided)": lambda d: estimate(d, kernel=TwoSided(causal=TC(), anticausal=TC()), tune="ml"),
        "obf-auto": lambda d: estimate(d, kernel="obf-auto"),
    }
    # the Case II study once (its data, and the tracking of each fit's feedforward)
    captured = {}

    def keeping(fn):
        def run(data):
            captured["data"] = data
            return fn(data)
        return run

    study = run_case2(seed=args.seed, estimators={name: keeping(fn) for name, fn in printer_fits.items()})
    times, _ = alternately(printer_fits, captured["data"])
    task1, task2 = (t.name for t in study.setup.tasks)
    for name in printer_fits:
        res = study.estimates[name]
        row = {"data": "printer", "fit": name, "median_s": statistics.median(times[name]),
               "min_s": min(times[name]), "times_s": times[name], **_describe(res, None),
               "e2_estimation_task": study.norm2(task1, name), "e2_second_task": study.norm2(task2, name)}
        rows.append(row)
        print(f"  printer  {name:30s} {row['median_s']:8.3f} s", file=sys.stderr, flush=True)

    case1, case1_truth = _case1_data(args.seed)
    case1_fits = {
        "TC-ML": lambda d: estimate(d, kernel=TC(scale=1.0, decay=0.9), tune="ml"),
        "OBF free poles (paper start)": lambda d: estimate(d, kernel=OBF(CASE1_KERNEL_POLES, poles_bounds=None),
                                                          tune="ml"),
        "obf-auto": lambda d: estimate(d, kernel="obf-auto"),
    }
    times, results = alternately(case1_fits, case1)
    for name in case1_fits:
        row = {"data": "case1", "fit": name, "median_s": statistics.median(times[name]), "min_s": min(times[name]),
               "times_s": times[name], **_describe(results[name], case1_truth)}
        rows.append(row)
        print(f"  case1    {name:30s} {row['median_s']:8.3f} s", file=sys.stderr, flush=True)

    def t(data_name, name):
        return next(r["median_s"] for r in rows if r["data"] == data_name and r["fit"] == name)

    print(f"\n{'data':8s} {'fit':30s} {'median s':>9s} {'min s':>8s} {'log ML':>12s} {'quality':>22s}  order")
    for r in rows:
        order = f"{tuple(r['order'])}, n_inf {r['n_inf']} ({r['candidates']} candidates)" if "order" in r else ""
        quality = (f"fit {r['coef_fit']:.2f} %" if r["data"] == "case1" else
                   f"|e| {r['e2_estimation_task']:.3g} / {r['e2_second_task']:.3g}")
        print(f"{r['data']:8s} {r['fit']:30s} {r['median_s']:9.3f} {r['min_s']:8.3f} {r['log_ml']:12.3f} "
              f"{quality:>22s}  {order}")
    ratios = {
        "printer: obf-auto / TC-ML (target <= 2)": t("printer", "obf-auto") / t("printer", "TC-ML (two-sided)"),
        "case1: OBF free poles / TC-ML (target <= 3)": t("case1", "OBF free poles (paper start)") / t("case1", "TC-ML"),
        "case1: obf-auto / TC-ML": t("case1", "obf-auto") / t("case1", "TC-ML"),
    }
    print()
    for k, v in ratios.items():
        print(f"{k:48s} {v:6.2f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"rows": rows, "ratios": ratios, "seed": args.seed, "repeats": args.repeats}, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
