"""Benchmark: the band of the feedforward signal (FeedforwardSignal.std) on Case I.

Two measurements, each seeded:

1. Cost and agreement. A two-sided TC fit by marginal likelihood on one Case I data set
   (``n_ac = n_c = 200``, ``n_theta = 401``, a full-rank posterior covariance) and a paper-OBF fit
   (fixed poles, a low-rank covariance) applied to a smooth point-to-point reference of ``N``
   samples: CPU time (``time.process_time``, all threads; the best of three, so that other
   processes on the machine matter less) of ``ffid.feedforward.convolution_std`` against the direct
   ``sqrt(diag(Phi_r Cov Phi_r^T))`` (formed row-wise, ``einsum`` of ``Phi_r Cov`` with ``Phi_r``;
   memory ``(N + 400) x 401`` twice), and their largest difference relative to ``max std``. The
   direct form is skipped above ``--direct-max`` samples.
2. Coverage. Over ``--runs`` Case I data sets: the share of the samples ``t = -200 .. N-1+200``
   of the feedforward on the reference where ``|F_hat r - F_0 r| <= 1.96 std(t)``, with ``F_0``
   the true inverse on the model window (the band is about the window's coefficients), beside
   the share of the 401 taps inside their own 95 % band; mean and median over runs, per kernel.

Run:

    PYTHONPATH=src .venv/bin/python benchmarks/feedforward_band.py --runs 20
"""

from __future__ import annotations

import argparse
import time
import warnings
from typing import Any, Callable

import numpy as np

import ffid
from ffid.cases.case1 import Case1Setup, case1_inverse_system, case1_kernel, simulate_case1
from ffid.feedforward import apply_fir, convolution_std
from ffid.systems import two_sided_impulse_response


def _reference(n: int) -> np.ndarray:
    """A point-to-point motion: rest, a cosine rise over n/2 samples, rest at 1."""
    rise = n // 2
    r = np.ones(n)
    r[: n // 4] = 0.0
    r[n // 4: n // 4 + rise] = 0.5 * (1 - np.cos(np.pi * np.arange(rise) / rise))
    return r


def _direct_std(r: np.ndarray, cov: np.ndarray) -> np.ndarray:
    n_theta = cov.shape[0]
    padded = np.concatenate([np.zeros(n_theta - 1), r, np.zeros(n_theta - 1)])
    # row j of the full convolution axis: r(j - i), i = 0..n_theta-1
    phi = np.lib.stride_tricks.sliding_window_view(padded, n_theta)[:, ::-1]
    return np.sqrt(np.clip(np.einsum("ij,ij->i", phi @ cov, phi), 0.0, None))


def _cpu_seconds(fn: Callable[[], Any], repeat: int = 3) -> tuple[float, Any]:
    """The least CPU time of `repeat` calls of `fn`, and its result."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.process_time()
        out = fn()
        best = min(best, time.process_time() - t0)
    return best, out


def _fits(setup: Case1Setup, rng: np.random.Generator, h_long: np.ndarray) -> dict[str, ffid.FIRResult]:
    y, r = simulate_case1(rng, setup, h_long)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return {
            "paper OBF (fixed poles)": ffid.fit_fir(y, r, n_ac=setup.n_ac, n_c=setup.n_c, kernel=case1_kernel()),
            "two-sided TC (ML)": ffid.fit_fir(y, r, n_ac=setup.n_ac, n_c=setup.n_c, kernel=ffid.TC(scale=1.0, decay=0.9),
                                              tune="ml"),
            "obf-auto": ffid.fit_fir(y, r, n_ac=setup.n_ac, n_c=setup.n_c, kernel="obf-auto"),
        }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sizes", default="2000,20000,200000", help="reference lengths of measurement 1")
    ap.add_argument("--direct-max", type=int, default=20000)
    ap.add_argument("--n-ref", type=int, default=400, help="reference length of measurement 2")
    args = ap.parse_args()

    setup = Case1Setup()
    num, den = case1_inverse_system(dt=setup.dt)
    h_long = two_sided_impulse_response(num, den, n_ac=setup.sim_half_length, n_c=setup.sim_half_length)
    theta0 = two_sided_impulse_response(num, den, n_ac=setup.n_ac, n_c=setup.n_c)

    print("1. convolution_std against sqrt(diag(Phi_r Cov Phi_r^T)), n_theta = 401")
    fits = _fits(setup, np.random.default_rng([args.seed, 10**6]), h_long)
    print(f"{'kernel':<26} {'rank':>5} {'N':>7} {'conv (CPU s)':>12} {'direct (CPU s)':>14} {'max rel diff':>12}")
    for name in ("two-sided TC (ML)", "paper OBF (fixed poles)"):
        cov = fits[name].cov
        w = np.linalg.eigvalsh(cov)
        rank = int(np.sum(w > cov.shape[0] * np.finfo(float).eps * w[-1]))
        for n in (int(s) for s in args.sizes.split(",")):
            r = _reference(n)
            t_fast, fast = _cpu_seconds(lambda: convolution_std(r, cov))
            if n <= args.direct_max:
                t_slow, slow = _cpu_seconds(lambda: _direct_std(r, cov))
                diff = float(np.max(np.abs(fast - slow)) / slow.max())
                print(f"{name:<26} {rank:>5} {n:>7} {t_fast:>12.3f} {t_slow:>14.3f} {diff:>12.1e}")
            else:
                print(f"{name:<26} {rank:>5} {n:>7} {t_fast:>12.3f} {'-':>14} {'-':>12}")

    print(f"\n2. coverage of the 95 % band on Case I ({args.runs} runs, seed {args.seed}, "
          f"reference of {args.n_ref} samples)")
    r = _reference(args.n_ref)
    ff0 = np.convolve(r, theta0)
    cover: dict[str, list[tuple[float, float]]] = {}
    for i in range(args.runs):
        for name, res in _fits(setup, np.random.default_rng([args.seed, i]), h_long).items():
            ff = apply_fir(res, r)
            inside_ff = np.abs(ff.values - ff0) <= 1.96 * ff.std
            inside_taps = np.abs(res.coef - theta0) <= 1.96 * res.std
            cover.setdefault(name, []).append((float(inside_ff.mean()), float(inside_taps.mean())))
    print(f"{'kernel':<26} {'ff mean':>8} {'ff median':>9} {'taps mean':>9} {'taps median':>11}")
    for name, rows in cover.items():
        a = 100 * np.array(rows)
        print(f"{name:<26} {a[:, 0].mean():>7.1f}% {np.median(a[:, 0]):>8.1f}% "
              f"{a[:, 1].mean():>8.1f}% {np.median(a[:, 1]):>10.1f}%")


if __name__ == "__main__":
    main()
