"""Validating an estimated model on data: scores, comparisons, residual analysis, window check.

* :func:`score` -- fit in percent, ``R^2`` and RMSE of the prediction ``F(q) u`` on
  (held-out) records; :class:`Score`;
* :func:`compare` -- several models scored on the same records, best first
  (:class:`Comparison`, MATLAB's ``compare``);
* :func:`residual_analysis` -- the residuals' autocorrelation and their cross-correlation
  with the input, with the Ljung-Box whiteness test and a chi-square independence test
  (:class:`ResidualAnalysis`, MATLAB's ``resid``); :func:`autocorrelation`,
  :func:`cross_correlation`, :func:`ljung_box`, :func:`independence_test`;
* :func:`window_check` -- has the estimate decayed at both edges of its lag window?
  (:class:`WindowCheck`, :class:`WindowWarning`).

The functions take any model with ``lags``, ``coef``, ``edges`` and ``predict`` (an
:class:`~ffid.estimation.results.FIRResult`, whose methods :meth:`score`,
:meth:`residual_analysis` and :meth:`window_check` call them). For the paper's inverse
model the "input" ``u`` of the regression is the measured closed-loop output and ``y`` the
reference (``docs/conventions.md``); the cross-correlation is with that ``u``.
See ``docs/validation.md``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import linalg, stats

from ffid.regression.records import Records, as_records
from ffid.regression.window import EDGES, row_times
from ffid.signals import fit_percent
from ffid.util.validation import ValidationError, as_choice, as_nonneg_int, as_positive_float, readonly

__all__ = [
    "Score",
    "score",
    "ComparisonRow",
    "Comparison",
    "compare",
    "ResidualAnalysis",
    "residual_analysis",
    "autocorrelation",
    "cross_correlation",
    "ljung_box",
    "independence_test",
    "WindowCheck",
    "WindowWarning",
    "window_check",
]


class WindowWarning(UserWarning):
    """The estimate has not decayed at an edge of its lag window: a larger ``n_ac`` or ``n_c``
    may be needed (:func:`window_check`)."""


# ------------------------------------------------------------------ predictions


@dataclass(frozen=True)
class _Rows:
    """Measured and predicted output on the regression rows of each record, and the residuals."""

    times: tuple[NDArray[np.int64], ...]
    y: tuple[NDArray[np.float64], ...]
    y_hat: tuple[NDArray[np.float64], ...]
    u: tuple[NDArray[np.float64], ...]

    @property
    def residuals(self) -> tuple[NDArray[np.float64], ...]:
        return tuple(a - b for a, b in zip(self.y, self.y_hat))


def _as_model(model: Any) -> Any:
    """A FIRResult, or the result of a fitted KernelFIR."""
    if hasattr(model, "result_"):  # a fitted KernelFIR
        model = model.result_
    if not (hasattr(model, "lags") and hasattr(model, "coef") and hasattr(model, "predict")
            and hasattr(model, "edges")):
        raise TypeError(f"model must be a FIRResult (lags, coef, edges, predict) or a fitted KernelFIR; "
                        f"got {type(model).__name__}")
    return model


def _edges(model: Any, edges: str | None) -> str:
    return model.edges if edges is None else as_choice(edges, "edges", EDGES)


def _predict_rows(model: Any, u: ArrayLike | Sequence[ArrayLike], y: ArrayLike | Sequence[ArrayLike],
                  edges: str | None) -> _Rows:
    """Validate the records and predict ``F(q) u`` on the regression rows of each."""
    e = _edges(model, edges)
    records = Records.from_signals(u, y)
    records.check_window(model.window, e)
    times, ys, preds = [], [], []
    for ui, yi in records:
        t = row_times(ui.size, model.window, e)  # type: ignore[arg-type]
        times.append(t)
        ys.append(yi[t])
        preds.append(np.asarray(model.predict(ui, edges=e), dtype=float))
    return _Rows(tuple(times), tuple(ys), tuple(preds), records.u)


# ----------------------------------------------------------------------- scores


@dataclass(frozen=True)
class Score:
    """How well ``F(q) u`` predicts ``y`` on the regression rows of some records.

    Attributes
    ----------
    fit_percent : float or None
        ``100 (1 - ||y - y_hat|| / ||y - mean(y)||)`` (:func:`ffid.signals.fit_percent`;
        MATLAB's ``compare``); 100 is perfect, 0 is no better than the mean, it can be
        negative. None when ``y`` is constant on the rows.
    r2 : float or None
        ``1 - ||y - y_hat||^2 / ||y - mean(y)||^2`` (scikit-learn's ``score``);
        ``fit_percent = 100 (1 - sqrt(1 - r2))``. None when ``y`` is constant.
    rmse : float
        ``||y - y_hat|| / sqrt(n_rows)``.
    n_rows : int
        Regression rows compared (all records).
    n_records : int
    edges : {"zero", "valid", "periodic"}
        The edge convention of the rows.

    Notes
    -----
    With several records, the rows of all records are stacked (as in the regression)
    and ``mean(y)`` is the mean over all of them.
    """

    fit_percent: float | None
    r2: float | None
    rmse: float
    n_rows: int
    n_records: int
    edges: str

    def __str__(self) -> str:
        fit = "n/a" if self.fit_percent is None else f"{self.fit_percent:.2f} %"
        r2 = "n/a" if self.r2 is None else f"{self.r2:.4f}"
        return f"fit {fit}, R^2 {r2}, RMSE {self.rmse:.4g} on {self.n_rows} rows ({self.n_records} record(s))"

    def to_dict(self) -> dict[str, Any]:
        return {"fit_percent": self.fit_percent, "r2": self.r2, "rmse": self.rmse,
                "n_rows": self.n_rows, "n_records": self.n_records, "edges": self.edges}


def _score_rows(rows: _Rows, edges: str) -> Score:
    y = np.concatenate(rows.y)
    y_hat = np.concatenate(rows.y_hat)
    fit = fit_percent(y, y_hat)
    e, d = y - y_hat, y - y.mean()
    den = float(d @ d)
    sse = float(e @ e)
    r2 = None if den == 0.0 else 1.0 - sse / den
    return Score(fit_percent=fit, r2=r2, rmse=math.sqrt(sse / y.size), n_rows=int(y.size),
                 n_records=len(rows.y), edges=edges)


def score(model: Any, u: ArrayLike | Sequence[ArrayLike], y: ArrayLike | Sequence[ArrayLike], *,
          edges: str | None = None) -> Score:
    """Score the prediction ``F(q) u`` of `model` against `y` on (held-out) records.

    Parameters
    ----------
    model : FIRResult or fitted KernelFIR
        The estimated model.
    u, y : array_like or list of array_like
        One record, or a list of records of pairwise equal lengths (``docs/conventions.md``).
    edges : {"zero", "valid", "periodic"}, optional
        Which rows are compared; defaults to the edge convention of the fit
        (``"zero"`` and ``"periodic"``: all samples; ``"valid"``: ``t = n_c .. N-1-n_ac``).

    Returns
    -------
    Score

    Examples
    --------
    >>> import numpy as np, ffid
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal(400)
    >>> y = 0.5 * u + 0.1 * rng.standard_normal(400)
    >>> res = ffid.fit_fir(u[:200], y[:200], n_ac=1, n_c=1)
    >>> s = res.score(u[200:], y[200:])
    >>> bool(s.r2 > 0.9), s.n_rows
    (True, 200)
    """
    model = _as_model(model)
    e = _edges(model, edges)
    return _score_rows(_predict_rows(model, u, y, e), e)


# ------------------------------------------------------------------- comparison


@dataclass(frozen=True)
class ComparisonRow:
    """One model of a :class:`Comparison`: its name, its score and (ReLS) its log marginal
    likelihood on its own estimation data."""

    name: str
    score: Score
    log_marginal_likelihood: float | None
    description: str

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, **self.score.to_dict(),
                "log_marginal_likelihood": self.log_marginal_likelihood, "model": self.description}


@dataclass(frozen=True, eq=False)
class Comparison:
    """Several models scored on the same records, best (highest fit) first.

    Attributes
    ----------
    rows : tuple of ComparisonRow
        Best first; a model with no fit (constant ``y``) last.
    y : tuple of ndarray
        The measured output on the regression rows of each record.
    predictions : dict of str to tuple of ndarray
        Each model's prediction on the same rows, by name.
    times : tuple of ndarray of int
        The sample times of `y` in each record (the rows of the model with the most rows).
    prediction_times : dict of str to tuple of ndarray of int
        The sample times of each model's prediction (its edge convention's rows).

    Notes
    -----
    The log marginal likelihood is that of each model's own estimation data, so it
    compares models fitted on the same data only; the scores are on the records given
    to :func:`compare`.
    """

    rows: tuple[ComparisonRow, ...]
    y: tuple[NDArray[np.float64], ...] = field(repr=False)
    predictions: Mapping[str, tuple[NDArray[np.float64], ...]] = field(repr=False)
    times: tuple[NDArray[np.int64], ...] = field(repr=False)
    prediction_times: Mapping[str, tuple[NDArray[np.int64], ...]] = field(repr=False, default_factory=dict)

    @property
    def best(self) -> ComparisonRow:
        return self.rows[0]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(r.name for r in self.rows)

    def __getitem__(self, name: str) -> ComparisonRow:
        for r in self.rows:
            if r.name == name:
                return r
        raise KeyError(name)

    def plot(self, **kwargs: Any) -> Any:
        """Measured output and each model's prediction: :func:`ffid.plotting.plot_compare` (the figure)."""
        from ffid.plotting import plot_compare

        return plot_compare(self, **kwargs)

    def _table(self) -> tuple[list[str], list[list[str]]]:
        head = ["model", "fit %", "R^2", "RMSE", "rows", "log ML"]
        body = []
        for r in self.rows:
            s = r.score
            body.append([r.name, "n/a" if s.fit_percent is None else f"{s.fit_percent:.2f}",
                         "n/a" if s.r2 is None else f"{s.r2:.4f}", f"{s.rmse:.4g}", str(s.n_rows),
                         "n/a" if r.log_marginal_likelihood is None else f"{r.log_marginal_likelihood:.6g}"])
        return head, body

    def __str__(self) -> str:
        head, body = self._table()
        widths = [max(len(x) for x in col) for col in zip(head, *body)]
        lines = ["  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(row, widths)))
                 for row in [head, *body]]
        lines.insert(1, "  ".join("-" * w for w in widths))
        return "\n".join(lines)

    def to_markdown(self) -> str:
        """The table in Markdown (GitHub pipes)."""
        head, body = self._table()
        lines = ["| " + " | ".join(head) + " |", "|" + "|".join(["---"] + ["---:"] * (len(head) - 1)) + "|"]
        lines += ["| " + " | ".join(row) + " |" for row in body]
        return "\n".join(lines) + "\n"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the rows, best first."""
        return {"models": [r.to_dict() for r in self.rows]}


def _description(model: Any) -> str:
    kernel = getattr(model, "kernel", None)
    return "least squares" if kernel is None else f"ReLS, {kernel.name} kernel"


def _default_names(models: Sequence[Any]) -> list[str]:
    base = []
    for m in models:
        kernel = getattr(m, "kernel", None)
        base.append("LS" if kernel is None else str(kernel.name))
    names = []
    for i, b in enumerate(base):
        names.append(b if base.count(b) == 1 else f"{b} ({base[:i + 1].count(b)})")
    return names


def compare(models: Mapping[str, Any] | Sequence[Any], u: ArrayLike | Sequence[ArrayLike],
            y: ArrayLike | Sequence[ArrayLike], *, names: Sequence[str] | None = None,
            edges: str | None = None) -> Comparison:
    """Score several models on the same records; best (highest fit %) first.

    Parameters
    ----------
    models : dict of name to FIRResult, or list of FIRResult (or fitted KernelFIR)
    u, y : array_like or list of array_like
        The (validation) records, as for :func:`score`.
    names : sequence of str, optional
        Names of a list of models (default: ``"LS"`` or the kernel's name, numbered when
        repeated). Not allowed with a dict, whose keys are the names.
    edges : {"zero", "valid", "periodic"}, optional
        Rows compared, for every model; default: each model's own convention.

    Returns
    -------
    Comparison
        ``str()`` gives a text table, :meth:`Comparison.to_markdown` a Markdown one;
        :func:`ffid.plotting.plot_compare` draws measured against predicted.
    """
    if isinstance(models, Mapping):
        if names is not None:
            raise ValidationError("names must not be given with a dict of models (its keys are the names); "
                                  f"got names={list(names)!r}")
        labels, items = [str(k) for k in models], list(models.values())
    elif isinstance(models, Sequence) and not isinstance(models, str):
        items = list(models)
        if names is None:
            labels = _default_names(items)
        else:
            labels = [str(n) for n in names]
            if len(labels) != len(items):
                raise ValidationError(f"names must give one name per model ({len(items)}); got {len(labels)}")
    else:
        raise TypeError(f"models must be a dict of name to FIRResult or a list of FIRResult; "
                        f"got {type(models).__name__}")
    if not items:
        raise ValidationError("models must hold at least one model; got none")
    if len(set(labels)) != len(labels):
        raise ValidationError(f"names must be distinct; got {labels!r}")
    rows, predictions, prediction_times = [], {}, {}
    measured: tuple[NDArray[np.float64], ...] = ()
    times: tuple[NDArray[np.int64], ...] = ()
    items = [_as_model(m) for m in items]
    for label, model in zip(labels, items):
        e = _edges(model, edges)
        pred = _predict_rows(model, u, y, e)
        if not measured or len(pred.y[0]) > len(measured[0]):  # the widest rows for the figure
            measured, times = pred.y, pred.times
        predictions[label] = tuple(readonly(p) for p in pred.y_hat)
        prediction_times[label] = tuple(readonly(t) for t in pred.times)
        lml = getattr(model, "log_marginal_likelihood", None)
        rows.append(ComparisonRow(label, _score_rows(pred, e), None if lml is None else float(lml),
                                  _description(model)))
    rows.sort(key=lambda r: (r.score.fit_percent is None, -(r.score.fit_percent or 0.0)))
    return Comparison(tuple(rows), tuple(readonly(m) for m in measured), predictions,
                      tuple(readonly(t) for t in times), prediction_times)


# ----------------------------------------------------------- residual analysis


def _pooled(records: Sequence[NDArray[np.float64]]) -> list[NDArray[np.float64]]:
    centred = np.concatenate(records)
    mean = centred.mean()
    return [np.asarray(r, dtype=float) - mean for r in records]


def autocorrelation(x: ArrayLike | Sequence[ArrayLike], max_lag: int) -> NDArray[np.float64]:
    """Normalised sample autocorrelation ``r(k)``, ``k = 0..max_lag``, of one or several records.

    ``r(k) = sum_t x(t) x(t+k) / sum_t x(t)^2`` with ``x`` centred by its mean (over all
    records); sums run inside each record and are pooled over records (the biased
    estimator: divided by the number of samples, not ``N - k``). ``r(0) = 1``.
    """
    max_lag = as_nonneg_int(max_lag, "max_lag")
    xs = _pooled(as_records(x, "x"))
    den = sum(float(r @ r) for r in xs)
    if den == 0.0:
        raise ValidationError("x must not be constant (its autocorrelation is undefined)")
    out = np.zeros(max_lag + 1)
    for r in xs:
        n = r.size
        for k in range(min(max_lag, n - 1) + 1):
            out[k] += float(r[k:] @ r[: n - k])
    return out / den


def _cross(e: Sequence[NDArray[np.float64]], e_times: Sequence[NDArray[np.int64]],
           u: Sequence[NDArray[np.float64]], max_lag: int) -> NDArray[np.float64]:
    """Normalised cross-correlation of residuals on their row times with the full input records."""
    es, us = _pooled(e), _pooled(u)
    den = math.sqrt(sum(float(r @ r) for r in es) / sum(r.size for r in es)
                    * sum(float(r @ r) for r in us) / sum(r.size for r in us))
    if den == 0.0:
        raise ValidationError("the residuals and u must not be constant (their cross-correlation is undefined)")
    n_e = sum(r.size for r in es)
    lags = np.arange(-max_lag, max_lag + 1)
    out = np.zeros(lags.size)
    for ei, ti, ui in zip(es, e_times, us):
        for j, k in enumerate(lags):
            s = ti - k  # e(t) u(t - k): u k samples earlier (k > 0) or later (k < 0, preview)
            ok = (s >= 0) & (s < ui.size)
            out[j] += float(ei[ok] @ ui[s[ok]])
    return out / (n_e * den)


def cross_correlation(e: ArrayLike | Sequence[ArrayLike], u: ArrayLike | Sequence[ArrayLike],
                      max_lag: int) -> NDArray[np.float64]:
    """Normalised sample cross-correlation ``r_eu(k)``, ``k = -max_lag..max_lag``.

    ``r_eu(k) = (1/N) sum_t e(t) u(t - k) / sqrt(mean e^2 * mean u^2)``, both centred
    by their means; ``e`` and ``u`` on the same times (records of equal lengths), the
    sums over the ``t`` where ``u(t - k)`` is in the record. A positive ``k`` pairs ``e``
    with earlier input (the lag convention of ``theta_k``), a negative one with later input
    (preview).
    """
    max_lag = as_nonneg_int(max_lag, "max_lag")
    es, us = as_records(e, "e"), as_records(u, "u")
    if len(es) != len(us) or any(a.size != b.size for a, b in zip(es, us)):
        raise ValidationError(f"e and u must hold records of equal lengths; got lengths {[a.size for a in es]} "
                              f"and {[b.size for b in us]}")
    return _cross(es, [np.arange(r.size) for r in es], us, max_lag)


def ljung_box(r: ArrayLike, n: int) -> tuple[float, float, int]:
    """Ljung-Box statistic of the autocorrelations ``r(1..M)`` of ``n`` samples.

    ``Q = n (n + 2) sum_{k=1}^{M} r(k)^2 / (n - k)``, approximately chi-square with
    ``M`` degrees of freedom when the samples are white. `r` holds ``r(0..M)`` (as
    :func:`autocorrelation` returns). Returns ``(Q, p-value, M)``.
    """
    r = np.asarray(r, dtype=float)
    n = as_nonneg_int(n, "n")
    m = r.size - 1
    if m < 1 or n <= m:
        raise ValidationError(f"ljung_box needs 1 <= max_lag < n; got max_lag={m}, n={n}")
    k = np.arange(1, m + 1)
    q = float(n * (n + 2) * np.sum(r[1:] ** 2 / (n - k)))
    return q, float(stats.chi2.sf(q, m)), m


def independence_test(r_eu: ArrayLike, r_uu: ArrayLike, n: int) -> tuple[float, float, int]:
    """Chi-square test that residuals are independent of the input, from their cross-correlation.

    Parameters
    ----------
    r_eu : array_like, shape (2M+1,)
        Normalised cross-correlation at ``k = -M..M`` (:func:`cross_correlation`).
    r_uu : array_like, shape (>= 2M+1,)
        Normalised autocorrelation of the input at ``0..2M`` (:func:`autocorrelation`).
    n : int
        Number of residual samples.

    Returns
    -------
    (S, p-value, degrees of freedom)

    Notes
    -----
    If the residuals are white and independent of ``u``, ``sqrt(n) r_eu`` is
    asymptotically normal with covariance the Toeplitz matrix ``T`` of ``r_uu``
    (Bartlett's formula), so ``S = n r_eu^T T^{-1} r_eu`` is chi-square with ``2M+1``
    degrees of freedom (Ljung, *System Identification*, 2nd ed., sec. 16.6). For white
    ``u``, ``T = I`` and ``S = n sum r_eu(k)^2``.
    """
    r_eu = np.asarray(r_eu, dtype=float)
    r_uu = np.asarray(r_uu, dtype=float)
    dof = r_eu.size
    if r_uu.size < dof:
        raise ValidationError(f"r_uu must hold the lags 0..{dof - 1}; got {r_uu.size} values")
    t = linalg.toeplitz(r_uu[:dof])
    try:
        c, low = linalg.cho_factor(t)
        z = linalg.cho_solve((c, low), r_eu)
    except linalg.LinAlgError:
        z = np.linalg.lstsq(t, r_eu, rcond=None)[0]
    s = float(n * (r_eu @ z))
    return s, float(stats.chi2.sf(s, dof)), dof


@dataclass(frozen=True, eq=False)
class ResidualAnalysis:
    """Residuals ``e = y - F(q) u`` and their correlation tests (MATLAB's ``resid``).

    Attributes
    ----------
    residuals : tuple of ndarray
        ``e`` on the regression rows of each record.
    times : tuple of ndarray of int
        The sample times of those rows.
    lags : ndarray of int
        ``0..max_lag`` (autocorrelation).
    autocorrelation : ndarray
        Normalised autocorrelation of ``e`` at ``lags`` (``[0] = 1``).
    cross_lags : ndarray of int
        ``-max_lag..max_lag``.
    cross_correlation : ndarray
        Normalised cross-correlation ``r_eu(k)`` of ``e(t)`` with ``u(t - k)``.
    bound : float
        ``z / sqrt(N)``, ``z`` the ``1 - level/2`` normal quantile (2.576 at 1 %): the
        two-sided confidence bound of each autocorrelation under whiteness, and of each
        cross-correlation under independence when ``e`` is white.
    level : float
        Significance level of the tests and the bound.
    ljung_box, ljung_box_p : float
        Ljung-Box ``Q`` over lags ``1..max_lag`` and its chi-square p-value.
    independence, independence_p : float
        The cross-correlation statistic ``S`` (:func:`independence_test`) and its p-value.
    n_samples : int
        Residual samples (all records).
    """

    residuals: tuple[NDArray[np.float64], ...] = field(repr=False)
    times: tuple[NDArray[np.int64], ...] = field(repr=False)
    lags: NDArray[np.int64] = field(repr=False)
    autocorrelation: NDArray[np.float64] = field(repr=False)
    cross_lags: NDArray[np.int64] = field(repr=False)
    cross_correlation: NDArray[np.float64] = field(repr=False)
    bound: float
    level: float
    ljung_box: float
    ljung_box_p: float
    independence: float
    independence_p: float
    n_samples: int

    @property
    def max_lag(self) -> int:
        return int(self.lags[-1])

    @property
    def white(self) -> bool:
        """The Ljung-Box test does not reject whiteness at :attr:`level`."""
        return self.ljung_box_p >= self.level

    @property
    def independent(self) -> bool:
        """The cross-correlation test does not reject independence of ``e`` and ``u`` at :attr:`level`."""
        return self.independence_p >= self.level

    @property
    def outside_bound(self) -> tuple[int, int]:
        """How many autocorrelations (lags ``1..max_lag``) and cross-correlations lie outside the bound."""
        return (int(np.sum(np.abs(self.autocorrelation[1:]) > self.bound)),
                int(np.sum(np.abs(self.cross_correlation) > self.bound)))

    def plot(self, *, title: str | None = None) -> Any:
        """The two correlation panels: :func:`ffid.plotting.plot_residual_analysis` (the figure)."""
        from ffid.plotting import plot_residual_analysis

        return plot_residual_analysis(self, title=title)

    def summary(self) -> str:
        """Two lines: the whiteness and the independence verdicts with their statistics."""
        n_auto, n_cross = self.outside_bound
        pct = f"{100 * self.level:g} %"
        return (f"whiteness: Ljung-Box Q = {self.ljung_box:.4g} over lags 1..{self.max_lag}, p = "
                f"{self.ljung_box_p:.3g}: {'white' if self.white else 'NOT white'} at {pct} "
                f"({n_auto} of {self.max_lag} autocorrelations outside +-{self.bound:.3g})\n"
                f"independence of u: S = {self.independence:.4g} over lags -{self.max_lag}..{self.max_lag}, p = "
                f"{self.independence_p:.3g}: {'independent' if self.independent else 'NOT independent'} at {pct} "
                f"({n_cross} of {2 * self.max_lag + 1} cross-correlations outside +-{self.bound:.3g})")

    def to_dict(self) -> dict[str, Any]:
        return {
            "n_samples": self.n_samples, "max_lag": self.max_lag, "level": self.level, "bound": self.bound,
            "ljung_box": self.ljung_box, "ljung_box_p": self.ljung_box_p, "white": self.white,
            "independence": self.independence, "independence_p": self.independence_p,
            "independent": self.independent,
            "autocorrelation": self.autocorrelation.tolist(), "cross_correlation": self.cross_correlation.tolist(),
        }


def residual_analysis(model: Any, u: ArrayLike | Sequence[ArrayLike], y: ArrayLike | Sequence[ArrayLike], *,
                      max_lag: int = 25, level: float = 0.01, edges: str | None = None) -> ResidualAnalysis:
    """Residual analysis of `model` on records `u`, `y` (MATLAB's ``resid``).

    Parameters
    ----------
    model : FIRResult
    u, y : array_like or list of array_like
        Records (estimation or validation data). For an inverse model ``u`` is the
        measured closed-loop output and ``y`` the reference (``docs/conventions.md``);
        the cross-correlation is with that ``u``.
    max_lag : int
        Largest lag ``M`` of the correlations (default 25).
    level : float
        Significance level of the tests, in (0, 1) (default 0.01: the 99 % bound).
    edges : {"zero", "valid", "periodic"}, optional
        Rows of the residuals; default: the fit's convention.

    Returns
    -------
    ResidualAnalysis

    Notes
    -----
    Whiteness: Ljung-Box ``Q`` on the autocorrelation at lags ``1..M``, chi-square with
    ``M`` degrees of freedom. Independence: :func:`independence_test` on the
    cross-correlation at ``-M..M``, chi-square with ``2M + 1``. Both are asymptotic and
    ignore that ``e`` comes from a fit: least-squares residuals are orthogonal to
    ``u(t - k)`` for every lag ``k`` in the model's window (their cross-correlation there is
    about zero by construction), so inside the window the independence test is
    conservative; ReLS residuals keep a correlation where the prior shrinks the estimate.
    """
    max_lag = as_nonneg_int(max_lag, "max_lag")
    if max_lag < 1:
        raise ValidationError(f"max_lag must be an integer >= 1; got {max_lag!r}")
    level = as_positive_float(level, "level")
    if not level < 1.0:
        raise ValidationError(f"level must be in (0, 1); got {level!r}")
    model = _as_model(model)
    e_ = _edges(model, edges)
    rows = _predict_rows(model, u, y, e_)
    res = rows.residuals
    n = sum(r.size for r in res)
    if n <= 2 * max_lag:
        raise ValidationError(f"max_lag must be below half the number of residuals ({n}); got {max_lag}")
    if all(np.ptp(r) == 0.0 for r in res):
        raise ValidationError("the residuals y - F(q) u are constant on these records (an exact fit): "
                              "their correlations are undefined")
    if all(np.ptp(r) == 0.0 for r in rows.u):
        raise ValidationError("u must not be constant on these records: its correlations are undefined")
    r_ee = autocorrelation(list(res), max_lag)
    r_eu = _cross(res, rows.times, rows.u, max_lag)
    r_uu = autocorrelation(list(rows.u), 2 * max_lag)
    q, q_p, _ = ljung_box(r_ee, n)
    s, s_p, _ = independence_test(r_eu, r_uu, n)
    z = float(stats.norm.ppf(1.0 - level / 2.0))
    return ResidualAnalysis(
        residuals=tuple(readonly(r) for r in res), times=tuple(readonly(t) for t in rows.times),
        lags=readonly(np.arange(max_lag + 1)), autocorrelation=readonly(r_ee),
        cross_lags=readonly(np.arange(-max_lag, max_lag + 1)), cross_correlation=readonly(r_eu),
        bound=z / math.sqrt(n), level=level, ljung_box=q, ljung_box_p=q_p, independence=s,
        independence_p=s_p, n_samples=n)


# ---------------------------------------------------------------- window check


@dataclass(frozen=True)
class WindowCheck:
    """Energy of the estimate in the outer lags at each edge of the window.

    Attributes
    ----------
    anticausal_share, causal_share : float or None
        ``sum theta_k^2`` over the counted outer lags of that side, over ``sum theta_k^2``
        over the whole window; None for a side without lags (``n_ac = 0`` or ``n_c = 0``)
        or an all-zero estimate.
    anticausal_lags, causal_lags : int
        How many outer lags each side has (``ceil(fraction * n_ac)``, ``ceil(fraction * n_c)``).
    anticausal_significant, causal_significant : int
        How many of them count: all when there is no posterior band (least squares),
        else those with ``|theta_k| > n_std * std_k``.
    fraction, n_std, threshold : float
        The settings; a side has *decayed* when its share is at most `threshold`.
    used_band : bool
        Whether the posterior standard deviations were used.
    n_ac, n_c : int
        The window checked.
    """

    anticausal_share: float | None
    causal_share: float | None
    anticausal_lags: int
    causal_lags: int
    anticausal_significant: int
    causal_significant: int
    fraction: float
    n_std: float
    threshold: float
    used_band: bool
    n_ac: int
    n_c: int

    @property
    def anticausal_decayed(self) -> bool:
        return self.anticausal_share is None or self.anticausal_share <= self.threshold

    @property
    def causal_decayed(self) -> bool:
        return self.causal_share is None or self.causal_share <= self.threshold

    @property
    def ok(self) -> bool:
        """Both sides have decayed."""
        return self.anticausal_decayed and self.causal_decayed

    @property
    def suggested_n_ac(self) -> int:
        """``2 n_ac`` where the anti-causal side has not decayed, else ``n_ac`` (a heuristic)."""
        return self.n_ac if self.anticausal_decayed else 2 * self.n_ac

    @property
    def suggested_n_c(self) -> int:
        """``2 n_c`` where the causal side has not decayed, else ``n_c`` (a heuristic)."""
        return self.n_c if self.causal_decayed else 2 * self.n_c

    def __str__(self) -> str:
        def side(share: float | None, n: int, sig: int, name: str, decayed: bool) -> str:
            if share is None:
                return f"{name}: no lags" if n == 0 else f"{name}: n/a"
            return (f"{name} {100 * share:.2g} % of the energy in the outer {n} lag(s)"
                    + (f" ({sig} beyond {self.n_std:g} std)" if self.used_band else "")
                    + ("" if decayed else " (NOT decayed)"))

        text = "; ".join([side(self.anticausal_share, self.anticausal_lags, self.anticausal_significant,
                               "anti-causal", self.anticausal_decayed),
                          side(self.causal_share, self.causal_lags, self.causal_significant, "causal",
                               self.causal_decayed)])
        if self.ok:
            return f"window decayed: {text}"
        return (f"window not decayed: {text}; try n_ac={self.suggested_n_ac}, n_c={self.suggested_n_c} "
                f"(now {self.n_ac}, {self.n_c})")

    def to_dict(self) -> dict[str, Any]:
        return {
            "ok": self.ok, "anticausal_share": self.anticausal_share, "causal_share": self.causal_share,
            "anticausal_lags": self.anticausal_lags, "causal_lags": self.causal_lags,
            "anticausal_significant": self.anticausal_significant, "causal_significant": self.causal_significant,
            "fraction": self.fraction, "n_std": self.n_std, "threshold": self.threshold,
            "used_band": self.used_band, "suggested_n_ac": self.suggested_n_ac, "suggested_n_c": self.suggested_n_c,
        }

    def warn(self, *, stacklevel: int = 2) -> None:
        """Emit a :class:`WindowWarning` with :meth:`__str__` if the window has not decayed."""
        if not self.ok:
            warnings.warn(str(self), WindowWarning, stacklevel=stacklevel + 1)


def window_check(model: Any, *, fraction: float = 0.1, n_std: float = 2.0, threshold: float = 0.01,
                 std: ArrayLike | None = None) -> WindowCheck:
    """Has the estimate decayed at both edges of its lag window?

    Parameters
    ----------
    model : FIRResult or any object with ``lags``, ``coef`` (and ``std``)
    fraction : float
        Share of each side's lags that counts as its outer part, in (0, 1]
        (default 0.1: the outer 10 %, at least one lag).
    n_std : float
        With a posterior band, an outer lag counts only where
        ``|theta_k| > n_std * std_k`` (default 2); 0 counts every lag.
    threshold : float
        A side has decayed when its counted outer energy is at most this share of the
        total (default 0.01).
    std : array_like, optional
        Standard deviations to use instead of ``model.std`` (a model file without its
        covariance).

    Returns
    -------
    WindowCheck
        ``ok``, the shares, and ``suggested_n_ac`` / ``suggested_n_c`` (twice a side that
        has not decayed).
    """
    fraction = as_positive_float(fraction, "fraction")
    if fraction > 1.0:
        raise ValidationError(f"fraction must be in (0, 1]; got {fraction!r}")
    if not (isinstance(n_std, (int, float)) and math.isfinite(n_std) and n_std >= 0):
        raise ValidationError(f"n_std must be a finite number >= 0; got {n_std!r}")
    threshold = as_positive_float(threshold, "threshold")
    lags = np.asarray(model.lags)
    coef = np.asarray(model.coef, dtype=float)
    if std is None:
        std = getattr(model, "std", None)
    sd = None if std is None else np.asarray(std, dtype=float)
    if sd is not None and sd.shape != coef.shape:
        raise ValidationError(f"std must have the shape of coef {coef.shape}; got {sd.shape}")
    n_ac, n_c = int(-lags[0]), int(lags[-1])
    total = float(coef @ coef)
    counted = np.ones(coef.size, dtype=bool) if sd is None else np.abs(coef) > n_std * sd

    def side(n: int, outer: NDArray[np.bool_]) -> tuple[float | None, int, int]:
        if n == 0:
            return None, 0, 0
        sel = outer & counted
        share = None if total == 0.0 else float(coef[sel] @ coef[sel]) / total
        return share, int(outer.sum()), int(sel.sum())

    m_ac, m_c = math.ceil(fraction * n_ac), math.ceil(fraction * n_c)
    ac = side(n_ac, lags < -n_ac + m_ac)
    c = side(n_c, lags > n_c - m_c)
    return WindowCheck(anticausal_share=ac[0], causal_share=c[0], anticausal_lags=ac[1], causal_lags=c[1],
                       anticausal_significant=ac[2], causal_significant=c[2], fraction=fraction,
                       n_std=float(n_std), threshold=threshold, used_band=sd is not None, n_ac=n_ac, n_c=n_c)
