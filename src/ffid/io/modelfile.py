"""The model file: an estimated FIR model saved as versioned JSON.

:func:`save_model` writes a :class:`~ffid.estimation.FIRResult` (with the
sampling time and the command that produced it) and :func:`load_model` reads
it back into a :class:`SavedModel`. Coefficients, standard deviations,
covariance and hyperparameters round-trip exactly: JSON numbers are written
with Python's ``repr`` of a float, the shortest text that reads back to the
same double.

The format is documented in ``docs/model-file.md``. Its ``version`` field is
:data:`MODEL_FILE_VERSION`; a reader refuses other versions.
"""

from __future__ import annotations

import json
import math
import numbers
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np
from numpy.typing import NDArray

from ffid._version import __version__
from ffid.estimation.results import BAND_METHODS, FIRResult
from ffid.io.atomic import atomic_write_text
from ffid.kernels.base import Kernel
from ffid.kernels.serialize import KernelDictError
from ffid.kernels.serialize import kernel_from_dict as _read_kernel
from ffid.kernels.serialize import kernel_to_dict
from ffid.regression.window import EDGES
from ffid.util.validation import ValidationError, readonly

__all__ = [
    "MODEL_FILE_FORMAT",
    "MODEL_FILE_VERSION",
    "ModelFileError",
    "SavedModel",
    "save_model",
    "load_model",
    "model_to_dict",
    "model_from_dict",
    "kernel_to_dict",
    "kernel_from_dict",
]

#: Value of the ``format`` field of every model file.
MODEL_FILE_FORMAT = "ffid-model"
#: The model-file version this ffid writes and reads.
MODEL_FILE_VERSION = 1

#: Values of the field ``noise_variance_method``.
NOISE_VARIANCE_METHODS = ("given", "ls-residuals", "tuned", "periods")

#: Fields every model file has, in the order they are written.
_FIELDS = (
    "format", "version", "ffid_version", "command", "dt",
    "n_ac", "n_c", "lags", "coef", "std", "cov",
    "noise_variance", "noise_variance_method", "kernel", "log_marginal_likelihood",
    "n_samples", "n_records", "edges",
)


class ModelFileError(ValidationError):
    """A model file is unreadable, of another version, or has missing or malformed fields."""


@dataclass(frozen=True)
class SavedModel:
    """A model read from a model file.

    Attributes
    ----------
    result : FIRResult
        The estimate. ``result.cov`` is None unless the file holds the
        covariance (``include_cov=True`` when saved).
    std : ndarray or None
        Standard deviations of the coefficients as saved (:attr:`FIRResult.std`);
        present whether or not the covariance is.
    dt : float or None
        Sampling time in s.
    command : str or None
        The command line that produced the model.
    ffid_version : str
        The ffid version that wrote the file.
    version : int
        The model-file version.
    tuning : dict or None
        How the hyperparameters were tuned, as saved (method, criterion
        value, number of starts, hyperparameters on a bound).
    selection : dict or None
        For a model fitted with ``kernel="auto"``: the selection table as saved
        (:meth:`ffid.estimation.selection.KernelSelection.to_dict`); informational.
    band_method : str or None
        What `std` (and the covariance) hold (:attr:`FIRResult.band_method`); None in
        files written before ffid recorded it.
    """

    result: FIRResult
    std: NDArray[np.float64] | None
    dt: float | None
    command: str | None
    ffid_version: str
    version: int = MODEL_FILE_VERSION
    tuning: dict[str, Any] | None = None
    selection: dict[str, Any] | None = None
    band_method: str | None = None

    @property
    def has_cov(self) -> bool:
        return self.result.cov is not None

    def save(self, path: str | os.PathLike[str], *, inputs: Iterable[str | os.PathLike[str]] = ()) -> Path:
        """Write this model again (same fields; the covariance if it was read), atomically."""
        doc = model_to_dict(self.result, dt=self.dt, command=self.command, include_cov=self.has_cov)
        if self.std is not None:
            doc["std"] = [float(s) for s in self.std]
        doc["ffid_version"] = self.ffid_version
        if self.tuning is not None:
            doc["tuning"] = self.tuning
        if self.selection is not None:
            doc["selection"] = self.selection
        doc.pop("band_method", None)  # last, and only where the file had it
        if self.band_method is not None:
            doc["band_method"] = self.band_method
        return atomic_write_text(path, _dumps(doc), inputs=inputs)


# ------------------------------------------------------------------ kernels


