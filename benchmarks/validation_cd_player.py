"""Study: validation on measured data (the DaISy CD-player arm), estimation on one half, scores on the other.

The file (2048 x 4, whitespace-separated: columns 1-2 inputs, 3-4 outputs) is shipped as
``tests/data/cd_player_arm.dat`` (the default path). The inverse model is fitted with ``u`` = output column 3 and
``y`` = input column 1 (1-based, as the DaISy description counts), on the first half of the
samples; :func:`ffid.compare` scores each model on the second half, and each model gets a
residual analysis on the validation half and a window check.

Run:

    .venv/bin/python benchmarks/validation_cd_player.py
    .venv/bin/python benchmarks/validation_cd_player.py FILE --n-ac 30 --n-c 30
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np

import ffid
from ffid.estimation.tuning import BoundaryWarning


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("path", nargs="?", default=str(Path(__file__).resolve().parents[1] / "tests" / "data" / "cd_player_arm.dat"))
    p.add_argument("--n-ac", type=int, default=50)
    p.add_argument("--n-c", type=int, default=50)
    p.add_argument("--u-col", type=int, default=3, help="1-based column of u (default 3: first output)")
    p.add_argument("--y-col", type=int, default=1, help="1-based column of y (default 1: first input)")
    args = p.parse_args()
    data = np.loadtxt(args.path)
    u, y = data[:, args.u_col - 1], data[:, args.y_col - 1]
    half = u.size // 2
    ue, ye, uv, yv = u[:half], y[:half], u[half:], y[half:]
    window = dict(n_ac=args.n_ac, n_c=args.n_c)
    models = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        models["LS"] = ffid.fit_fir(ue, ye, **window)
        for name, kernel in (("Ridge (ML)", ffid.Ridge()), ("TC (ML)", ffid.TC()), ("DC (ML)", ffid.DC()),
                             ("SS (ML)", ffid.SS())):
            models[name] = ffid.fit_fir(ue, ye, **window, kernel=kernel, tune="ml")
    table = ffid.compare(models, uv, yv)
    print(f"estimation: samples 0..{half - 1}, validation: {half}..{u.size - 1}; "
          f"u = column {args.u_col}, y = column {args.y_col}; n_ac = {args.n_ac}, n_c = {args.n_c}\n")
    print(table.to_markdown())
    for name in table.names:
        m = models[name]
        print(f"## {name}")
        print("on the estimation half:", m.score(ue, ye))
        print(m.residual_analysis(uv, yv).summary())
        print(m.window_check())
        print()


if __name__ == "__main__":
    main()
