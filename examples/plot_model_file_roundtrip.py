"""
The model file: from the command line to Python and back
========================================================

``ffid fit --out model.json`` writes the model file (docs/model-file.md);
:func:`ffid.load_model` reads it, and ``ffid apply`` turns a reference into the
feedforward signal. The numbers round-trip exactly: the model read back is the model
:func:`ffid.fit_fir` gives in Python on the same data, and ``ffid apply`` writes what
:func:`ffid.apply_fir` computes.
"""

import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

import ffid
from ffid.io import read_columns
from ffid.plotting import plot_coefficients

# %%
# A data file (measured output ``y_meas``, reference ``r``) and a reference to follow.
folder = Path(tempfile.mkdtemp())
rng = np.random.default_rng(2)
taps = np.array([0.2, -0.6, 1.5, 0.4, -0.1])          # lags -2..2: a little preview
y_meas = rng.standard_normal(400)
r = np.convolve(y_meas, taps)[2:402] + 0.05 * rng.standard_normal(400)
np.savetxt(folder / "machine.csv", np.column_stack([y_meas, r]), delimiter=",",
           header="y_meas,r", comments="", fmt="%.17g")
move = np.sin(np.linspace(0.0, np.pi, 50)) ** 2
np.savetxt(folder / "move.csv", move, header="r", comments="", fmt="%.17g")


def ffid_cli(*args):
    """Run the ffid command in the data folder; return its stdout."""
    done = subprocess.run([sys.executable, "-m", "ffid", *args], cwd=folder,
                          capture_output=True, text=True, check=True)
    return done.stdout


# %%
# Fit on the command line, read the model file back in Python.
ffid_cli("fit", "machine.csv", "--u", "y_meas", "--y", "r", "--n-ac", "5", "--n-c", "5",
         "--kernel", "tc", "--tune", "ml", "--save-cov", "--out", "model.json")
model = ffid.load_model(folder / "model.json")
same = ffid.fit_fir(y_meas, r, n_ac=5, n_c=5, kernel=ffid.TC(), tune="ml")
print(model.command)
print("same coefficients as in Python:", np.array_equal(model.result.coef, same.coef))
fig = plot_coefficients(model.result.lags, model.result.coef, model.std)

# %%
# The feedforward on the command line and in Python.
ffid_cli("apply", "model.json", "move.csv", "--out", "ff.csv")
t, ff_cli = read_columns(folder / "ff.csv", ["t", "ff"])
ff = ffid.apply_fir(model.result, move)
same_signal = np.array_equal(t, ff.t) and np.array_equal(ff_cli, ff.values)
print("ffid apply gives apply_fir's signal:", same_signal)
