"""How often the prior check rejects a true prior (its size) at levels 0.05 and 0.01.

Data drawn from the prior itself (two-sided TC, N = 200, 17 taps, noise variance 0.05,
seeded), checked with :func:`ffid.estimation.prior_check` at the true kernel and noise
variance. Usage::

    python benchmarks/prior_check.py --draws 200
"""

from __future__ import annotations

import argparse

import numpy as np

from ffid import LagWindow, RegressionData, regressor
from ffid.estimation import prior_check
from ffid.kernels import TC, TwoSided


def draw(seed: int, kernel, window: LagWindow, n: int = 200, noise: float = 0.05) -> RegressionData:
    rng = np.random.default_rng([4242, seed])
    d = kernel.matrix(window)
    theta = np.linalg.cholesky(d + 1e-12 * np.trace(d) * np.eye(window.n_theta)) @ rng.standard_normal(window.n_theta)
    u = rng.standard_normal(n)
    y = regressor(u, window) @ theta + np.sqrt(noise) * rng.standard_normal(n)
    return RegressionData.from_signals(u, y, window)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--draws", type=int, default=200)
    args = p.parse_args(argv)
    kernel = TwoSided(causal=TC(scale=1.0, decay=0.8), anticausal=TC(scale=0.3, decay=0.6))
    window = LagWindow(6, 10)
    checks = [prior_check(draw(s, kernel, window), kernel, 0.05, level=0.05) for s in range(args.draws)]
    for level in (0.05, 0.01):
        rejected = sum(
            1 for c in checks
            if c.fit_pvalue < level / c.n_tests or any(p < level / c.n_tests for p in c.score_pvalues)
        )
        print(f"level {level:g}: rejected {rejected} of {args.draws} draws of a true prior "
              f"({100 * rejected / args.draws:.1f} %; Bonferroni over {checks[0].n_tests} tests)")


if __name__ == "__main__":
    main()
