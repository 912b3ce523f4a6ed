"""Study: how often the frequency-response band holds a Gaussian draw of F, by the shape of its ellipse.

At one frequency F is Gaussian in the complex plane. With ``|F| = 1`` and standard deviations
``s_along`` (along F, the first-order std of ``|F|``) and ``s_across`` (across F, ``|F|`` times the
first-order std of ``arg F``) with correlation ``rho``, this draws ``--draws`` values of F and prints the
fraction inside the magnitude band, the phase band and the ellipse
(:meth:`ffid.FrequencyBand.contains`), and below the lower magnitude edge. The phase band holds at
least ``2 Phi(b) - 1`` (95 % at b = 1.96) by construction, the ellipse ``1 - exp(-b^2/2)`` (85.4 %).

Run:

    .venv/bin/python benchmarks/frequency_band_coverage.py
    .venv/bin/python benchmarks/frequency_band_coverage.py --draws 100000 --band 2.0
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np

import ffid


def coverage(s_along: float, s_across: float, rho: float, *, band: float, draws: int,
             seed: int) -> tuple[float, float, float, float, bool]:
    """(magnitude, phase, ellipse, below-lower) fractions and whether the ellipse holds 0, for |F| = 1."""
    # two taps at w = pi/2: F = theta_0 - i theta_1; F = 1 makes Re the along and -Im the across direction
    coef = np.array([1.0, 0.0])
    c = rho * s_along * s_across
    cov = np.array([[s_along**2, -c], [-c, s_across**2]])
    fb = ffid.frequency_band([0, 1], coef, cov, np.full(draws, np.pi / 2), band=band)
    theta = np.random.default_rng(seed).multivariate_normal(coef, cov, size=draws)
    z = theta[:, 0] - 1j * theta[:, 1]
    mag_in, phase_in, complex_in = fb.contains(z)
    return (float(mag_in.mean()), float(phase_in.mean()), float(complex_in.mean()),
            float(np.mean(np.abs(z) < fb.mag_lower)), bool(fb.phase_undetermined[0]))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--draws", type=int, default=200_000)
    p.add_argument("--band", type=float, default=1.96)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    print(f"| s_along | s_across | rho | magnitude | phase | ellipse | below lower | holds 0 |")
    print("|---:|---:|---:|---:|---:|---:|---:|:---:|")
    rows = []
    for i, (sa, sx, rho) in enumerate(itertools.product([0.01, 0.1, 0.3, 1.0], [0.01, 0.1, 0.3, 1.0],
                                                        [0.0, 0.8])):
        mag, phase, ell, below, zero = coverage(sa, sx, rho, band=args.band, draws=args.draws, seed=args.seed + i)
        rows.append((mag, phase))
        print(f"| {sa:g} | {sx:g} | {rho:g} | {100 * mag:.2f} % | {100 * phase:.2f} % | {100 * ell:.2f} % "
              f"| {100 * below:.2f} % | {'yes' if zero else 'no'} |")
    mags, phases = np.array(rows).T
    print(f"\nlowest magnitude coverage {100 * mags.min():.2f} %, lowest phase coverage {100 * phases.min():.2f} %")


if __name__ == "__main__":
    main()