def kernel_from_dict(data: Any, *, where: str = "kernel") -> Kernel:
    """:func:`ffid.kernels.kernel_from_dict`, raising :class:`ModelFileError`."""
    try:
        return _read_kernel(data, where=where)
    except KernelDictError as exc:
        raise ModelFileError(str(exc)) from None
    except RecursionError:
        raise ModelFileError(f"{where}: kernel objects must not be nested this deeply; got more levels "
                             "than Python's recursion limit") from None


# -------------------------------------------------------------------- files


def _short(value: Any) -> str:
    text = json.dumps(value) if not isinstance(value, str) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _is_real(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def model_to_dict(
    result: FIRResult,
    *,
    dt: float | None = None,
    command: str | None = None,
    include_cov: bool = False,
) -> dict[str, Any]:
    """The model-file document of `result` (see ``docs/model-file.md``); with the optional
    ``selection`` key only for a model fitted with ``kernel="auto"``."""
    if not isinstance(result, FIRResult):
        raise TypeError(f"result must be a FIRResult; got {type(result).__name__}")
    if dt is not None:
        if isinstance(dt, bool) or not isinstance(dt, numbers.Real) or not (math.isfinite(dt) and dt > 0):
            raise ValidationError(f"dt must be a positive finite number or None; got {dt!r}")
        dt = float(dt)
    if command is not None and not isinstance(command, str):
        raise TypeError(f"command must be a str or None; got {type(command).__name__}")
    std = result.std
    cov = result.cov if include_cov else None
    for key, value in (("coef", result.coef), ("std", std), ("cov", cov), ("noise_variance", result.noise_variance),
                       ("log_marginal_likelihood", result.log_marginal_likelihood)):
        if value is not None and not np.all(np.isfinite(np.asarray(value, dtype=float))):
            flat = np.asarray(value, dtype=float).ravel()
            bad = flat[np.flatnonzero(~np.isfinite(flat))[0]]
            raise ValidationError(
                f"result.{key} must be finite to be saved (a model file holds no NaN or infinity); got {bad}"
            )
    doc = {
        "format": MODEL_FILE_FORMAT,
        "version": MODEL_FILE_VERSION,
        "ffid_version": __version__,
        "command": command,
        "dt": dt,
        "n_ac": result.n_ac,
        "n_c": result.n_c,
        "lags": [int(k) for k in result.lags],
        "coef": [float(c) for c in result.coef],
        "std": None if std is None else [float(s) for s in std],
        "cov": None if cov is None else [[float(c) for c in row] for row in cov],
        "noise_variance": float(result.noise_variance),
        "noise_variance_method": result.noise_variance_method,
        "kernel": None if result.kernel is None else kernel_to_dict(result.kernel),
        "log_marginal_likelihood": (
            None if result.log_marginal_likelihood is None else float(result.log_marginal_likelihood)
        ),
        "n_samples": int(result.n_samples),
        "n_records": int(result.n_records),
        "edges": result.edges,
        "tuning": _tuning_summary(result),
    }
    if result.selection is not None:
        doc["selection"] = result.selection.to_dict()
    if std is not None:
        doc["band_method"] = result.band_method
    return doc


def _tuning_summary(result: FIRResult) -> dict[str, Any] | None:
    """How the hyperparameters were tuned (informational; not read back into a TuningResult).

    :meth:`TuningResult.to_dict` (brief), with the criterion under the key ``"method"`` of
    format 1, and the pole search (brief) when there was one.
    """
    if result.tuning is None:
        return None
    brief = result.tuning.to_dict(brief=True)
    out = {"method": brief.pop("criterion"), **brief}
    out["pole_search"] = None if result.pole_search is None else result.pole_search.to_dict(brief=True)
    return out


def _dumps(doc: dict[str, Any]) -> str:
    """JSON with one field per line and each numeric vector (covariance row) on one line."""
    lines = []
    for key, value in doc.items():
        if key == "cov" and value is not None:
            rows = ",\n".join("    " + json.dumps(row, allow_nan=False) for row in value)
            text = "[\n" + rows + "\n  ]"
        else:
            text = json.dumps(value, allow_nan=False)
        lines.append(f"  {json.dumps(key)}: {text}")
    return "{\n" + ",\n".join(lines) + "\n}\n"


def save_model(
    result: FIRResult,
    path: str | os.PathLike[str],
    *,
    dt: float | None = None,
    command: str | None = None,
    include_cov: bool = False,
    inputs: Iterable[str | os.PathLike[str]] = (),
) -> Path:
    """Write `result` to a model file (JSON), atomically.

    Parameters
    ----------
    result : FIRResult
    path : path-like
    dt : float, optional
        Sampling time in s, stored for readers that need physical units.
    command : str, optional
        The command line that produced the model.
    include_cov : bool
        Also store the full posterior covariance (``n_theta**2`` numbers).
    inputs : iterable of path-like
        Files that must not be overwritten (the data the model came from).

    Returns
    -------
    Path
    """
    doc = model_to_dict(result, dt=dt, command=command, include_cov=include_cov)
    return atomic_write_text(path, _dumps(doc), inputs=inputs)


def _field(doc: dict[str, Any], key: str, where: str) -> Any:
    if key not in doc:
        raise ModelFileError(f"{where}: field {key!r} is missing")
    return doc[key]


def _int(doc: dict[str, Any], key: str, where: str, *, minimum: int = 0) -> int:
    value = _field(doc, key, where)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ModelFileError(f"{where}: field {key!r} must be an integer >= {minimum}; got {_short(value)}")
    return value


def _vector(doc: dict[str, Any], key: str, where: str, n: int, *, optional: bool = False) -> NDArray[np.float64] | None:
    value = _field(doc, key, where)
    if value is None and optional:
        return None
    if not isinstance(value, list) or len(value) != n or not all(_is_real(x) for x in value):
        raise ModelFileError(f"{where}: field {key!r} must be a list of {n} finite numbers; got {_short(value)}")
    return np.asarray(value, dtype=np.float64)


def _checked(doc: dict[str, Any], key: str, where: str, ok: Callable[[Any], bool], expected: str) -> Any:
    """Field `key`, refused unless ``ok(value)``; `expected` says what it must be."""
    value = _field(doc, key, where)
    if not ok(value):
        raise ModelFileError(f"{where}: field {key!r} must be {expected}; got {_short(value)}")
    return value


def _is_str(x: Any) -> bool:
    return isinstance(x, str)


def model_from_dict(doc: Any, *, source: str = "model") -> SavedModel:
    """Validate a model-file document and rebuild the model; raises :class:`ModelFileError`.

    `source` names the document in messages (the file name).
    """
    where = source
    doc = _header(doc, where)
    n_ac, n_c, coef, std, cov = _coefficients(doc, where)
    nv, method, kernel, logml = _estimator(doc, where, coef.size, std, cov)
    edges = _checked(doc, "edges", where, lambda v: v in EDGES, f"one of {', '.join(map(repr, EDGES))}")
    dt, command, ffid_version, tuning = _provenance(doc, where)
    selection = doc.get("selection")
    if selection is not None and not isinstance(selection, dict):
        raise ModelFileError(f"{where}: field 'selection' must be null or an object; got {_short(selection)}")
    band = doc.get("band_method")
    if band is not None and (std is None or band not in BAND_METHODS):
        raise ModelFileError(f"{where}: field 'band_method' must be null or, beside 'std', one of "
                             f"{', '.join(map(repr, BAND_METHODS))}; got {_short(band)}")
    if kernel is None and band not in (None, "least-squares"):
        raise ModelFileError(f"{where}: field 'band_method' of a least-squares model (kernel null) must be "
                             f"'least-squares'; got {_short(band)}")
    n_records = _int(doc, "n_records", where, minimum=1)
    n_samples = _int(doc, "n_samples", where, minimum=n_records)  # every record gives at least one row
    result = FIRResult(
        lags=readonly(np.arange(-n_ac, n_c + 1, dtype=np.int64)),  # type: ignore[arg-type]
        coef=readonly(coef),  # type: ignore[arg-type]
        cov_source=readonly(cov),
        noise_variance=float(nv),
        noise_variance_method=method,
        kernel=kernel,
        log_marginal_likelihood=None if logml is None else float(logml),
        n_samples=n_samples,
        n_records=n_records,
        edges=edges,
        band_method=band if cov is not None else None,
    )
    return SavedModel(
        result=result,
        std=readonly(std),
        band_method=band,
        dt=None if dt is None else float(dt),
        command=command,
        ffid_version=ffid_version,
        version=MODEL_FILE_VERSION,
        tuning=tuning,
        selection=selection,
    )


def _header(doc: Any, where: str) -> dict[str, Any]:
    """The document, refused unless it is a model file of this version with every field."""
    if not isinstance(doc, dict):
        raise ModelFileError(f"{where}: must be a JSON object; got {type(doc).__name__}")
    fmt = doc.get("format")
    if not isinstance(fmt, str) or fmt != MODEL_FILE_FORMAT:
        raise ModelFileError(f"{where}: is not an ffid model file (field 'format' must be {MODEL_FILE_FORMAT!r}; got {_short(fmt)})")
    version = _field(doc, "version", where)
    if isinstance(version, bool) or not isinstance(version, int):
        raise ModelFileError(f"{where}: field 'version' must be an integer; got {_short(version)}")
    if version != MODEL_FILE_VERSION:
        raise ModelFileError(
            f"{where}: has model-file version {_short(version)}; this ffid ({__version__}) reads version {MODEL_FILE_VERSION}"
        )
    for key in _FIELDS:
        _field(doc, key, where)
    return doc


def _coefficients(doc: dict[str, Any], where: str) -> tuple[
        int, int, NDArray[np.float64], NDArray[np.float64] | None, NDArray[np.float64] | None]:
    """``n_ac``, ``n_c``, the coefficients, their standard deviations and covariance (each may be null)."""
    n_ac = _int(doc, "n_ac", where)
    n_c = _int(doc, "n_c", where)
    n = n_ac + n_c + 1
    lags = _field(doc, "lags", where)
    if (not isinstance(lags, list) or any(isinstance(k, bool) or not isinstance(k, int) for k in lags)
            or lags != list(range(-n_ac, n_c + 1))):
        raise ModelFileError(f"{where}: field 'lags' must be the integers {-n_ac}..{n_c} in increasing order; got {_short(lags)}")
    coef = _vector(doc, "coef", where, n)
    std = _vector(doc, "std", where, n, optional=True)
    cov_raw = _field(doc, "cov", where)
    cov = None
    if cov_raw is not None:
        ok = isinstance(cov_raw, list) and len(cov_raw) == n and all(
            isinstance(row, list) and len(row) == n and all(_is_real(x) for x in row) for row in cov_raw
        )
        if not ok:
            raise ModelFileError(f"{where}: field 'cov' must be null or a {n}x{n} list of lists of finite numbers")
        cov = np.asarray(cov_raw, dtype=np.float64)
        _check_cov(cov, where)
    if std is not None:
        if np.any(std < 0):
            i = int(np.flatnonzero(std < 0)[0])
            raise ModelFileError(f"{where}: field 'std' must hold non-negative numbers; got {float(std[i])!r} at lag {i - n_ac}")
        if cov is not None:
            _check_std_of_cov(std, cov, where, n_ac)
    return n_ac, n_c, coef, std, cov  # type: ignore[return-value]


#: Relative asymmetry of a covariance accepted from a file (round-off of its computation).
COV_SYMMETRY_RTOL = 1e-12
#: Smallest eigenvalue of a covariance accepted, relative to the largest (round-off).
COV_PSD_RTOL = 1e-10
#: Relative difference accepted between 'std' and sqrt(diag(cov)).
STD_RTOL = 1e-8


def _check_cov(cov: NDArray[np.float64], where: str) -> None:
    """A covariance: symmetric and positive semi-definite, both to round-off."""
    size = float(np.max(np.abs(cov))) if cov.size else 0.0
    asym = float(np.max(np.abs(cov - cov.T))) if cov.size else 0.0
    if asym > COV_SYMMETRY_RTOL * size:
        i, j = np.unravel_index(int(np.argmax(np.abs(cov - cov.T))), cov.shape)
        raise ModelFileError(
            f"{where}: field 'cov' must be symmetric (to a relative {COV_SYMMETRY_RTOL:g}); got cov[{i}][{j}] = "
            f"{float(cov[i, j])!r} but cov[{j}][{i}] = {float(cov[j, i])!r}"
        )
    diag = np.diag(cov)
    # a variance of a singular posterior may come out slightly negative (ffid writes std = 0 for it)
    low = -COV_PSD_RTOL * max(float(np.max(diag)), 0.0) if diag.size else 0.0
    if not np.all(diag >= low):
        i = int(np.flatnonzero(diag < low)[0])
        raise ModelFileError(f"{where}: field 'cov' must be positive semi-definite; got a negative variance "
                             f"cov[{i}][{i}] = {float(cov[i, i])!r}")
    eig = np.linalg.eigvalsh(0.5 * (cov + cov.T))
    if eig.size and eig[0] < -COV_PSD_RTOL * max(float(eig[-1]), 0.0):
        raise ModelFileError(
            f"{where}: field 'cov' must be positive semi-definite (smallest eigenvalue >= -{COV_PSD_RTOL:g} "
            f"times the largest); got eigenvalues from {eig[0]:.6g} to {eig[-1]:.6g}"
        )


def _check_std_of_cov(std: NDArray[np.float64], cov: NDArray[np.float64], where: str, n_ac: int) -> None:
    """'std' equal to sqrt(diag(cov)) to round-off when both are given."""
    expected = np.sqrt(np.clip(np.diag(cov), 0.0, None))  # as FIRResult.std
    tol = STD_RTOL * max(float(np.max(expected)), float(np.max(std)))
    off = np.abs(std - expected)
    if np.any(off > tol + STD_RTOL * expected):
        i = int(np.argmax(off))
        raise ModelFileError(
            f"{where}: field 'std' must equal the square roots of the diagonal of 'cov' (to a relative {STD_RTOL:g}); "
            f"got std {float(std[i])!r} and sqrt(cov[{i}][{i}]) = {float(expected[i])!r} at lag {i - n_ac}"
        )


def _estimator(doc: dict[str, Any], where: str, n: int, std: NDArray[np.float64] | None,
               cov: NDArray[np.float64] | None) -> tuple[float, str, Kernel | None, float | None]:
    """Noise variance and its method, kernel and log marginal likelihood, consistent with `std` and `cov`."""
    nv = _checked(doc, "noise_variance", where, lambda v: _is_real(v) and v > 0, "a positive finite number")
    method = _checked(doc, "noise_variance_method", where, lambda v: v in NOISE_VARIANCE_METHODS,
                      f"one of {', '.join(map(repr, NOISE_VARIANCE_METHODS))}")
    kernel_raw = _field(doc, "kernel", where)
    kernel = None if kernel_raw is None else kernel_from_dict(kernel_raw, where=f"{where}: field 'kernel'")
    logml = _checked(doc, "log_marginal_likelihood", where, lambda v: v is None or _is_real(v),
                     "null or a finite number")
    if kernel is None and logml is not None:
        raise ModelFileError(f"{where}: field 'log_marginal_likelihood' must be null for a least-squares model "
                             f"(kernel null); got {_short(logml)}")
    if kernel is None and method == "tuned":
        raise ModelFileError(f"{where}: field 'noise_variance_method' cannot be 'tuned' for a least-squares model "
                             "(kernel null); got 'tuned'")
    if kernel is not None and std is None:
        raise ModelFileError(f"{where}: field 'std' must be a list of {n} numbers for a model with a kernel; got null")
    return nv, method, kernel, logml


def _provenance(doc: dict[str, Any], where: str) -> tuple[float | None, str | None, str, dict[str, Any] | None]:
    """Sampling time, command line, writing ffid version and the tuning summary (optional field)."""
    dt = _checked(doc, "dt", where, lambda v: v is None or (_is_real(v) and v > 0), "null or a positive number")
    command = _checked(doc, "command", where, lambda v: v is None or _is_str(v), "null or a string")
    ffid_version = _checked(doc, "ffid_version", where, _is_str, "a string")
    tuning = doc.get("tuning")
    if tuning is not None and not isinstance(tuning, dict):
        raise ModelFileError(f"{where}: field 'tuning' must be null or an object; got {_short(tuning)}")
    return dt, command, ffid_version, tuning


def load_model(path: str | os.PathLike[str]) -> SavedModel:
    """Read a model file written by :func:`save_model`.

    Raises
    ------
    ModelFileError
        If the file is missing or unreadable, is not JSON, is of another
        version, or has a missing or malformed field (the message names it).
    """
    path = Path(path)
    where = f"model file {str(path)!r}"
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ModelFileError(f"{where}: no such file") from None
    except UnicodeDecodeError:
        raise ModelFileError(f"{where}: is not a UTF-8 JSON file") from None
    except OSError as exc:
        raise ModelFileError(f"{where}: cannot read: {exc.strerror or type(exc).__name__}") from None
    try:
        doc = json.loads(text, object_pairs_hook=_unique_keys)
    except json.JSONDecodeError as exc:
        raise ModelFileError(f"{where}: is not valid JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})") from None
    except _DuplicateKey as exc:
        raise ModelFileError(f"{where}: field {exc.args[0]!r} must appear once in its object; got it twice") from None
    except RecursionError:
        raise ModelFileError(f"{where}: JSON arrays and objects must not be nested this deeply; got more "
                             "levels than Python's recursion limit") from None
    return model_from_dict(doc, source=where)


class _DuplicateKey(Exception):
    """A JSON object of the file has the same key twice (json keeps the last one silently)."""


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise _DuplicateKey(key)
        out[key] = value
    return out
