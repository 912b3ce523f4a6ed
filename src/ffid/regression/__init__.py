"""Regression data: from signals to the compressed linear regression ``y = Phi theta + v``.

* :mod:`~ffid.regression.window` -- the lag window ``-n_ac..n_c`` and the regression rows;
* :mod:`~ffid.regression.records` -- input/output records, validated once;
* :mod:`~ffid.regression.regressor` -- the regression matrix Phi (paper eq. 2);
* :mod:`~ffid.regression.gram` -- ``Phi^T Phi``, ``Phi^T y`` by FFT without forming Phi;
* :mod:`~ffid.regression.compression` -- :class:`RegressionData`, the triangular factor of
  ``[Phi y]`` that every estimator works from;
* :mod:`~ffid.regression.folds` -- :class:`Folds`, cross-validation folds of the rows, each
  compressed the same way;
* :mod:`~ffid.regression.chunks` -- the Gram statistics of records longer than memory (blocks,
  memory-mapped arrays, dask arrays).

May import :mod:`ffid.util`, :mod:`ffid.systems` and :mod:`ffid.interop`.
"""

from ffid.regression.compression import COMPRESSIONS, ChannelData, RegressionData
from ffid.regression.chunks import block_statistics, chunked_regression_data, chunked_statistics
from ffid.regression.folds import Folds
from ffid.regression.gram import channel_statistics, regression_statistics
from ffid.regression.records import ChannelRecords, Records, as_channel_records, as_records
from ffid.regression.regressor import regressor
from ffid.regression.window import EDGES, Edges, LagWindow, row_times

__all__ = [
    "ChannelData",
    "ChannelRecords",
    "as_channel_records",
    "channel_statistics",
    "LagWindow",
    "EDGES",
    "Edges",
    "row_times",
    "Records",
    "as_records",
    "regressor",
    "regression_statistics",
    "chunked_statistics",
    "block_statistics",
    "chunked_regression_data",
    "RegressionData",
    "COMPRESSIONS",
    "Folds",
]
