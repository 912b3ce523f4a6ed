"""The model file: an estimated FIR model saved as versioned JSON.

:func:`save_model` writes a :class:`~ffid.estimation.FIRResult` (with the
sampling time and the command that produced it) and :func:`load_model` reads
it back into a :class:`SavedModel`; a :class:`~ffid.estimation.mimo.MIMOResult`
(several inputs or outputs) is written as version 2 and read back into a
:class:`SavedMIMOModel`. Coefficients, standard deviations,
covariance and hyperparameters round-trip exactly: JSON numbers are written
with Python's ``repr`` of a float, the shortest text that reads back to the
same double.

The format is documented in ``docs/model-file.md``. Its ``version`` field is
:data:`MODEL_FILE_VERSION` (or :data:`MIMO_MODEL_FILE_VERSION` for several axes); a
reader refuses other versions.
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
from ffid.estimation.mimo import MIMOResult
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
    "MIMO_MODEL_FILE_VERSION",
    "ModelFileError",
    "SavedModel",
    "SavedMIMOModel",
    "save_model",
    "load_model",
    "model_to_dict",
    "model_from_dict",
    "mimo_model_to_dict",
    "mimo_model_from_dict",
    "kernel_to_dict",
    "kernel_from_dict",
]

#: Value of the ``format`` field of every model file.
MODEL_FILE_FORMAT = "ffid-model"
#: The model-file version this ffid writes and reads for one input and one output.
MODEL_FILE_VERSION = 1
#: The model-file version for several inputs or outputs (a :class:`~ffid.estimation.mimo.MIMOResult`).
MIMO_MODEL_FILE_VERSION = 2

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
    ``selection`` key only for a model fitted with ``kernel="auto"``. A
    :class:`~ffid.estimation.mimo.MIMOResult` gives a version-2 document
    (:func:`mimo_model_to_dict`)."""
    if isinstance(result, MIMOResult):
        return mimo_model_to_dict(result, dt=dt, command=command, include_cov=include_cov)
    if not isinstance(result, FIRResult):
        raise TypeError(f"result must be a FIRResult or a MIMOResult; got {type(result).__name__}")
    dt, command = _checked_provenance(dt, command)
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


def _checked_provenance(dt: Any, command: Any) -> tuple[float | None, str | None]:
    """`dt` (a positive finite number or None) as a float, `command` (a str or None)."""
    if dt is not None:
        if isinstance(dt, bool) or not isinstance(dt, numbers.Real) or not (math.isfinite(dt) and dt > 0):
            raise ValidationError(f"dt must be a positive finite number or None; got {dt!r}")
        dt = float(dt)
    if command is not None and not isinstance(command, str):
        raise TypeError(f"command must be a str or None; got {type(command).__name__}")
    return dt, command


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
    result: FIRResult | MIMOResult,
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
    result : FIRResult or MIMOResult
        A single-input single-output model gives a version-1 file, a
        :class:`~ffid.estimation.mimo.MIMOResult` a version-2 file (``docs/model-file.md``).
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
    text = _dumps_nested(doc) if isinstance(result, MIMOResult) else _dumps(doc)
    return atomic_write_text(path, text, inputs=inputs)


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


def model_from_dict(doc: Any, *, source: str = "model") -> "SavedModel | SavedMIMOModel":
    """Validate a model-file document and rebuild the model; raises :class:`ModelFileError`.

    `source` names the document in messages (the file name). A version-2 document (several
    inputs or outputs) gives a :class:`SavedMIMOModel`.
    """
    where = source
    if _version(doc, where) == MIMO_MODEL_FILE_VERSION:
        return mimo_model_from_dict(doc, source=source)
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


