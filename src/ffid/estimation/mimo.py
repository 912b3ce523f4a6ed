"""Results of estimation for several inputs and outputs: a matrix of non-causal FIR filters.

A MIMO model ``y_i = sum_j F_ij(q) u_j + v_i`` (``m`` inputs, ``p`` outputs) on the lags
``-n_ac..n_c`` is estimated one output row at a time: row ``i`` is the single-output
regression of ``y_i`` on ``Phi = [Phi(u_1) ... Phi(u_m)]``
(:meth:`ffid.regression.compression.ChannelData.output`), whose coefficients stack the
row's ``m`` filters, with a block-diagonal prior over them
(:func:`ffid.kernels.blocks.block_kernel`). With a full noise covariance
``Sigma = V diag(lambda) V^T`` across outputs, the rows are the outputs rotated to
``Y V`` (independent noise of variances ``lambda_k``), estimated one by one and rotated
back; that is exact for the prior whose rows are independent in those coordinates
(``docs/mimo.md``).

:class:`MIMOResult` holds the estimate; :func:`ffid.estimation.fit.fit_fir` builds it when
the signals have several columns.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ffid.estimation.results import FIRResult
from ffid.estimation.validation import Score
from ffid.regression.records import ChannelRecords
from ffid.regression.regressor import regressor
from ffid.regression.window import EDGES, LagWindow, row_times
from ffid.signals import fit_percent
from ffid.systems import fir_frequency_response
from ffid.util.validation import ValidationError, as_choice, readonly

__all__ = ["MIMOResult", "NOISE_COVARIANCES", "coefficient_fit"]

#: The ``noise_covariance`` options of :func:`ffid.fit_fir` for several outputs (or a matrix).
NOISE_COVARIANCES: tuple[str, ...] = ("diagonal", "full")


def coefficient_fit(coef: ArrayLike, true: ArrayLike) -> float:
    """``100 (1 - ||coef - true|| / ||true||)`` over all entries (all pairs stacked)."""
    c, t = np.asarray(coef, dtype=float), np.asarray(true, dtype=float)
    if c.shape != t.shape:
        raise ValidationError(f"coef and true must have the same shape; got {c.shape} and {t.shape}")
    value = fit_percent(t.ravel(), c.ravel(), centred=False)
    if value is None:
        raise ValidationError("true must not be all zero (the fit is relative to its norm)")
    return value


@dataclass(frozen=True)
class MIMOResult:
    """An estimated matrix of non-causal FIR filters ``y_i = sum_j F_ij(q) u_j + v_i``.

    Attributes
    ----------
    lags : ndarray of int, shape (n_theta,)
        ``-n_ac, ..., n_c`` (every pair).
    coef : ndarray, shape (p, m, n_theta)
        ``coef[i, j]``: the filter from input ``j`` to output ``i``, in lag order.
    noise_covariance : ndarray, shape (p, p)
        The noise covariance used: diagonal (each output's noise variance) or full.
    noise_covariance_method : {"diagonal", "full-ls-residuals", "full-given"}
    rows : tuple of FIRResult
        The single-output estimates the model is made of: of output ``i`` (diagonal noise) or
        of the rotated output ``Y V[:, k]`` (full noise, :attr:`rotation`). Each one's ``coef``
        stacks the ``m`` filters of its row (input ``j`` at ``j n_theta ...``), so its own
        ``predict``/``frequency_response`` do not apply; its ``kernel``, ``tuning``,
        ``noise_variance``, ``log_marginal_likelihood`` and ``cov`` do.
    rotation : ndarray, shape (p, p)
        ``V``: rows ``k`` of :attr:`rows` are the outputs ``Y V[:, k]`` (the identity for diagonal
        noise).
    n_samples, n_records : int
    edges : {"zero", "valid", "periodic"}
    pole_search : SharedPoleSearch or None
        With ``kernel="obf-auto"``: the shared poles and their order
        (:func:`ffid.estimation.channel_poles.find_shared_obf`).
    """

    lags: NDArray[np.int64]
    coef: NDArray[np.float64]
    noise_covariance: NDArray[np.float64]
    noise_covariance_method: str
    rows: tuple[FIRResult, ...] = field(repr=False)
    rotation: NDArray[np.float64] = field(repr=False)
    n_samples: int = 0
    n_records: int = 1
    edges: str = "zero"
    pole_search: Any = None

    @property
    def n_outputs(self) -> int:
        return int(self.coef.shape[0])

    @property
    def n_inputs(self) -> int:
        return int(self.coef.shape[1])

    @property
    def window(self) -> LagWindow:
        return LagWindow(self.n_ac, self.n_c)

    @property
    def n_ac(self) -> int:
        return int(-self.lags[0])

    @property
    def n_c(self) -> int:
        return int(self.lags[-1])

    @property
    def kernels(self) -> tuple[Any, ...]:
        """The prior of each row of :attr:`rows` (None for least squares)."""
        return tuple(r.kernel for r in self.rows)

    @property
    def kernel(self) -> Any:
        """The prior of the first row (all rows' kernels: :attr:`kernels`); None for least squares."""
        return self.rows[0].kernel

    @property
    def tuning(self) -> tuple[Any, ...]:
        """The tuning of each row of :attr:`rows` (None where not tuned)."""
        return tuple(r.tuning for r in self.rows)

    @property
    def estimator(self) -> str:
        return self.rows[0].estimator

    @property
    def log_marginal_likelihood(self) -> float | None:
        """``log p(Y | prior, Sigma)``: the sum over the rows (the rotation is orthogonal)."""
        values = [r.log_marginal_likelihood for r in self.rows]
        return None if any(v is None for v in values) else float(sum(values))  # type: ignore[arg-type]

    @functools.cached_property
    def cov(self) -> NDArray[np.float64] | None:
        """Covariance of each output row's stacked coefficients, shape ``(p, m n_theta, m n_theta)``
        (``coef[i].ravel()`` order), formed on first access; None without one. With full noise:
        ``sum_k V[i, k]^2 C_k`` over the rotated rows' covariances ``C_k``."""
        covs = [r.cov for r in self.rows]
        if any(c is None for c in covs):
            return None
        weights = self.rotation ** 2
        return readonly(np.einsum("ik,kab->iab", weights, np.stack(covs)))  # type: ignore[arg-type]

    def cross_cov(self, i: int, k: int) -> NDArray[np.float64] | None:
        """Covariance between the stacked coefficients of output rows `i` and `k`
        (``sum_l V[i, l] V[k, l] C_l``; zero for ``i != k`` with diagonal noise)."""
        covs = [r.cov for r in self.rows]
        if any(c is None for c in covs):
            return None
        v = self.rotation
        return readonly(sum(v[i, l] * v[k, l] * c for l, c in enumerate(covs)))  # type: ignore[arg-type]

    @property
    def std(self) -> NDArray[np.float64] | None:
        """Standard deviation of each coefficient, shape ``(p, m, n_theta)``; None without a covariance."""
        cov = self.cov
        if cov is None:
            return None
        d = np.clip(np.diagonal(cov, axis1=1, axis2=2), 0.0, None)
        return np.sqrt(d).reshape(self.coef.shape)

    def prior_check(self, *, level: float = 0.01, warn: bool = True) -> tuple[Any, ...] | None:
        """The prior check of every row of :attr:`rows` (:meth:`FIRResult.prior_check`; the score
        tests add the same variance to every input's filter of a row); None for least squares."""
        if self.kernel is None:
            return None
        return tuple(r.prior_check(level=level, warn=warn) for r in self.rows)

    def entry(self, i: int, j: int) -> "NonCausalEntry":
        """The filter ``F_ij`` (output `i`, input `j`) with its coefficients and standard deviations."""
        if not (0 <= i < self.n_outputs and 0 <= j < self.n_inputs):
            raise IndexError(f"entry ({i}, {j}) is outside a {self.n_outputs} x {self.n_inputs} model")
        std = self.std
        return NonCausalEntry(lags=self.lags, coef=self.coef[i, j], std=None if std is None else std[i, j])

    def predict(self, u: ArrayLike, *, edges: str | None = None) -> NDArray[np.float64]:
        """``sum_j F_ij(q) u_j`` on the regression rows of `u` (shape (N, m)): shape (rows, p)."""
        e = self.edges if edges is None else as_choice(edges, "edges", EDGES)
        u = ChannelRecords.from_signals(u, np.zeros((np.shape(u)[0] if np.ndim(u) else 0, 1))).u[0]
        if u.shape[1] != self.n_inputs:
            raise ValidationError(f"u must have {self.n_inputs} columns (inputs); got {u.shape[1]}")
        out = None
        for j in range(self.n_inputs):
            part = regressor(u[:, j], self.window, edges=e) @ self.coef[:, j].T  # type: ignore[arg-type]
            out = part if out is None else out + part
        assert out is not None
        return out

    def score(self, u: ArrayLike | Sequence[ArrayLike], y: ArrayLike | Sequence[ArrayLike], *,
              edges: str | None = None) -> tuple[Score, ...]:
        """Fit %, R^2 and RMSE of :meth:`predict` against each output of `y` on (held-out) records
        (``u`` (N, m), ``y`` (N, p), or lists of them): one :class:`~ffid.estimation.validation.Score`
        per output, the rows of all records stacked (as :func:`ffid.estimation.validation.score`)."""
        e = self.edges if edges is None else as_choice(edges, "edges", EDGES)
        records = ChannelRecords.from_signals(u, y)
        if records.n_inputs != self.n_inputs or records.n_outputs != self.n_outputs:
            raise ValidationError(
                f"u and y must have {self.n_inputs} and {self.n_outputs} columns (the model's inputs and outputs); "
                f"got {records.n_inputs} and {records.n_outputs}")
        records.check_window(self.window, e)
        ys, preds = [], []
        for ui, yi in records:
            ys.append(yi[row_times(ui.shape[0], self.window, e)])  # type: ignore[arg-type]
            preds.append(self.predict(ui, edges=e))
        yy, pp = np.concatenate(ys), np.concatenate(preds)
        out = []
        for i in range(self.n_outputs):
            err, dev = yy[:, i] - pp[:, i], yy[:, i] - yy[:, i].mean()
            den, sse = float(dev @ dev), float(err @ err)
            out.append(Score(fit_percent=fit_percent(yy[:, i], pp[:, i]), r2=None if den == 0.0 else 1.0 - sse / den,
                             rmse=float(np.sqrt(sse / yy.shape[0])), n_rows=int(yy.shape[0]),
                             n_records=records.n_records, edges=e))
        return tuple(out)

    def frequency_response(self, w: ArrayLike, *, fs: float | None = None) -> NDArray[np.complex128]:
        """``F(e^{i w})`` of every pair, shape ``(len(w), p, m)`` (`w` in rad/sample, or Hz with `fs`)."""
        resp = [[fir_frequency_response(self.coef[i, j], self.lags, w, fs=fs) for j in range(self.n_inputs)]
                for i in range(self.n_outputs)]
        return np.moveaxis(np.asarray(resp), -1, 0)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (coefficients, standard deviations, noise covariance, the rows' priors)."""
        std = self.std
        return {
            "lags": self.lags.tolist(),
            "n_inputs": self.n_inputs,
            "n_outputs": self.n_outputs,
            "coef": self.coef.tolist(),
            "std": None if std is None else std.tolist(),
            "noise_covariance": self.noise_covariance.tolist(),
            "noise_covariance_method": self.noise_covariance_method,
            "rotation": self.rotation.tolist(),
            "rows": [{"kernel": None if r.kernel is None else r.kernel.to_dict(),
                      "noise_variance": r.noise_variance,
                      "noise_variance_method": r.noise_variance_method,
                      "log_marginal_likelihood": r.log_marginal_likelihood,
                      "tuning": None if r.tuning is None else r.tuning.to_dict(brief=True)}
                     for r in self.rows],
            "log_marginal_likelihood": self.log_marginal_likelihood,
            "pole_search": None if self.pole_search is None else self.pole_search.to_dict(),
            "n_samples": self.n_samples,
            "n_records": self.n_records,
            "edges": self.edges,
        }


@dataclass(frozen=True)
class NonCausalEntry:
    """One filter ``F_ij`` of a :class:`MIMOResult`: ``lags``, ``coef`` and ``std``."""

    lags: NDArray[np.int64]
    coef: NDArray[np.float64]
    std: NDArray[np.float64] | None = None

    def frequency_response(self, w: ArrayLike, *, fs: float | None = None) -> NDArray[np.complex128]:
        return fir_frequency_response(self.coef, self.lags, w, fs=fs)


def rows_to_coef(row_coefs: Sequence[NDArray[np.float64]], rotation: NDArray[np.float64],
                 n_inputs: int) -> NDArray[np.float64]:
    """Coefficients (p, m, n_theta) from the rows' stacked estimates rotated back by `rotation`."""
    stacked = np.stack(row_coefs)            # (p, m n) in rotated coordinates
    coef = rotation @ stacked                # theta_i = sum_k V[i, k] theta'_k
    p = coef.shape[0]
    return coef.reshape(p, n_inputs, -1)
