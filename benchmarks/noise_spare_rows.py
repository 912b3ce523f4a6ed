"""How the least-squares noise-variance estimate degrades with few spare rows.

For each number of regression rows N on a window of n_theta coefficients, compare
``noise_variance="estimate"`` (rss_LS / (N - n_theta)) with the true noise variance (Case I
simulation: white noise of variance 0.3) and with the value tuned jointly by marginal
likelihood (two-sided TC kernel), and give the fit of the TC estimate with each.

    PYTHONPATH=src python benchmarks/noise_spare_rows.py [runs]
    PYTHONPATH=src python benchmarks/noise_spare_rows.py cd-arm [path; default tests/data/cd_player_arm.dat]
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np

import ffid
from ffid.cases.case1 import Case1Setup, _true_response, simulate_case1  # noqa: PLC2701 (benchmark)
from ffid.signals import fit_percent


#: The DaISy CD-player arm data shipped with the tests.
CD_ARM = Path(__file__).resolve().parents[1] / "tests" / "data" / "cd_player_arm.dat"


def cd_arm(path: str | Path = CD_ARM) -> None:
    """The CD-player arm (DaISy 96-007): u = column 1, y = column 3, the first `N` samples
    for estimation (edges="valid", window -125..125), samples 1024.. for validation."""
    d = np.loadtxt(path)
    u, y = d[:, 0], d[:, 2]
    nac = 125
    print("| N | rows | n_theta | dof | s_LS / s_tuned | held-out fit% TC, s=estimate | held-out fit% TC, s=tune |")
    print("|---|---|---|---|---|---|---|")
    for n in (1024, 900, 800, 700, 600, 512):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            kw = dict(n_ac=nac, n_c=nac, kernel=ffid.TC(), tune="ml", edges="valid")
            a = ffid.fit_fir(u[:n], y[:n], noise_variance="estimate", **kw)
            b = ffid.fit_fir(u[:n], y[:n], noise_variance="tune", **kw)
        uv, yv = u[1024:], y[1024:]
        fits = [fit_percent(yv[nac: yv.size - nac], r.predict(uv, edges="valid")) for r in (a, b)]
        print(f"| {n} | {a.n_samples} | {a.window.n_theta} | {a.n_samples - a.window.n_theta} | "
              f"{a.noise_variance / b.noise_variance:.2f} | {fits[0]:.1f} | {fits[1]:.1f} |", flush=True)


def main(runs: int = 10) -> None:
    base = Case1Setup()
    print("| N | n_theta | dof | dof/n_theta | s_LS / s_true (median) | s_tuned / s_true (median) "
          "| fit% TC, s=estimate | fit% TC, s=tune |")
    print("|---|---|---|---|---|---|---|---|")
    for n in (1000, 800, 700, 600, 520, 470, 451, 431, 416):
        setup = Case1Setup(n_samples=n)
        h_long = _true_response(setup)
        half = setup.sim_half_length
        theta0 = h_long[half - setup.n_ac: half + setup.n_c + 1]
        ratios_ls, ratios_t, fit_ls, fit_t = [], [], [], []
        for run in range(runs):
            rng = np.random.default_rng(1000 + run)
            y, r = simulate_case1(rng, setup, h_long)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                a = ffid.fit_fir(y, r, n_ac=setup.n_ac, n_c=setup.n_c, kernel=ffid.TC(), tune="ml",
                                 noise_variance="estimate")
                b = ffid.fit_fir(y, r, n_ac=setup.n_ac, n_c=setup.n_c, kernel=ffid.TC(), tune="ml",
                                 noise_variance="tune")
            ratios_ls.append(a.noise_variance / setup.noise_variance)
            ratios_t.append(b.noise_variance / setup.noise_variance)
            fit_ls.append(fit_percent(theta0, a.coef, centred=False))
            fit_t.append(fit_percent(theta0, b.coef, centred=False))
        nt = setup.window.n_theta
        print(f"| {n} | {nt} | {n - nt} | {(n - nt) / nt:.2f} | {np.median(ratios_ls):.2f} | "
              f"{np.median(ratios_t):.2f} | {np.median(fit_ls):.1f} | {np.median(fit_t):.1f} |", flush=True)


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "cd-arm":
        cd_arm(*sys.argv[2:])
    else:
        main(int(sys.argv[1]) if len(sys.argv) > 1 else 10)
