"""Benchmark: ffid on realistic data, with the floor of each route and a scikit-learn peer, side by side.

Data (default starts throughout):

* ``printer``: the Case II stand-in (``ffid.cases.printer``): the estimation task's smooth
  point-to-point reference through the printer loop, N = 3000, n_ac = n_c = 500 (1001
  taps); the regressor is ill-conditioned (the reference excites little above 50 Hz).
* ``cd-player``: the DaISy CD-player arm (``tests/data/cd_player_arm.dat``), loaded as in
  ``benchmarks/validation_cd_player.py``: u = output column 3, y = input column 1, the
  first half (1024 samples), n_ac = n_c = 50.

Estimators (each line one ``ffid.fit_fir`` call from the signals, compression included):

* ``LS``: least squares. Floor: the QR compression. Peer: ``numpy.linalg.lstsq`` on Phi.
* ``TC fixed``: one TC kernel on both sides (``TC()``: scale 1, decay 0.9) at given
  hyperparameters and the LS noise variance. Floor: QR + one solve. Peer: scikit-learn
  ``Ridge(alpha=s)`` on the whitened regressor ``Phi L`` (``D = L L^T``), whose estimate
  ``L w`` is the ReLS estimate.
* ``TC shape, ML``: the same kernel with its decay fixed, its scale and the noise variance
  tuned by marginal likelihood -- BayesianRidge's model. Peer: scikit-learn
  ``BayesianRidge`` on ``Phi L`` (its evidence iteration tunes the same two).
* ``TC-ML``: ``TwoSided(causal=TC(), anticausal=TC())`` tuned by ML (4 hyperparameters),
  no peer.
* ``OBF-auto``: ``kernel="obf-auto"``, no peer.

Floor of a tuned line: QR + (evaluations) x (one solve of its route at the optimum, without
gradients), the evaluations counted from ``result.tuning`` (and the pole search's
candidates); it is a lower bound of what the tuning could cost. A peer's time includes forming
Phi and ``Phi L`` and runs on the process's BLAS threads. ``diff`` is
``||theta_peer - theta_ffid|| / ||theta_ffid||``; a note gives ffid's value before the
peer's (for LS the residual sums of squares: on the printer record Phi is singular to double
precision, so the two least-squares solutions differ while fitting alike).

The table is measured twice: on the machine as it is (its 1-minute load average is printed;
the machine may be shared) and under a synthetic competing load (two busy processes this
script starts and stops, ``benchmarks/_load.py``).

Run:

    .venv/bin/python benchmarks/realistic.py            # 3 runs a line, median
    .venv/bin/python benchmarks/realistic.py --quick    # one run a line; OBF-auto only idle
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from _load import competing_load, load_average

CD_PLAYER = Path(__file__).resolve().parents[1] / "tests" / "data" / "cd_player_arm.dat"


def printer_record() -> tuple[np.ndarray, np.ndarray, Any]:
    from ffid.cases.case2 import Case2Setup
    from ffid.cases.printer import printer_loop
    from ffid.feedforward.loop import closed_loop_experiment

    setup = Case2Setup()
    exp = closed_loop_experiment(printer_loop(setup.printer), setup.estimation_task.reference(setup.dt),
                                 noise="reference", noise_variance=setup.noise_variance,
                                 rng=np.random.default_rng([0, 0]))
    return exp.y, exp.r_measured, setup.window


def cd_player_record() -> tuple[np.ndarray, np.ndarray, Any]:
    from ffid import LagWindow

    data = np.loadtxt(CD_PLAYER)
    half = data.shape[0] // 2
    return data[:half, 2], data[:half, 0], LagWindow(50, 50)


def _median_time(call: Callable[[], Any], repeat: int) -> tuple[float, Any]:
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = call()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def _one_evaluation(tri: Any, form: Any, noise_variance: float, repeat: int) -> float:
    """Time of one solve of the triangular route (a TC-ML evaluation without gradients), as tuning runs it."""
    from ffid.util.blas import blas_threads

    def once() -> float:
        with blas_threads("solve"):
            return tri.solve(form.weights, noise_variance).log_ml

    return _median_time(once, repeat)[0]


def _evaluations(result: Any) -> int:
    if result.pole_search is not None:
        return sum(r.n_evaluations for c in result.pole_search.candidates for r in c.tuning.starts)
    return sum(r.n_evaluations for r in result.tuning.starts)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def measure(u: np.ndarray, y: np.ndarray, window: Any, *, repeat: int, obf_auto: bool) -> list[dict[str, Any]]:
    """One row per estimator: ffid's time, its floor, the peer's time and estimate difference."""
    import sklearn.linear_model as lm

    import ffid
    from ffid.estimation.solvers import TriangularData, kernel_solve
    from ffid.regression import RegressionData, regressor

    rows: list[dict[str, Any]] = []
    win = dict(n_ac=window.n_ac, n_c=window.n_c)
    t_qr, data = _median_time(lambda: RegressionData.from_signals(u, y, window, compression="qr"), repeat)

    def phi_l(d: np.ndarray) -> np.ndarray:
        from ffid.kernels.factors import eig_factor

        return regressor(u, window) @ eig_factor(d)

    # LS
    t, res = _median_time(lambda: ffid.fit_fir(u, y, **win), repeat)
    tp, peer = _median_time(lambda: np.linalg.lstsq(regressor(u, window), y, rcond=None)[0], repeat)
    phi = regressor(u, window)
    rss = [float(np.sum((y - phi @ c) ** 2)) for c in (res.coef, peer)]
    rows.append(dict(estimator="LS", ffid=t, floor=t_qr, floor_what="QR", peer=tp, peer_name="numpy lstsq",
                     diff=_rel(peer, res.coef), note=f"rss {rss[0]:.4g} / {rss[1]:.4g}"))

    # TC at given hyperparameters (one shared TC on both sides), the LS noise variance
    tc = ffid.TC()
    t, res = _median_time(lambda: ffid.fit_fir(u, y, **win, kernel=tc), repeat)
    s = res.noise_variance
    t_solve, _ = _median_time(lambda: kernel_solve(data, tc, s).coef, repeat)  # on the policy's threads
    d0 = tc.matrix(window)

    def ridge() -> np.ndarray:
        from ffid.kernels.factors import eig_factor

        lf = eig_factor(d0)
        x = regressor(u, window) @ lf
        return lf @ lm.Ridge(alpha=s, fit_intercept=False).fit(x, y).coef_

    tp, peer = _median_time(ridge, repeat)
    rows.append(dict(estimator="TC fixed", ffid=t, floor=t_qr + t_solve, floor_what="QR + 1 solve", peer=tp,
                     peer_name="sklearn Ridge on Phi L", diff=_rel(peer, res.coef)))

    # TC shape fixed, scale and noise variance by ML: BayesianRidge's model
    shape = ffid.TC(decay_bounds="fixed")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t, res = _median_time(lambda: ffid.fit_fir(u, y, **win, kernel=shape, tune="ml",
                                                   noise_variance="tune"), repeat)
    form = res.kernel.factor_form(window)
    tri = TriangularData(data, form.f)
    t_eval = _one_evaluation(tri, form, res.noise_variance, repeat)

    def bayesian_ridge() -> tuple[np.ndarray, float, float]:
        from ffid.kernels.factors import eig_factor

        lf = eig_factor(d0)
        x = regressor(u, window) @ lf
        br = lm.BayesianRidge(fit_intercept=False, tol=1e-10, max_iter=1000).fit(x, y)
        return lf @ br.coef_, 1.0 / br.lambda_, 1.0 / br.alpha_, br.n_iter_

    tp, (peer, scale, noise, n_iter) = _median_time(bayesian_ridge, repeat)
    n_eval = _evaluations(res)
    rows.append(dict(estimator="TC shape, ML (scale, noise)", ffid=t, floor=t_qr + n_eval * t_eval,
                     floor_what=f"QR + {n_eval} x {1e3 * t_eval:.1f} ms", peer=tp,
                     peer_name="sklearn BayesianRidge on Phi L", diff=_rel(peer, res.coef),
                     note=f"scale {res.kernel.scale:.4g} / {scale:.4g}, noise {res.noise_variance:.4g} / "
                          f"{noise:.4g}; BayesianRidge {n_iter} iterations"))

    # two-sided TC by ML, default start
    two = ffid.TwoSided(causal=ffid.TC(), anticausal=ffid.TC())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t, res = _median_time(lambda: ffid.fit_fir(u, y, **win, kernel=two, tune="ml"), repeat)
    form = res.kernel.factor_form(window)
    tri = TriangularData(data, form.f)
    t_eval = _one_evaluation(tri, form, res.noise_variance, repeat)
    n_eval = _evaluations(res)
    rows.append(dict(estimator="TC-ML two-sided", ffid=t, floor=t_qr + n_eval * t_eval,
                     floor_what=f"QR + {n_eval} x {1e3 * t_eval:.1f} ms"))

    if obf_auto:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t, res = _median_time(lambda: ffid.fit_fir(u, y, **win, kernel="obf-auto"), repeat)
        # one evaluation: the basis at the chosen poles and the low-rank solve (no pole gradient)
        t_eval, _ = _median_time(lambda: kernel_solve(data, res.kernel, res.noise_variance).log_ml, repeat)
        n_eval = _evaluations(res)
        rows.append(dict(estimator="OBF-auto", ffid=t, floor=t_qr + n_eval * t_eval,
                         floor_what=f"QR + {n_eval} x {1e3 * t_eval:.1f} ms ({len(res.pole_search.candidates)} orders)"))
    return rows


def warm_up() -> None:
    """Each kind of fit once on a small window (imports, first calls), before anything is timed."""
    from ffid import LagWindow

    u, y, _ = cd_player_record()
    measure(u[:200], y[:200], LagWindow(5, 5), repeat=1, obf_auto=False)


def print_table(title: str, rows: list[dict[str, Any]]) -> None:
    print(f"\n### {title}\n")
    print("| estimator | ffid, s | floor, s (route) | peer, s | peer | diff | note |")
    print("|---|---:|---|---:|---|---:|---|")
    for r in rows:
        peer = f"{r['peer']:.3f}" if "peer" in r else "-"
        diff = f"{r['diff']:.1e}" if "diff" in r else "-"
        print(f"| {r['estimator']} | {r['ffid']:.3f} | {r['floor']:.3f} ({r['floor_what']}) | {peer} | "
              f"{r.get('peer_name', '-')} | {diff} | {r.get('note', '')} |")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="one run a line; OBF-auto only without the load")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--load", type=int, default=2, help="busy processes of the loaded run (default 2)")
    args = p.parse_args()
    repeat = 1 if args.quick else args.repeat
    warm_up()
    records = {"printer (N 3000, 1001 taps)": printer_record(),
               "cd-player (N 1024, 101 taps)": cd_player_record()}
    for name, (u, y, window) in records.items():
        print_table(f"{name}, machine as it is (load average {load_average()})",
                    measure(u, y, window, repeat=repeat, obf_auto=True))
    with competing_load(args.load):
        for name, (u, y, window) in records.items():
            rows = measure(u, y, window, repeat=repeat, obf_auto=not args.quick)
            print_table(f"{name}, under {args.load} busy processes (load average {load_average()} at the end)", rows)


if __name__ == "__main__":
    main()