def _version(doc: Any, where: str) -> int:
    """The version of a model-file document, refused unless it is one this ffid reads.

    A version-2 document must say it has several inputs or outputs (field ``n_outputs``).
    """
    if not isinstance(doc, dict):
        raise ModelFileError(f"{where}: must be a JSON object; got {type(doc).__name__}")
    fmt = doc.get("format")
    if not isinstance(fmt, str) or fmt != MODEL_FILE_FORMAT:
        raise ModelFileError(f"{where}: is not an ffid model file (field 'format' must be {MODEL_FILE_FORMAT!r}; got {_short(fmt)})")
    version = _field(doc, "version", where)
    if isinstance(version, bool) or not isinstance(version, int):
        raise ModelFileError(f"{where}: field 'version' must be an integer; got {_short(version)}")
    known = (f"this ffid ({__version__}) reads version {MODEL_FILE_VERSION} (one input and one output) and "
             f"version {MIMO_MODEL_FILE_VERSION} (several inputs or outputs)")
    if version not in (MODEL_FILE_VERSION, MIMO_MODEL_FILE_VERSION):
        raise ModelFileError(f"{where}: has model-file version {_short(version)}; {known}")
    if version == MIMO_MODEL_FILE_VERSION and ("n_outputs" not in doc or "n_inputs" not in doc):
        missing = "n_outputs" if "n_outputs" not in doc else "n_inputs"
        raise ModelFileError(f"{where}: has model-file version {version}; {known}, and this file has no "
                             f"field {missing!r} of version {MIMO_MODEL_FILE_VERSION}")
    return version


def _header(doc: Any, where: str) -> dict[str, Any]:
    """The document, refused unless it is a model file of version 1 with every field."""
    _version(doc, where)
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


