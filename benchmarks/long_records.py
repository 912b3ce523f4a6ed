"""Benchmark: long records (issue 17): TC tuned by ML at N = 1e6, and Gram statistics from chunks.

Data: white-noise input, a two-sided response with a different decay on each side
(causal ``0.2 exp(-k/60) cos(0.2 k)``, anti-causal ``0.1 exp(-|k|/8) cos(0.5 k)``), noise
variance 0.3, seed 0, ``edges="zero"``. Tasks, each in its own subprocess (so the peak
resident memory, ``ru_maxrss``, is that task's; it includes the interpreter and the data):

* ``build``: ``RegressionData.from_signals`` (the FFT Gram path at this size).
* ``tc-ml``: ``tune_kernel(data, TC())`` (``start="auto"``: the pilot start where it is
  better; the per-evaluation route ``"auto"``: the Cholesky of the Gram form from
  ``CHOLESKY_MIN_N`` coefficients on, the exact QR as fallback).
* ``tc-ml-given``: the same with ``start="given"`` (the old start).
* ``tc-ml-qr``: the default start with every evaluation by the exact QR route (the old route).
* each tuning line also prints its **floor**: the time of one solve of its route times the
  solves, plus one gradient times the gradients and one Hessian (from the triangular
  inverse of its point's gradient, as the tuner forms it) times the Hessians, timed in the
  same process after the tuning.
* ``routes``: one evaluation by each route at the default start, alternately three times in
  one process (the Cholesky of the Gram form, with its one-off ``B^T B``, and the exact QR),
  minimum and median: the floor of each route in the same run.
* ``chunks``: :func:`ffid.regression.chunks.chunked_statistics` of a memory-mapped ``.npy``
  record of ``--chunk-n`` samples (default 1e8, white noise; written to a temporary
  directory first by another process, not timed), window ``--chunk-side`` (default 200
  each side); the peak is that of the process that reads the record.

Run::

    PYTHONPATH=src .venv/bin/python benchmarks/long_records.py                 # all tasks
    PYTHONPATH=src .venv/bin/python benchmarks/long_records.py --tasks build tc-ml
    PYTHONPATH=src .venv/bin/python benchmarks/long_records.py --n 200000 --side 500   # smaller
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
import warnings

import numpy as np

TASKS = ["build", "routes", "tc-ml", "tc-ml-given", "tc-ml-qr", "chunks"]
NOISE = 0.3


def _data(n, side, seed=0):
    import scipy.signal

    from ffid import LagWindow

    rng = np.random.default_rng(seed)
    w = LagWindow(side, side)
    k = w.lags
    theta0 = np.where(k > 0, 0.2 * np.exp(-k / 60.0) * np.cos(0.2 * k),
                      0.1 * np.exp(-np.abs(k) / 8.0) * np.cos(0.5 * k))
    u = rng.standard_normal(n)
    y = scipy.signal.fftconvolve(u, theta0)[side: side + n] + np.sqrt(NOISE) * rng.standard_normal(n)
    return u, y, w


def _peak():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def _tuning(task, data):
    """Tune TC(); count evaluations, gradients and Hessians; time one of each for the floor."""
    import ffid.estimation.solvers as solvers
    from ffid import TC
    from ffid.estimation.tuning import tune_kernel

    counts = {"solve": 0, "gradient": 0, "hessian": 0}
    made = []
    solve, grad, hess, init = (solvers.TriangularData.solve, solvers.TriangularSolve.weight_gradient,
                               solvers.TriangularSolve.weight_hessian, solvers.TriangularData.__init__)

    def count(name, fun):
        def wrapped(*a, **k):
            counts[name] += 1
            return fun(*a, **k)
        return wrapped

    def init_kept(self, *a, **k):
        init(self, *a, **k)
        made.append(self)

    solvers.TriangularData.solve = count("solve", solve)
    solvers.TriangularSolve.weight_gradient = count("gradient", grad)
    solvers.TriangularSolve.weight_hessian = count("hessian", hess)
    solvers.TriangularData.__init__ = init_kept
    if task == "tc-ml-qr":
        solvers.CHOLESKY_MIN_N = 10**9
    start = "given" if task == "tc-ml-given" else "auto"
    t0 = time.perf_counter()
    res = tune_kernel(data, TC(), noise_variance=NOISE, start=start)
    seconds = time.perf_counter() - t0
    solvers.TriangularData.solve, solvers.TriangularSolve.weight_gradient = solve, grad
    solvers.TriangularSolve.weight_hessian = hess
    tri = made[-1]
    used = dict(tri.counts)
    # floor: one evaluation of the route taken most (solve + gradient) and one Hessian
    form = res.kernel.factor_form(data.window)
    from ffid.estimation.tuning import _Units  # the tuner's normalisation, for a like-for-like evaluation

    units = _Units.of(data)
    k_n = units.kernel_to(res.kernel)
    f_n = k_n.factor_form(data.window)
    s_n = units.noise_to(NOISE)
    route = "cholesky" if used["cholesky"] >= used["qr"] else "qr"
    from ffid.util.blas import one_blas_thread

    with one_blas_thread():
        t0 = time.perf_counter()
        sol = tri.cholesky_solve(f_n.weights, s_n) if route == "cholesky" else tri.qr_solve(f_n.weights, s_n)
        t_solve = time.perf_counter() - t0
        t0 = time.perf_counter()
        sol.weight_gradient(f_n.gradients, f_n.weights)
        t_grad = time.perf_counter() - t0
        jac = np.array([f_n.gradients[h] for h in f_n.gradients])
        # a Hessian as the tuner forms it: from the triangular inverse its gradient formed
        rb_inv = sol.inverse_factor()
        t0 = time.perf_counter()
        sol.weight_hessian(jac, np.zeros((jac.shape[0], jac.shape[0], jac.shape[1])), f_n.weights, rb_inv=rb_inv)
        t_hess = time.perf_counter() - t0
        del rb_inv
        qr_value = tri.qr_solve(f_n.weights, s_n).log_ml
    del form
    floor = t_solve * counts["solve"] + t_grad * counts["gradient"] + t_hess * counts["hessian"]
    return {
        "seconds": seconds, "value": res.value, "floor": floor, "counts": counts, "routes": used,
        "one_solve": t_solve, "one_gradient": t_grad, "one_hessian": t_hess,
        "origin": res.starts[0].origin if res.starts else "-",
        "converged": bool(res.converged),
        "log_ml_routes_differ": float(sol.log_ml - qr_value),
        "kernel": repr(res.kernel),
    }


def _routes(data):
    """Time one evaluation of each route, alternately, in this process."""
    from ffid import TC
    from ffid.estimation.solvers import TriangularData
    from ffid.estimation.tuning import _Units
    from ffid.util.blas import one_blas_thread

    units = _Units.of(data)
    norm = units.normalised(data)
    form = units.kernel_to(TC()).factor_form(data.window)
    s = units.noise_to(NOISE)
    out = {"cholesky": [], "qr": []}
    with one_blas_thread():
        t0 = time.perf_counter()
        tri = TriangularData(norm, form.f, route="cholesky")
        tri.gram_form()
        out["setup_cholesky"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        tri_qr = TriangularData(norm, form.f, route="qr")
        out["setup_qr"] = time.perf_counter() - t0
        values = {}
        for _ in range(3):
            for route, fun in (("cholesky", tri.cholesky_solve), ("qr", tri_qr.qr_solve)):
                t0 = time.perf_counter()
                sol = fun(form.weights, s)
                out[route].append(time.perf_counter() - t0)
                values[route] = sol.log_ml
    out["log_ml_differ"] = values["cholesky"] - values["qr"]
    out["seconds"] = min(out["cholesky"])
    return out


def _write_record(directory, n):
    """``u.npy`` and ``y.npy`` of `n` samples in `directory`, written in pieces (its own process,
    so that the pages it dirties do not count in the statistics' peak)."""
    rng = np.random.default_rng(1)
    for name in ("u", "y"):
        arr = np.lib.format.open_memmap(os.path.join(directory, f"{name}.npy"), mode="w+",
                                        dtype=np.float64, shape=(n,))
        step = 10**7
        for i in range(0, n, step):
            arr[i: i + step] = rng.standard_normal(min(step, n - i))
        arr.flush()
        del arr


def _chunks(directory, side):
    from ffid import LagWindow
    from ffid.regression.chunks import chunked_statistics

    w = LagWindow(side, side)
    base = _peak()
    u = np.load(os.path.join(directory, "u.npy"), mmap_mode="r")
    y = np.load(os.path.join(directory, "y.npy"), mmap_mode="r")
    t0 = time.perf_counter()
    g, c, yty, rows = chunked_statistics(u, y, w)
    seconds = time.perf_counter() - t0
    return {"seconds": seconds, "rows": rows, "check": float(np.trace(g)), "peak_before": base,
            "n_theta": w.n_theta, "n": int(u.shape[0])}


def _child(task, n, side, chunk_n, chunk_side, directory=None):
    import ffid
    from ffid import RegressionData
    from ffid.estimation.tuning import BoundaryWarning

    warnings.simplefilter("ignore", BoundaryWarning)
    out = {"task": task, "ffid": ffid.__version__}
    if task == "chunks-write":
        _write_record(directory, chunk_n)
    elif task == "chunks":
        out.update(_chunks(directory, chunk_side))
    else:
        u, y, w = _data(n, side)
        t0 = time.perf_counter()
        data = RegressionData.from_signals(u, y, w)
        out["build"] = time.perf_counter() - t0
        out["compression"] = data.compression
        del u, y
        if task == "build":
            out["seconds"] = out["build"]
        elif task == "routes":
            out.update(_routes(data))
        else:
            out.update(_tuning(task, data))
        out["n"] = n
    out["peak_bytes"] = _peak()
    print(json.dumps(out))


def _run(args, task):
    if task == "chunks":
        with tempfile.TemporaryDirectory() as tmp:
            first = _run_child(args, "chunks-write", tmp)
            return first if "error" in first else _run_child(args, "chunks", tmp)
    return _run_child(args, task)


def _run_child(args, task, directory=None):
    cmd = [sys.executable, os.path.abspath(__file__), "--child", task, "--n", str(args.n), "--side", str(args.side),
           "--chunk-n", str(args.chunk_n), "--chunk-side", str(args.chunk_side)]
    if directory is not None:
        cmd += ["--dir", directory]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        return {"task": task, "error": proc.stderr.strip().splitlines()[-1][:100]}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", choices=TASKS, default=TASKS)
    parser.add_argument("--n", type=int, default=1_000_000)
    parser.add_argument("--side", type=int, default=2000)
    parser.add_argument("--chunk-n", type=int, default=100_000_000)
    parser.add_argument("--chunk-side", type=int, default=200)
    parser.add_argument("--child", help=argparse.SUPPRESS)
    parser.add_argument("--dir", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        _child(args.child, args.n, args.side, args.chunk_n, args.chunk_side, args.dir)
        return
    print(f"{os.cpu_count()} CPUs; load average at start {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"{'task':12} {'N':>10} {'n_th':>5} {'build s':>8} {'task s':>8} {'floor s':>8} {'peak MiB':>9}  details")
    for task in args.tasks:
        r = _run(args, task)
        if "error" in r:
            print(f"{task:12} failed: {r['error']}", flush=True)
            continue
        n_theta = 2 * (args.chunk_side if task == "chunks" else args.side) + 1
        floor = f"{r['floor']:8.2f}" if "floor" in r else f"{'-':>8}"
        build = f"{r['build']:8.2f}" if "build" in r else f"{'-':>8}"
        if task.startswith("tc-ml"):
            details = (f"start {r['origin']}, evaluations {r['counts']}, routes {r['routes']}, one solve "
                       f"{r['one_solve']:.2f} s / gradient {r['one_gradient']:.2f} s / Hessian {r['one_hessian']:.2f} s, "
                       f"converged {r['converged']}, log ML {r['value']:.6f} (Cholesky - QR at the optimum "
                       f"{r['log_ml_routes_differ']:.2g})")
        elif task == "routes":
            def stat(v):
                return f"min {min(v):.2f} s, median {sorted(v)[1]:.2f} s"
            details = (f"one evaluation: Cholesky {stat(r['cholesky'])} (set-up with B^T B {r['setup_cholesky']:.2f} s); "
                       f"QR {stat(r['qr'])} (set-up {r['setup_qr']:.2f} s); log ML Cholesky - QR "
                       f"{r['log_ml_differ']:.3g}")
        elif task == "chunks":
            details = f"memory-mapped .npy, rows {r['rows']}, peak before the statistics {r['peak_before'] / 2**20:.0f} MiB"
        else:
            details = f"compression {r.get('compression')}"
        print(f"{task:12} {r['n']:10d} {n_theta:5d} {build} {r['seconds']:8.2f} {floor} "
              f"{r['peak_bytes'] / 2**20:9.0f}  {details}", flush=True)
    print(f"load average at end {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
