"""Benchmark: MIMO fits (one compression, p output rows) against p separate MISO fits, 2 x 2 and 6 x 6.

Data: white-noise inputs ``u`` (N, m), a two-sided response on every pair (decay 0.9 causal,
0.8 anti-causal, random gains, seed 0), noise at 10 % of the output's standard deviation;
``n_ac = n_c = 100`` (201 taps per pair). Each line, side by side in one run:

* ``MIMO``: ``ffid.fit_fir(u, y, ...)``: the data compressed once (``[Phi_1 .. Phi_m Y]``),
  then each of the p rows estimated (and tuned) on it;
* ``p x MISO``: p calls ``ffid.fit_fir(u, y[:, i], ...)``, each compressing its own
  ``[Phi_1 .. Phi_m y_i]``;
* the compression alone (the floor shared by both) and the coefficient fit of each.

Run (a few minutes on the idle 2-core machine; ``--quick``: 2 x 2 only):

    .venv/bin/python benchmarks/mimo.py
    .venv/bin/python benchmarks/mimo.py --quick
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import ffid
from ffid.regression import LagWindow, regressor
from ffid.regression.compression import ChannelData
from ffid.regression.records import ChannelRecords


def data(m: int, n: int, window: LagWindow, seed: int = 0):
    rng = np.random.default_rng(seed)
    lags = window.lags
    shape = np.where(lags >= 1, 0.9 ** np.maximum(lags - 1, 0), 0.8 ** np.maximum(-lags, 0))
    true = rng.standard_normal((m, m, 1)) * shape
    u = rng.standard_normal((n, m))
    phis = [regressor(u[:, j], window) for j in range(m)]
    y = np.stack([sum(phis[j] @ true[i, j] for j in range(m)) for i in range(m)], axis=1)
    y += 0.1 * y.std() * rng.standard_normal(y.shape)
    return u, y, true


def timed(f):
    t0 = time.perf_counter()
    out = f()
    return out, time.perf_counter() - t0


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("-n", type=int, default=3000)
    args = p.parse_args()
    window = LagWindow(100, 100)
    sizes = [2] if args.quick else [2, 6]
    print(f"N = {args.n}, n_ac = n_c = 100 (201 taps per pair)\n")
    print("| m x p | kernel | compression (s) | MIMO (s) | p x MISO (s) | ratio | fit MIMO (%) | fit MISO (%) |")
    print("|---|---|---|---|---|---|---|---|")
    for m in sizes:
        u, y, true = data(m, args.n, window)
        _, t_comp = timed(lambda: ChannelData.from_records(ChannelRecords.from_signals(u, y), window))
        for name, kw in (("LS", {}), ("TC-ML", dict(kernel=ffid.TC(), tune="ml"))):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ffid.ConvergenceWarning)
                mimo, t_mimo = timed(lambda: ffid.fit_fir(u, y, n_ac=100, n_c=100, **kw))
                miso, t_miso = timed(lambda: [ffid.fit_fir(u, y[:, i], n_ac=100, n_c=100, **kw) for i in range(m)])
            coef_miso = np.concatenate([r.coef for r in miso])
            print(f"| {m} x {m} | {name} | {t_comp:.2f} | {t_mimo:.2f} | {t_miso:.2f} | {t_miso / t_mimo:.2f} | "
                  f"{ffid.coefficient_fit(mimo.coef, true):.2f} | {ffid.coefficient_fit(coef_miso, true):.2f} |")


if __name__ == "__main__":
    main()
