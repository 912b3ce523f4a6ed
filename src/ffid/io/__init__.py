"""Files: measured data in (CSV, TSV, DaISy .dat/.txt, NPZ, MAT), model files in and out, all writes atomic.

* :mod:`~ffid.io.atomic` -- atomic writes that never overwrite an input;
* :mod:`~ffid.io.datafiles` -- reading columns of CSV / TSV / .dat / NPZ / MAT files;
* :mod:`~ffid.io.modelfile` -- the versioned model JSON file (``docs/model-file.md``).

May import everything below it (:mod:`ffid.util` to :mod:`ffid.estimation`).
"""

from ffid.io.datafiles import DataFileError, list_columns, read_column, read_columns, write_csv
from ffid.io.modelfile import ModelFileError, SavedMIMOModel, SavedModel, load_model, model_from_dict, model_to_dict, save_model

__all__ = [
    "DataFileError",
    "list_columns",
    "read_column",
    "read_columns",
    "write_csv",
    "ModelFileError",
    "SavedModel",
    "SavedMIMOModel",
    "load_model",
    "save_model",
    "model_to_dict",
    "model_from_dict",
]
