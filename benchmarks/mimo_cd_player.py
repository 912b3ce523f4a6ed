"""Study: a MIMO inverse model of measured data (the DaISy CD-player arm, 2 x 2) against four SISO fits.

The file (2048 x 4: columns 1-2 the inputs, 3-4 the outputs of the arm) is
``tests/data/cd_player_arm.dat``. The inverse model maps the two measured outputs to the two
inputs, ``u`` = columns 3-4 and ``y`` = columns 1-2 (as ``benchmarks/validation_cd_player.py``
does for one pair), estimated on the first half of the samples and scored on the second: the
output fit (%) of each predicted ``y_i`` on the validation half.

Models:

* MIMO: ``ffid.fit_fir(u (N, 2), y (N, 2), ...)``: least squares, TC by ML with hyperparameters
  shared per row and per pair, DC by ML, TC with a full noise covariance, ``obf-auto`` with
  poles shared by every entry;
* SISO: the four fits ``y_i <- u_j`` one pair at a time (TC by ML), combined as
  ``y_i = sum_j F_ij u_j`` ("4 SISO, summed"), and the diagonal pair alone
  ("SISO y_i <- u_i").

Run (about a minute on the idle 2-core machine):

    .venv/bin/python benchmarks/mimo_cd_player.py
    .venv/bin/python benchmarks/mimo_cd_player.py --n-ac 30 --n-c 30
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np

import ffid
from ffid.estimation.tuning import BoundaryWarning
from ffid.signals import fit_percent


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("path", nargs="?", default=str(Path(__file__).resolve().parents[1] / "tests" / "data" / "cd_player_arm.dat"))
    p.add_argument("--n-ac", type=int, default=50)
    p.add_argument("--n-c", type=int, default=50)
    args = p.parse_args()
    data = np.loadtxt(args.path)
    u, y = data[:, 2:4], data[:, 0:2]
    half = u.shape[0] // 2
    ue, ye, uv, yv = u[:half], y[:half], u[half:], y[half:]
    window = dict(n_ac=args.n_ac, n_c=args.n_c)
    rows = []

    def report(name: str, predict, seconds: float, extra: str = "") -> None:
        yhat = predict(uv)
        fits = [fit_percent(yv[:, i], yhat[:, i]) for i in range(2)]
        rows.append((name, fits, seconds, extra))

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        warnings.simplefilter("ignore", ffid.ConvergenceWarning)
        mimo = {
            "MIMO LS": dict(),
            "MIMO TC-ML (shared per row)": dict(kernel=ffid.TC(), tune="ml"),
            "MIMO TC-ML (per pair)": dict(kernel=ffid.TC(), tune="ml", per_pair=True),
            "MIMO DC-ML (per pair)": dict(kernel=ffid.DC(), tune="ml", per_pair=True),
            "MIMO TC-ML, full noise covariance": dict(kernel=ffid.TC(), tune="ml", noise_covariance="full"),
            "MIMO obf-auto (shared poles)": dict(kernel="obf-auto"),
        }
        for name, kw in mimo.items():
            t0 = time.perf_counter()
            res = ffid.fit_fir(ue, ye, **window, **kw)
            dt = time.perf_counter() - t0
            extra = ""
            if res.pole_search is not None:
                extra = f"poles {np.round(np.array(res.pole_search.poles), 3).tolist()}"
            report(name, res.predict, dt, extra)
        t0 = time.perf_counter()
        siso = [[ffid.fit_fir(ue[:, j], ye[:, i], **window, kernel=ffid.TC(), tune="ml") for j in range(2)]
                for i in range(2)]
        dt = time.perf_counter() - t0
        report("4 SISO TC-ML, summed", lambda x: np.stack(
            [sum(siso[i][j].predict(x[:, j]) for j in range(2)) for i in range(2)], axis=1), dt)
        report("SISO TC-ML y_i <- u_i only", lambda x: np.stack(
            [siso[i][i].predict(x[:, i]) for i in range(2)], axis=1), dt)
    print(f"estimation: samples 0..{half - 1}, validation: {half}..{u.shape[0] - 1}; u = columns 3-4, "
          f"y = columns 1-2; n_ac = {args.n_ac}, n_c = {args.n_c}\n")
    print("| model | fit y_1 (%) | fit y_2 (%) | time (s) | note |")
    print("|---|---|---|---|---|")
    for name, fits, seconds, extra in rows:
        print(f"| {name} | {fits[0]:.1f} | {fits[1]:.1f} | {seconds:.2f} | {extra} |")


if __name__ == "__main__":
    main()
