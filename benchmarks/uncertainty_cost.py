"""What the calibrated bands cost beside the fit, at Case II size (printer stand-in, 1001 taps).

For two-sided TC by ML and ``kernel="obf-auto"`` on Case II's estimation data: the fit, the
covariance given the hyperparameters, the tuned hyperparameters' share
(:mod:`ffid.estimation.uncertainty`, sigma points) and the prior check, in seconds, side by
side in one run. Usage::

    python benchmarks/uncertainty_cost.py
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from ffid import RegressionData
from ffid.cases.case2 import Case2Setup
from ffid.cases.printer import printer_loop
from ffid.estimation import estimate
from ffid.feedforward.loop import closed_loop_experiment
from ffid.kernels import TC, TwoSided


def main() -> None:
    warnings.simplefilter("ignore")
    setup = Case2Setup()
    loop = printer_loop(setup.printer)
    exp = closed_loop_experiment(loop, setup.estimation_task.reference(setup.dt), noise="reference",
                                 noise_variance=setup.noise_variance, rng=np.random.default_rng([0, 0]))
    data = RegressionData.from_signals(exp.y, exp.r_measured, setup.window)
    print("| estimator | fit [s] | covariance given x [s] | hyperparameters' share [s] | prior check [s] |")
    print("|---|---:|---:|---:|---:|")
    for name, kw in (("two-sided TC, ML", dict(kernel=TwoSided(causal=TC(), anticausal=TC()), tune="ml")),
                     ("obf-auto", dict(kernel="obf-auto"))):
        t0 = time.perf_counter()
        res = estimate(data, **kw)
        t1 = time.perf_counter()
        _ = res.cov_conditional
        t2 = time.perf_counter()
        hp = res.hyperparameter_uncertainty
        t3 = time.perf_counter()
        res.prior_check(warn=False)
        t4 = time.perf_counter()
        print(f"| {name} ({len(hp.labels)} coordinates) | {t1 - t0:.2f} | {t2 - t1:.2f} | {t3 - t2:.2f} | {t4 - t3:.2f} |")


if __name__ == "__main__":
    main()
