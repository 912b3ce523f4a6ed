"""Cross-validation folds of the regression rows, in compressed form.

A :class:`Folds` splits the regression rows of one or several records into
``K`` disjoint folds and keeps, for each fold ``k``, the upper-triangular
factor ``R_k`` of that fold's ``[Phi_k y_k]`` (as :class:`RegressionData`
does for all rows). From these, without going back to the samples:

* the training data of fold ``k`` (all rows but fold ``k``) is the QR factor
  of the stacked ``R_j``, ``j != k`` (:meth:`Folds.training`);
* the squared validation error of a coefficient vector ``theta`` on fold ``k``
  is ``||R_k [theta; -1]||^2 = ||y_k - Phi_k theta||^2``
  (:meth:`Folds.validation_error`).

Two splits:

* ``"blocked"``: the rows of every record cut into ``K`` contiguous blocks of
  (nearly) equal length, fold ``k`` holding block ``k`` of every record.
  Contiguous blocks, not shuffled rows, so that a fold is a stretch of the
  experiment (neighbouring rows share input samples and coloured noise);
* ``"records"``: leave one experiment out, one fold per record.

The rows of a regression ``y = Phi theta + v`` with a known input are
conditionally independent given ``u`` when ``v`` is white, so the validation
error of a fold is an honest estimate of the prediction error on new data
with the same input statistics.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ffid.regression.compression import RegressionData, triangular_factor
from ffid.regression.records import Records
from ffid.regression.regressor import regression_block
from ffid.regression.window import Edges, LagWindow, n_rows
from ffid.util.validation import ValidationError, as_choice

__all__ = ["Folds", "SPLITS", "DEFAULT_N_FOLDS"]

Split = Literal["auto", "blocked", "records"]
SPLITS: tuple[str, ...] = ("auto", "blocked", "records")
#: Folds of the blocked split unless told otherwise.
DEFAULT_N_FOLDS = 5


@dataclass(frozen=True, eq=False)
class Folds:
    """Disjoint folds of the regression rows, each compressed to its triangular factor.

    Build with :meth:`from_records`.

    Attributes
    ----------
    window : LagWindow
    edges : {"zero", "valid", "periodic"}
    split : {"blocked", "records"}
    factors : tuple of ndarray, shape (n_theta + 1, n_theta + 1)
        Upper-triangular ``R_k`` with ``R_k^T R_k = [Phi_k y_k]^T [Phi_k y_k]``.
    n_rows : tuple of int
        Regression rows of each fold.
    n_records : int
    """

    window: LagWindow
    edges: str
    split: str
    factors: tuple[NDArray[np.float64], ...] = field(repr=False)
    n_rows: tuple[int, ...]
    n_records: int

    @classmethod
    def from_records(
        cls,
        records: Records,
        window: LagWindow,
        *,
        edges: Edges = "zero",
        split: Split = "auto",
        n_folds: int | None = None,
    ) -> "Folds":
        """Split the regression rows of `records` into folds.

        Parameters
        ----------
        records : Records
        window : LagWindow
        edges : {"zero", "valid", "periodic"}
            The rows of a ``"periodic"`` record are those of its circular regressor, so a
            blocked fold is a stretch of the period whose regressors wrap around it.
        split : {"auto", "blocked", "records"}
            ``"auto"``: leave one record out when there are several records and
            `n_folds` is not given, blocked folds otherwise.
        n_folds : int, optional
            Folds of the blocked split (default :data:`DEFAULT_N_FOLDS`); each
            fold needs at least one row of every record. Not with ``"records"``.
        """
        if not isinstance(records, Records):
            raise TypeError(f"records must be a ffid.regression.Records; got {type(records).__name__}")
        edges = records.check_window(window, edges)  # type: ignore[assignment]
        split = as_choice(split, "split", SPLITS)  # type: ignore[assignment]
        if split == "auto":
            split = "records" if records.n_records > 1 and n_folds is None else "blocked"
        if split == "records":
            if n_folds is not None:
                raise ValidationError(f"n_folds applies to split='blocked'; got n_folds={n_folds} with split='records'")
            if records.n_records < 2:
                raise ValidationError("split='records' (leave one record out) needs at least 2 records; got 1")
            blocks = [[regression_block(ui, yi, window, edges)] for ui, yi in records]
        else:
            blocks = _blocked(records, window, edges, DEFAULT_N_FOLDS if n_folds is None else n_folds)
        width = window.n_theta + 1
        factors = tuple(triangular_factor(fold, width) for fold in blocks)
        sizes = tuple(sum(b.shape[0] for b in fold) for fold in blocks)
        for r in factors:
            r.setflags(write=False)
        return cls(window=window, edges=edges, split=split, factors=factors, n_rows=sizes,
                   n_records=records.n_records)

    @classmethod
    def from_signals(cls, u: ArrayLike, y: ArrayLike, window: LagWindow, *, edges: Edges = "zero",
                     split: Split = "auto", n_folds: int | None = None) -> "Folds":
        """As :meth:`from_records`, from signals (one record or a list of records)."""
        return cls.from_records(Records.from_signals(u, y), window, edges=edges, split=split, n_folds=n_folds)

    @property
    def n_folds(self) -> int:
        return len(self.factors)

    @property
    def n_samples(self) -> int:
        """Regression rows, all folds."""
        return sum(self.n_rows)

    def _data(self, factor: NDArray[np.float64], rows: int, n_records: int) -> RegressionData:
        return RegressionData(window=self.window, edges=self.edges, n_samples=rows, n_records=n_records,
                              R=factor, compression="qr")

    @functools.cached_property
    def data(self) -> RegressionData:
        """The regression data of all rows (as :meth:`RegressionData.from_records` gives, up to rounding)."""
        return self._data(triangular_factor(self.factors, self.window.n_theta + 1), self.n_samples,
                          self.n_records)

    def training(self, k: int) -> RegressionData:
        """The regression data of every fold but `k`."""
        k = self._index(k)
        if k not in self._trained:
            self._trained[k] = self._training(k)
        return self._trained[k]

    @functools.cached_property
    def _trained(self) -> dict[int, RegressionData]:
        return {}

    def _training(self, k: int) -> RegressionData:
        others = [r for j, r in enumerate(self.factors) if j != k]
        n_records = self.n_records - 1 if self.split == "records" else self.n_records
        return self._data(triangular_factor(others, self.window.n_theta + 1), self.n_samples - self.n_rows[k],
                          n_records)

    def validation(self, k: int) -> RegressionData:
        """The regression data of fold `k` alone."""
        k = self._index(k)
        return self._data(self.factors[k], self.n_rows[k], 1 if self.split == "records" else self.n_records)

    def validation_error(self, k: int, theta: ArrayLike) -> float:
        """``||y_k - Phi_k theta||^2`` on fold `k`."""
        k = self._index(k)
        theta = np.asarray(theta, dtype=float)
        if theta.shape != (self.window.n_theta,):
            raise ValidationError(f"theta must have shape ({self.window.n_theta},); got {theta.shape}")
        e = self.factors[k] @ np.append(theta, -1.0)
        return float(e @ e)

    def _index(self, k: int) -> int:
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 0 <= k < self.n_folds:
            raise ValidationError(f"k must be a fold index 0..{self.n_folds - 1}; got {k!r}")
        return int(k)


def _blocked(records: Records, window: LagWindow, edges: str, n_folds: int) -> list[list[NDArray[np.float64]]]:
    """``[Phi y]`` of block `k` of every record, for each fold `k`."""
    if isinstance(n_folds, bool) or not isinstance(n_folds, (int, np.integer)) or n_folds < 2:
        raise ValidationError(f"n_folds must be an integer >= 2; got {n_folds!r}")
    shortest = min(n_rows(ui.size, window, edges) for ui in records.u)
    if shortest < n_folds:
        raise ValidationError(
            f"n_folds={n_folds} needs at least {n_folds} regression rows in every record; the shortest "
            f"record has {shortest} (give fewer folds)"
        )
    folds: list[list[NDArray[np.float64]]] = [[] for _ in range(n_folds)]
    for ui, yi in records:
        block = regression_block(ui, yi, window, edges)
        cuts = np.linspace(0, block.shape[0], n_folds + 1).round().astype(int)
        for k in range(n_folds):
            folds[k].append(np.asfortranarray(block[cuts[k]:cuts[k + 1]]))
        del block
    return folds
