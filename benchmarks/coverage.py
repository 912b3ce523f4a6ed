"""Monte Carlo coverage of ffid's 95 % bands: coefficients, frequency response, feedforward signal.

For each data set and estimator, over seeded runs: the fraction of the true coefficients
inside ``coef +- 1.96 std``; of the true frequency response at a few frequencies inside the
band of :meth:`ffid.estimation.FIRResult.frequency_band` (magnitude and phase at 1.96
standard deviations, and the complex value inside the 95 % ellipse, 2.45 standard deviations); and of the true feedforward signal ``F0 r`` of a test
reference inside ``F r +- 1.96 std`` (:attr:`ffid.signals.FeedforwardSignal.std`). Each
figure is pooled over taps (frequencies, samples) and runs; the median and the lowest run
are printed beside it. Also the median coefficient fit, the mean seconds per fit
(covariance included) and in how many runs the prior check
(:meth:`ffid.estimation.FIRResult.prior_check`, level 0.01) rejected the prior.

Data sets:

* ``case1``: the paper's Case I (``ffid.cases.case1``, N = 1000, 200 lags each side,
  sigma^2 = 0.3); test reference: low-pass filtered white noise, 400 samples.
* ``printer``: the printer stand-in of Case II (``ffid.cases.case2``, N = 3000 smooth
  point-to-point reference, 500 lags each side); truth: the exact stable inverse on the
  window; test reference: the validation task of Case II.

Usage::

    python benchmarks/coverage.py --sets case1 --runs 20
    python benchmarks/coverage.py --sets printer --runs 10 --estimators tc-ml,obf-auto,obf-true

Prints a Markdown table per set (README, docs/uncertainty.md).
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings

import numpy as np
import scipy.signal
import scipy.stats

from ffid import LagWindow, RegressionData
from ffid.cases.case1 import CASE1_KERNEL_POLES, Case1Setup, case1_inverse_system, case1_kernel, simulate_case1
from ffid.cases.case2 import Case2Setup, case2_kernel
from ffid.cases.printer import printer_loop
from ffid.estimation import estimate, fit_fir
from ffid.feedforward.inversion import stable_inverse
from ffid.feedforward.loop import closed_loop_experiment
from ffid.kernels import OBF, TC, TwoSided
from ffid.signals import apply_fir, fit_percent
from ffid.systems import two_sided_impulse_response

Z95 = 1.959963984540054
#: Half-width in standard deviations of the 95 % ellipse of a complex Gaussian (chi-square, 2 dof).
Z95_2D = float(np.sqrt(scipy.stats.chi2.ppf(0.95, 2)))


def _estimators(set_name, loop=None):
    two = TwoSided(causal=TC(), anticausal=TC())
    common = {
        "ls": lambda d: estimate(d),
        "tc-ml": lambda d: estimate(d, kernel=two, tune="ml"),
        "tc-sym-ml": lambda d: estimate(d, kernel=TC(scale=1.0, decay=0.9), tune="ml"),
        "tc-gcv": lambda d: estimate(d, kernel=two, tune="gcv"),
        "obf-auto": lambda d: estimate(d, kernel="obf-auto"),
        "auto": "auto",   # fit_fir on the signals (it builds the cross-validation folds)
    }
    if set_name == "case1":
        common["obf-paper"] = lambda d: estimate(d, kernel=case1_kernel())
        common["obf-paper-tuned"] = lambda d: estimate(d, kernel=OBF(CASE1_KERNEL_POLES, poles_bounds=None), tune="ml")
    else:
        obf = case2_kernel(loop)
        common["obf-true"] = lambda d: estimate(d, kernel=obf, tune="ml")
    return common


def _smooth_reference(n, seed=2024):
    rng = np.random.default_rng(seed)
    b, a = scipy.signal.butter(2, 0.05)
    return scipy.signal.lfilter(b, a, rng.standard_normal(n))


def _sets(names):
    out = {}
    if "case1" in names:
        setup = Case1Setup()
        half = setup.sim_half_length
        h = two_sided_impulse_response(*case1_inverse_system(dt=setup.dt), n_ac=half, n_c=half)
        theta0 = h[half - setup.n_ac: half + setup.n_c + 1]

        def draw(i, setup=setup, h=h):
            y, r = simulate_case1(np.random.default_rng([12345, i]), setup, h)
            return y, r

        out["case1"] = (draw, theta0, setup.window, _smooth_reference(400), None)
    if "printer" in names:
        setup = Case2Setup()
        loop = printer_loop(setup.printer)
        num, den = loop.T
        theta0 = np.asarray(stable_inverse(num, den, n_ac=setup.n_ac, n_c=setup.n_c).coef)
        r1 = setup.estimation_task.reference(setup.dt)

        def draw(i, loop=loop, setup=setup, r1=r1):
            exp = closed_loop_experiment(loop, r1, noise="reference", noise_variance=setup.noise_variance,
                                         rng=np.random.default_rng([777, i]))
            return exp.y, exp.r_measured

        out["printer"] = (draw, theta0, setup.window, setup.validation_task.reference(setup.dt), loop)
    return out


def _frequencies():
    return np.pi * np.array([0.002, 0.01, 0.05, 0.2, 0.6])


def _coverages(res, theta0, window, r, w):
    """(taps, (mag, phase, complex), feedforward) coverage fractions of one fit, or Nones."""
    if res.cov is None:
        return None
    taps = np.abs(res.coef - theta0) <= Z95 * res.std
    h0 = np.exp(-1j * np.outer(w, window.lags)) @ theta0
    mag_in, phase_in, _ = res.frequency_band(w, band=Z95).contains(h0)
    complex_in = res.frequency_band(w, band=Z95_2D).contains(h0)[2]
    ff = apply_fir(res, r)
    ff0 = np.convolve(r, theta0)
    ff_in = np.abs(ff.values - ff0) <= Z95 * ff.std
    return taps, (mag_in, phase_in, complex_in), ff_in


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sets", default="case1", help="comma-separated: case1, printer")
    p.add_argument("--runs", type=int, default=20)
    p.add_argument("--estimators", default=None, help="comma-separated names (default: all of the set)")
    args = p.parse_args(argv)
    warnings.simplefilter("ignore")
    w = _frequencies()
    for set_name, (draw, theta0, window, r, loop) in _sets(args.sets.split(",")).items():
        ests = _estimators(set_name, loop)
        names = list(ests) if args.estimators is None else args.estimators.split(",")
        rows = {n: {"taps": [], "mag": [], "phase": [], "complex": [], "ff": [], "fit": [], "sec": [], "band": set(), "rejected": 0}
                for n in names}
        for i in range(args.runs):
            u, y = draw(i)
            data = RegressionData.from_signals(u, y, window)
            for n in names:
                t0 = time.perf_counter()
                if ests[n] == "auto":
                    res = fit_fir(u, y, n_ac=window.n_ac, n_c=window.n_c, kernel="auto")
                else:
                    res = ests[n](data)
                cov = _coverages(res, theta0, window, r, w)
                rows[n]["sec"].append(time.perf_counter() - t0)
                rows[n]["fit"].append(fit_percent(theta0, res.coef, centred=False))
                rows[n]["band"].add(str(res.band_method))
                check = res.prior_check(warn=False)
                rows[n]["rejected"] += bool(check is not None and not check.consistent)
                if cov is not None:
                    taps, (mag, ph, cx), ff = cov
                    for key, v in (("taps", taps), ("mag", mag), ("phase", ph), ("complex", cx), ("ff", ff)):
                        rows[n][key].append(v)
            print(f"[{set_name}] run {i + 1}/{args.runs} done", file=sys.stderr, flush=True)
        print(f"\n### {set_name}: 95 % bands, {args.runs} runs "
              f"(pooled %, [median run, lowest run]); frequencies {np.round(w / np.pi, 3).tolist()} x pi\n")
        print("| estimator | band | taps | |F| | arg F | F (ellipse) | feedforward F r | fit % (median) | s/fit "
              "| prior check rejected |")
        print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
        for n in names:
            row = rows[n]
            fit = np.median([f for f in row["fit"] if f is not None])
            sec = np.mean(row["sec"])
            if not row["taps"]:
                print(f"| {n} | {', '.join(sorted(row['band']))} | - | - | - | - | - | {fit:.2f} | {sec:.2f} | - |")
                continue
            cells = []
            for key in ("taps", "mag", "phase", "complex", "ff"):
                runs = np.array([np.mean(v) for v in row[key]])
                pooled = 100 * np.mean(np.concatenate(row[key]))
                cells.append(f"{pooled:.1f} [{100 * np.median(runs):.0f}, {100 * runs.min():.0f}]")
            method = ", ".join(sorted(row["band"]))
            print(f"| {n} | {method} | " + " | ".join(cells)
                  + f" | {fit:.2f} | {sec:.2f} | {row['rejected']}/{args.runs} |")


if __name__ == "__main__":
    main()
