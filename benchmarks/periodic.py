"""Study: periodic excitation (edges="periodic", averaging over periods, the period noise variance).

Four measurements, each seeded:

1. ``hat sigma^2`` from the period-to-period variation (``ffid.periodic.period_average``):
   its mean over ``--runs`` records divided by the true ``sigma^2`` (1 for an unbiased
   estimate), and the mean squared noise left in the averaged period times ``M / sigma^2``
   (1 when averaging divides the noise variance by the number of periods ``M``).
2. Least squares on a non-causal FIR in steady state under a periodic input (random-phase
   multisine): ``||theta_hat - theta0||^2`` with ``edges="zero"`` on all periods (the circular
   start-up is an unmodelled transient), and with ``edges="periodic", period=P`` (the average).
3. ``detect_period`` on multisines and periodic noise in white noise: the share of records
   whose period is found exactly, per signal-to-noise ratio and number of periods.
4. The Gram path against QR for ``edges="periodic"`` on a long record: the largest relative
   difference of the least-squares coefficients.

Run:

    PYTHONPATH=src .venv/bin/python benchmarks/periodic.py --runs 2000
"""

from __future__ import annotations

import argparse

import numpy as np

import ffid
from ffid.periodic import detect_period, period_average


def multisine(period: int, harmonics: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    t = np.arange(period)
    return np.sum(np.cos(2 * np.pi * np.outer(t, harmonics) / period + rng.uniform(0, 2 * np.pi, harmonics.size)),
                  axis=1)


def noise_estimate(runs: int, period: int, m: int, sigma2: float) -> None:
    rng = np.random.default_rng(0)
    u = np.tile(rng.standard_normal(period), m)
    s = np.tile(rng.standard_normal(period), m)
    est, left = np.empty(runs), np.empty(runs)
    for r in range(runs):
        avg = period_average(u, s + np.sqrt(sigma2) * rng.standard_normal(u.size), period)
        est[r] = avg.noise_variance
        left[r] = np.mean((avg.y[0] - s[:period]) ** 2)
    se = np.sqrt(2.0 / (period * (m - 1) * runs))
    print(f"1. P={period}, M={m}, {runs} runs: mean hat sigma^2 / sigma^2 = {est.mean() / sigma2:.4f} "
          f"(standard error {se:.4f}); mean noise left in the average * M / sigma^2 = "
          f"{left.mean() * m / sigma2:.4f} (standard error {np.sqrt(2.0 / (period * runs)):.4f})")


def edge_transient(runs: int, period: int, m: int, n_ac: int, n_c: int, sigma: float) -> None:
    zero, periodic = np.empty(runs), np.empty(runs)
    for r in range(runs):
        rng = np.random.default_rng([1, r])
        lags = np.arange(-n_ac, n_c + 1)
        theta = 0.8 ** np.abs(lags) * rng.standard_normal(lags.size)
        u = np.tile(multisine(period, np.arange(1, period // 2), rng), m)
        y = sum(c * np.roll(u, k) for c, k in zip(theta, lags)) + sigma * rng.standard_normal(u.size)
        a = ffid.fit_fir(u, y, n_ac=n_ac, n_c=n_c, edges="zero", noise_variance=sigma**2)
        b = ffid.fit_fir(u, y, n_ac=n_ac, n_c=n_c, edges="periodic", period=period, noise_variance="periods")
        zero[r] = np.sum((a.coef - theta) ** 2)
        periodic[r] = np.sum((b.coef - theta) ** 2)
    print(f"2. LS, lags -{n_ac}..{n_c}, P={period}, M={m}, sigma={sigma}, {runs} runs: median ||theta_hat - theta0||^2 "
          f"edges='zero' {np.median(zero):.3g}, edges='periodic' with period={period} {np.median(periodic):.3g}")


def detection(runs: int) -> None:
    print("3. detect_period finds the exact period (share of records):")
    for kind in ("multisine P=128 (harmonics 1-19)", "periodic noise P=97"):
        for m in (2, 3, 8):
            cells = []
            for snr in (np.inf, 10.0, 2.0, 1.0):
                hits = 0
                for r in range(runs):
                    rng = np.random.default_rng([2, r, m])
                    one = multisine(128, np.arange(1, 20), rng) if kind.startswith("multi") else rng.standard_normal(97)
                    x = np.tile(one, m)
                    if np.isfinite(snr):
                        x = x + rng.standard_normal(x.size) * np.sqrt(one.var() / snr)
                    found = detect_period(x)
                    hits += found is not None and found.period == one.size
                cells.append(f"SNR {snr:g}: {hits / runs:.2f}")
            print(f"   {kind}, M={m}: " + ", ".join(cells))
    false = 0
    for r in range(runs):
        false += detect_period(np.random.default_rng([3, r]).standard_normal(1000)) is not None
    print(f"   white noise (N=1000): a period reported in {false} of {runs} records")


def gram_against_qr() -> None:
    rng = np.random.default_rng(4)
    n, n_ac, n_c = 100_000, 50, 50
    u = rng.standard_normal(n)
    y = rng.standard_normal(n)
    a = ffid.fit_fir(u, y, n_ac=n_ac, n_c=n_c, edges="periodic", compression="qr", noise_variance=1.0)
    b = ffid.fit_fir(u, y, n_ac=n_ac, n_c=n_c, edges="periodic", compression="gram", noise_variance=1.0)
    rel = np.max(np.abs(a.coef - b.coef)) / np.max(np.abs(a.coef))
    print(f"4. N={n}, lags -{n_ac}..{n_c}: max |theta_qr - theta_gram| / max |theta_qr| = {rel:.2g}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=2000)
    args = parser.parse_args()
    noise_estimate(args.runs, period=64, m=4, sigma2=0.5)
    edge_transient(min(args.runs, 200), period=128, m=4, n_ac=10, n_c=20, sigma=0.1)
    detection(min(args.runs, 100))
    gram_against_qr()


if __name__ == "__main__":
    main()