def load_model(path: str | os.PathLike[str]) -> "SavedModel | SavedMIMOModel":
    """Read a model file written by :func:`save_model`: a :class:`SavedModel` (version 1) or,
    for several inputs or outputs, a :class:`SavedMIMOModel` (version 2).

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


# ------------------------------------------------------------ several axes (version 2)

#: Values of the field ``noise_covariance_method`` (:attr:`MIMOResult.noise_covariance_method`).
NOISE_COVARIANCE_METHODS = ("diagonal", "full-ls-residuals", "full-given")

#: Fields every version-2 file has, in the order they are written.
_MIMO_FIELDS = (
    "format", "version", "ffid_version", "command", "dt", "n_inputs", "n_outputs",
    "n_ac", "n_c", "lags", "coef", "std", "noise_covariance", "noise_covariance_method", "rotation",
    "rows", "log_marginal_likelihood", "pole_search", "n_samples", "n_records", "edges",
)
#: Fields of each entry of ``rows`` (one single-output estimate, as version 1 stores one model).
_ROW_FIELDS = ("kernel", "noise_variance", "noise_variance_method", "log_marginal_likelihood", "band_method",
               "tuning", "cov")
#: Largest departure of ``rotation`` from orthogonality accepted (``max |V^T V - I|``).
ROTATION_ATOL = 1e-10


@dataclass(frozen=True)
class SavedMIMOModel:
    """A model of several inputs and outputs read from a version-2 model file.

    Attributes
    ----------
    result : MIMOResult
        The estimate: ``coef``, ``lags``, ``predict``, ``frequency_response``, ``entry``,
        ``noise_covariance``, ``rotation`` and each row's ``kernel``, ``noise_variance``,
        ``log_marginal_likelihood`` as fitted. ``result.cov`` (and so ``result.std``) is None
        unless the file holds the rows' covariances (``include_cov=True``); the rows'
        ``tuning`` and the ``pole_search`` are not rebuilt (see :attr:`tuning`,
        :attr:`pole_search`), and the rows' own ``coef`` are recomputed as ``V^T coef``
        (equal to the fitted ones to round-off).
    std : ndarray, shape (p, m, n_theta), or None
        Standard deviations of the coefficients as saved (:attr:`MIMOResult.std`).
    dt : float or None
    command : str or None
    ffid_version : str
    version : int
        :data:`MIMO_MODEL_FILE_VERSION`.
    tuning : tuple of (dict or None)
        Each row's tuning summary as saved (informational).
    pole_search : dict or None
        With ``kernel="obf-auto"``: the poles shared by every entry and the search, as saved.
    """

    result: MIMOResult
    std: NDArray[np.float64] | None
    dt: float | None
    command: str | None
    ffid_version: str
    version: int = MIMO_MODEL_FILE_VERSION
    tuning: tuple[dict[str, Any] | None, ...] = ()
    pole_search: dict[str, Any] | None = None

    @property
    def has_cov(self) -> bool:
        return self.result.rows[0].cov_conditional is not None

    def save(self, path: str | os.PathLike[str], *, inputs: Iterable[str | os.PathLike[str]] = ()) -> Path:
        """Write this model again (same fields; the covariances if they were read), atomically."""
        doc = mimo_model_to_dict(self.result, dt=self.dt, command=self.command, include_cov=self.has_cov)
        doc["ffid_version"] = self.ffid_version
        doc["std"] = None if self.std is None else self.std.tolist()
        for row, tuning in zip(doc["rows"], self.tuning):
            row["tuning"] = tuning
        doc["pole_search"] = self.pole_search
        return atomic_write_text(path, _dumps_nested(doc), inputs=inputs)


def _finite(name: str, value: Any) -> None:
    if value is not None and not np.all(np.isfinite(np.asarray(value, dtype=float))):
        flat = np.asarray(value, dtype=float).ravel()
        bad = flat[np.flatnonzero(~np.isfinite(flat))[0]]
        raise ValidationError(f"result.{name} must be finite to be saved (a model file holds no NaN or infinity); "
                              f"got {bad}")


def _row_tuning(row: FIRResult) -> dict[str, Any] | None:
    """A row's tuning summary (as version 1's ``tuning`` field, without a pole search of its own)."""
    summary = _tuning_summary(row)
    if summary is not None and summary.get("pole_search") is None:
        summary.pop("pole_search", None)
    return summary


def mimo_model_to_dict(
    result: MIMOResult,
    *,
    dt: float | None = None,
    command: str | None = None,
    include_cov: bool = False,
) -> dict[str, Any]:
    """The version-2 model-file document of a model of several inputs and outputs
    (``docs/model-file.md``, Several axes).

    `include_cov` also stores each row's covariance (``m n_theta`` square), from which a
    reader rebuilds :attr:`MIMOResult.cov`.
    """
    if not isinstance(result, MIMOResult):
        raise TypeError(f"result must be a MIMOResult; got {type(result).__name__}")
    dt, command = _checked_provenance(dt, command)
    std = result.std
    for key, value in (("coef", result.coef), ("std", std), ("noise_covariance", result.noise_covariance),
                       ("rotation", result.rotation), ("log_marginal_likelihood", result.log_marginal_likelihood)):
        _finite(key, value)
    rows = []
    for k, row in enumerate(result.rows):
        cov = row.cov if include_cov else None
        _finite(f"rows[{k}].cov", cov)
        rows.append({
            "kernel": None if row.kernel is None else kernel_to_dict(row.kernel),
            "noise_variance": float(row.noise_variance),
            "noise_variance_method": row.noise_variance_method,
            "log_marginal_likelihood": (None if row.log_marginal_likelihood is None
                                        else float(row.log_marginal_likelihood)),
            "band_method": row.band_method,
            "tuning": _row_tuning(row),
            "cov": None if cov is None else np.asarray(cov, dtype=float).tolist(),
        })
    search = result.pole_search
    return {
        "format": MODEL_FILE_FORMAT,
        "version": MIMO_MODEL_FILE_VERSION,
        "ffid_version": __version__,
        "command": command,
        "dt": dt,
        "n_inputs": result.n_inputs,
        "n_outputs": result.n_outputs,
        "n_ac": result.n_ac,
        "n_c": result.n_c,
        "lags": [int(k) for k in result.lags],
        "coef": np.asarray(result.coef, dtype=float).tolist(),
        "std": None if std is None else np.asarray(std, dtype=float).tolist(),
        "noise_covariance": np.asarray(result.noise_covariance, dtype=float).tolist(),
        "noise_covariance_method": result.noise_covariance_method,
        "rotation": np.asarray(result.rotation, dtype=float).tolist(),
        "rows": rows,
        "log_marginal_likelihood": (None if result.log_marginal_likelihood is None
                                    else float(result.log_marginal_likelihood)),
        "pole_search": None if search is None else search.to_dict(),
        "n_samples": int(result.n_samples),
        "n_records": int(result.n_records),
        "edges": result.edges,
    }


def _dumps_nested(doc: dict[str, Any]) -> str:
    """JSON with one field per line, nested lists one level per line and each numeric
    vector (one filter, one covariance row) on one line."""

    def text(value: Any, indent: str) -> str:
        inner = indent + "  "
        if isinstance(value, dict) and value and any(isinstance(v, (list, dict)) for v in value.values()):
            items = [f"{inner}{json.dumps(k)}: {text(v, inner)}" for k, v in value.items()]
            return "{\n" + ",\n".join(items) + "\n" + indent + "}"
        if isinstance(value, list) and value and any(isinstance(v, (list, dict)) for v in value):
            return "[\n" + ",\n".join(inner + text(v, inner) for v in value) + "\n" + indent + "]"
        return json.dumps(value, allow_nan=False)

    return text(doc, "") + "\n"


def _array(doc: dict[str, Any], key: str, where: str, shape: tuple[int, ...], *, optional: bool = False
           ) -> NDArray[np.float64] | None:
    """Field `key` as a nested list of finite numbers of `shape` (or null if `optional`)."""
    value = _field(doc, key, where)
    if value is None and optional:
        return None

    def ok(v: Any, dims: tuple[int, ...]) -> bool:
        if not dims:
            return _is_real(v)
        return isinstance(v, list) and len(v) == dims[0] and all(ok(x, dims[1:]) for x in v)

    if not ok(value, shape):
        what = " x ".join(map(str, shape))
        raise ModelFileError(f"{where}: field {key!r} must be {'null or ' if optional else ''}a {what} nested list of "
                             f"finite numbers; got {_short(value)}")
    return np.asarray(value, dtype=np.float64).reshape(shape)


def mimo_model_from_dict(doc: Any, *, source: str = "model") -> SavedMIMOModel:
    """Validate a version-2 model-file document and rebuild the model; raises :class:`ModelFileError`."""
    where = source
    if _version(doc, where) != MIMO_MODEL_FILE_VERSION:
        raise ModelFileError(f"{where}: field 'version' must be {MIMO_MODEL_FILE_VERSION} for a model of several "
                             f"inputs or outputs; got {_short(doc['version'])}")
    for key in _MIMO_FIELDS:
        _field(doc, key, where)
    m, p = _int(doc, "n_inputs", where, minimum=1), _int(doc, "n_outputs", where, minimum=1)
    n_ac, n_c = _int(doc, "n_ac", where), _int(doc, "n_c", where)
    n = n_ac + n_c + 1
    lags = _field(doc, "lags", where)
    if (not isinstance(lags, list) or any(isinstance(k, bool) or not isinstance(k, int) for k in lags)
            or lags != list(range(-n_ac, n_c + 1))):
        raise ModelFileError(f"{where}: field 'lags' must be the integers {-n_ac}..{n_c} in increasing order; "
                             f"got {_short(lags)}")
    coef = _array(doc, "coef", where, (p, m, n))
    std = _array(doc, "std", where, (p, m, n), optional=True)
    if std is not None and np.any(std < 0):
        raise ModelFileError(f"{where}: field 'std' must hold non-negative numbers; got {float(std.min())!r}")
    sigma = _array(doc, "noise_covariance", where, (p, p))
    assert sigma is not None and coef is not None
    method = _checked(doc, "noise_covariance_method", where, lambda v: v in NOISE_COVARIANCE_METHODS,
                      f"one of {', '.join(map(repr, NOISE_COVARIANCE_METHODS))}")
    rotation = _array(doc, "rotation", where, (p, p))
    assert rotation is not None
    off = float(np.max(np.abs(rotation.T @ rotation - np.eye(p))))
    if off > ROTATION_ATOL:
        raise ModelFileError(f"{where}: field 'rotation' must be an orthogonal matrix (max |V^T V - I| <= "
                             f"{ROTATION_ATOL:g}); got {off:.3g}")
    edges = _checked(doc, "edges", where, lambda v: v in EDGES, f"one of {', '.join(map(repr, EDGES))}")
    n_records = _int(doc, "n_records", where, minimum=1)
    n_samples = _int(doc, "n_samples", where, minimum=n_records)
    dt, command, ffid_version, _ = _provenance({**doc, "tuning": None}, where)
    raw_rows = _checked(doc, "rows", where, lambda v: isinstance(v, list) and len(v) == p,
                        f"a list of {p} objects (one per output row)")
    search = _checked(doc, "pole_search", where, lambda v: v is None or isinstance(v, dict), "null or an object")
    _checked(doc, "log_marginal_likelihood", where, lambda v: v is None or _is_real(v), "null or a finite number")
    lag_array = readonly(np.arange(-n_ac, n_c + 1, dtype=np.int64))
    rotated = rotation.T @ coef.reshape(p, m * n)  # the rows' coefficients: theta' = V^T theta
    rows, tunings = [], []
    for k, raw in enumerate(raw_rows):
        row_where = f"{where}: rows[{k}]"
        if not isinstance(raw, dict):
            raise ModelFileError(f"{row_where} must be an object; got {_short(raw)}")
        for key in _ROW_FIELDS:
            _field(raw, key, row_where)
        cov = _array(raw, "cov", row_where, (m * n, m * n), optional=True)
        if cov is not None:
            _check_cov(cov, row_where)
        nv, nv_method, kernel, logml = _estimator(raw, row_where, m * n, np.zeros(1), cov)
        band = _checked(raw, "band_method", row_where, lambda v: v is None or v in BAND_METHODS,
                        f"null or one of {', '.join(map(repr, BAND_METHODS))}")
        tuning = _checked(raw, "tuning", row_where, lambda v: v is None or isinstance(v, dict), "null or an object")
        tunings.append(tuning)
        rows.append(FIRResult(
            lags=lag_array,  # type: ignore[arg-type]
            coef=readonly(rotated[k].copy()),  # type: ignore[arg-type]
            cov_source=readonly(cov),
            noise_variance=float(nv),
            noise_variance_method=nv_method,
            kernel=kernel,
            log_marginal_likelihood=None if logml is None else float(logml),
            n_samples=n_samples,
            n_records=n_records,
            edges=edges,
            band_method=band,  # what the file's 'std' holds, with or without the covariance
        ))
    result = MIMOResult(lags=lag_array, coef=readonly(coef), noise_covariance=readonly(sigma),  # type: ignore[arg-type]
                        noise_covariance_method=method, rows=tuple(rows), rotation=readonly(rotation),  # type: ignore[arg-type]
                        n_samples=n_samples, n_records=n_records, edges=edges)
    if std is not None and result.cov is not None:
        expected = result.std
        assert expected is not None
        if not np.allclose(std, expected, rtol=STD_RTOL, atol=STD_RTOL * float(np.max(expected))):
            raise ModelFileError(f"{where}: field 'std' must equal the standard deviations of the rows' covariances "
                                 f"rotated back (to a relative {STD_RTOL:g}); got a largest difference of "
                                 f"{float(np.max(np.abs(std - expected))):.3g}")
    return SavedMIMOModel(result=result, std=readonly(std), dt=None if dt is None else float(dt), command=command,
                          ffid_version=ffid_version, tuning=tuple(tunings), pole_search=search)
