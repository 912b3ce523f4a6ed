"""Reading measured signals from data files: CSV/TSV, whitespace-separated text (DaISy), NumPy
``.npz`` and MATLAB ``.mat``.

The format is chosen by the file's extension:

* ``.csv`` -- text with a header row naming the columns (comma, semicolon or
  tab separated; the separator is taken from the header line). Lines starting
  with ``#`` are comments. A column is chosen by its name or by its 0-based
  index. A file whose first row is all numbers has no header; its columns are
  chosen by index only. A number is ``[+-]digits[.digits][e[+-]digits]`` (also
  ``.5`` and ``5.``); Python's other literals (``1_000``, ``0x10``) are not
  numbers, and ``nan``/``inf`` are refused as not finite.
* ``.tsv`` -- as ``.csv``, always tab separated.
* ``.dat``, ``.txt`` -- numbers separated by spaces and/or tabs, one row per line, **no
  header** (the format of the DaISy database and of MATLAB's ``save -ascii``). Numbers as in
  CSV (scientific notation such as ``5.31e-02`` included). Lines starting with ``#`` or ``%``
  are comments; blank lines are skipped. Every row must hold the same number of values. The
  columns are named ``col1``, ``col2``, ... (1-based, as DaISy's descriptions count them); a
  bare index is refused for these files, so that ``3`` cannot mean the third column to one
  reader and the fourth to another.
* ``.npz`` -- :func:`numpy.savez` archives; a column is an array name (or the
  0-based position of the array in the archive). Arrays must be 1-D.
* ``.mat`` -- MATLAB files up to version 7 (:func:`scipy.io.loadmat`); a
  column is a variable name (or its 0-based position). Row and column vectors
  are accepted (MATLAB has no 1-D arrays); MATLAB v7.3 (HDF5) files and sparse
  matrices are not.

Arrays and variables must hold real numbers: booleans (MATLAB logical),
durations and dates are refused, not converted.

Every problem raises :class:`DataFileError` (a :class:`~ffid.ValidationError`)
whose message names the file, the column and what was wrong.
"""

from __future__ import annotations

import csv
import io
import logging
import math
import os
import re
import zipfile
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ffid.io.atomic import atomic_write_text
from ffid.util.validation import ValidationError

__all__ = [
    "DataFileError",
    "SUPPORTED_EXTENSIONS",
    "list_columns",
    "read_columns",
    "read_column",
    "write_csv",
]

log = logging.getLogger("ffid")

#: File extensions understood by :func:`read_columns`, lower case.
SUPPORTED_EXTENSIONS: tuple[str, ...] = (".csv", ".tsv", ".dat", ".txt", ".npz", ".mat")
#: Extensions of whitespace-separated text without a header (DaISy).
WHITESPACE_EXTENSIONS: tuple[str, ...] = (".dat", ".txt")

Column = str | int


class DataFileError(ValidationError):
    """A data file cannot be read, or lacks a column, or holds something other than a signal."""


# ----------------------------------------------------------------- helpers


def _fmt_columns(names: Sequence[str], limit: int = 12) -> str:
    shown = ", ".join(repr(n) for n in names[:limit])
    return shown + (f", ... ({len(names)} in all)" if len(names) > limit else "")


def _os_message(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def _format_of(path: Path) -> str:
    ext = path.suffix.lower()
    if ext not in SUPPORTED_EXTENSIONS:
        raise DataFileError(
            f"{str(path)!r}: unknown file extension {path.suffix or '(none)'!r}; "
            f"expected one of {', '.join(SUPPORTED_EXTENSIONS)}"
        )
    if not path.exists():
        raise DataFileError(f"{str(path)!r}: no such file")
    if path.is_dir():
        raise DataFileError(f"{str(path)!r}: is a directory, not a data file")
    return ext


def _parse_index(spec: Column) -> int | None:
    if isinstance(spec, bool):
        return None
    if isinstance(spec, int):
        return spec
    text = spec.strip()
    if text.isdigit():
        return int(text)
    return None


def _resolve(path: Path, spec: Column, names: Sequence[str], what: str) -> int:
    """Index of the column `spec` (a name, else a 0-based index) among `names`."""
    if isinstance(spec, str):
        matches = [i for i, n in enumerate(names) if n == spec.strip()]
        if len(matches) == 1:
            return matches[0]
        if len(matches) > 1:
            raise DataFileError(
                f"{str(path)!r}: {what} name {spec!r} is ambiguous (it appears {len(matches)} times); "
                "give its 0-based index instead"
            )
    index = _parse_index(spec)
    if index is not None:
        if 0 <= index < len(names):
            return index
        raise DataFileError(
            f"{str(path)!r}: {what} index {index} is out of range; the file has {len(names)} "
            f"{what}s (indices 0..{len(names) - 1})"
        )
    available = _fmt_columns(list(names)) if names else "none"
    raise DataFileError(f"{str(path)!r}: no {what} {spec!r}; {what}s are {available}")


def _as_record(path: Path, label: str, value: ArrayLike, *, vectors: bool) -> NDArray[np.float64]:
    """Check that `value` is a real numeric signal; `vectors` also accepts MATLAB row/column vectors."""
    where = f"{str(path)!r}: {label}"
    if _is_sparse(value):
        raise DataFileError(f"{where} is a sparse matrix; save it full")
    arr = np.asarray(value)
    if arr.dtype.kind == "b":
        raise DataFileError(f"{where} must hold real numbers; got booleans (dtype bool)")
    if arr.dtype == object or arr.dtype.kind not in "iufc":
        kind = "a MATLAB struct or cell array" if arr.dtype == object or arr.dtype.names else f"dtype {arr.dtype}"
        raise DataFileError(f"{where} must hold real numbers; got {kind}")
    if arr.dtype.kind == "c":
        raise DataFileError(f"{where} must be real-valued; got complex numbers")
    if vectors and arr.ndim == 2 and 1 in arr.shape:
        arr = arr.reshape(-1)
    if arr.ndim != 1:
        shape = "x".join(str(s) for s in arr.shape) or "scalar"
        need = "a vector (1xN or Nx1)" if vectors else "1-D"
        raise DataFileError(f"{where} must be {need}; got shape {shape}")
    if arr.size == 0:
        raise DataFileError(f"{where} is empty")
    arr = arr.astype(np.float64)
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise DataFileError(f"{where} must be finite; got {arr[bad[0]]} at sample {int(bad[0])}")
    return arr


def _is_sparse(value: object) -> bool:
    try:
        import scipy.sparse
    except ImportError:  # pragma: no cover - scipy is a dependency
        return False
    return bool(scipy.sparse.issparse(value))


# --------------------------------------------------------------------- CSV


def _read_csv_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DataFileError(f"{str(path)!r}: is not a UTF-8 text file (byte {exc.start})") from None
    except OSError as exc:
        raise DataFileError(f"{str(path)!r}: cannot read: {_os_message(exc)}") from None


#: A number in a CSV cell: ``[+-]digits[.digits][e[+-]digits]`` (also ``.5`` and ``5.``), or
#: the words nan/inf/infinity (any case, signed), which are numbers but refused as not finite.
#: Python's other literal forms (``1_000``, hexadecimal floats) are not numbers here.
_NUMBER = re.compile(r"[+-]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|nan|inf|infinity)", re.IGNORECASE)


def _is_number(cell: str) -> bool:
    return _NUMBER.fullmatch(cell) is not None


class _CSV:
    """A parsed CSV file: column names and rows of text cells, with their line numbers.

    `delimiter` None: taken from the header line (comma, semicolon or tab).
    """

    def __init__(self, path: Path, delimiter: str | None = None) -> None:
        self.path = path
        text = _read_csv_text(path)
        lines = [(n, line) for n, line in enumerate(text.splitlines(), start=1)
                 if line.strip() and not line.lstrip().startswith("#")]
        if not lines:
            raise DataFileError(f"{str(path)!r}: is empty (no header, no data)")
        first = lines[0][1]
        if delimiter is None:
            counts = {d: first.count(d) for d in (",", ";", "\t")}
            delimiter = max(counts, key=lambda d: counts[d]) if any(counts.values()) else ","
        reader = csv.reader(io.StringIO("\n".join(line for _, line in lines)), delimiter=delimiter)
        rows = [[cell.strip() for cell in row] for row in reader]
        self.line_numbers = [n for n, _ in lines]
        header = rows[0]
        if all(_is_number(c) for c in header):
            # No header: the columns are known by index only.
            self.names = [str(i) for i in range(len(header))]
            self.has_header = False
            self.rows = rows
        else:
            self.names = header
            self.has_header = True
            self.rows = rows[1:]
            self.line_numbers = self.line_numbers[1:]
            if not self.rows:
                raise DataFileError(f"{str(path)!r}: has a header but no data rows")
        width = len(self.names)
        for row, line in zip(self.rows, self.line_numbers):
            if len(row) != width:
                raise DataFileError(
                    f"{str(path)!r}: line {line} has {len(row)} cells; the header has {width}"
                )

    def column(self, spec: Column) -> NDArray[np.float64]:
        if self.has_header:
            j = _resolve(self.path, spec, self.names, "column")
        else:
            index = _parse_index(spec)
            if index is None:
                raise DataFileError(
                    f"{str(self.path)!r}: has no header row, so columns are chosen by 0-based index; "
                    f"got {spec!r}"
                )
            j = _resolve(self.path, index, self.names, "column")
        label = f"column {self.names[j]!r}" if self.has_header else f"column {j}"
        out = np.empty(len(self.rows))
        for i, (row, line) in enumerate(zip(self.rows, self.line_numbers)):
            cell = row[j]
            try:
                if not _is_number(cell):
                    raise ValueError(cell)
                value = float(cell)
            except ValueError:
                what = "an empty cell" if cell == "" else f"{cell!r}, which is not a number"
                raise DataFileError(f"{str(self.path)!r}: line {line}, {label}: {what}") from None
            if not math.isfinite(value):
                raise DataFileError(
                    f"{str(self.path)!r}: line {line}, {label}: must be finite; got {cell!r}"
                )
            out[i] = value
        return out


# ------------------------------------------------- whitespace-separated (DaISy)


class _Whitespace:
    """A parsed whitespace-separated file without header: a matrix of numbers, columns col1..colN."""

    def __init__(self, path: Path) -> None:
        self.path = path
        text = _read_csv_text(path)
        rows: list[list[float]] = []
        width = first_line = 0
        for n, line in enumerate(text.splitlines(), start=1):
            tokens = line.split()
            if not tokens or tokens[0].startswith(("#", "%")):
                continue
            if not rows:
                width, first_line = len(tokens), n
            elif len(tokens) != width:
                raise DataFileError(
                    f"{str(path)!r}: line {n} has {len(tokens)} values; line {first_line} (the first row) has {width}"
                )
            values = []
            for j, token in enumerate(tokens, start=1):
                if not _is_number(token):
                    hint = " (.dat/.txt files have no header; use .csv or .tsv for named columns)" if not rows else ""
                    raise DataFileError(f"{str(path)!r}: line {n}, col{j}: {token!r}, which is not a number{hint}")
                value = float(token)
                if not math.isfinite(value):
                    raise DataFileError(f"{str(path)!r}: line {n}, col{j}: must be finite; got {token!r}")
                values.append(value)
            rows.append(values)
        if not rows:
            raise DataFileError(f"{str(path)!r}: is empty (no rows of numbers)")
        self.data = np.array(rows, dtype=np.float64)
        self.names = [f"col{j}" for j in range(1, width + 1)]

    def column(self, spec: Column) -> NDArray[np.float64]:
        text = spec.strip() if isinstance(spec, str) else None
        if text is not None and text.lower() in self.names:
            return self.data[:, self.names.index(text.lower())].copy()
        width = len(self.names)
        index = _parse_index(spec)
        hint = ""
        if index is not None:
            hint = (f" (write col{index} for column {index})" if 1 <= index <= width
                    else f"; the file has {width} columns")
        elif text is not None and text.lower().startswith("col"):
            hint = f"; the file has {width} columns"
        raise DataFileError(
            f"{str(self.path)!r}: columns of a .dat/.txt file (no header) are named col1..col{width} "
            f"(1-based); got {spec!r}{hint}"
        )


# -------------------------------------------------------------- NPZ and MAT


def _load_npz(path: Path) -> dict[str, NDArray]:
    try:
        archive = np.load(path, allow_pickle=False)
        if not isinstance(archive, np.lib.npyio.NpzFile):  # a .npy file (one array) named .npz
            raise DataFileError(
                f"{str(path)!r}: is not an .npz archive (it holds a single .npy array); save the signals "
                "with numpy.savez, or rename it to .npy and load it with numpy.load"
            )
        with archive:
            return {name: archive[name] for name in archive.files}
    except DataFileError:
        raise
    except OSError as exc:
        raise DataFileError(f"{str(path)!r}: cannot read: {_os_message(exc)}") from None
    except (zipfile.BadZipFile, ValueError, EOFError) as exc:
        raise DataFileError(f"{str(path)!r}: is not a readable .npz archive ({exc})") from None


def _load_mat(path: Path) -> dict[str, NDArray]:
    import scipy.io  # imported on use: reading CSV needs no scipy
    from scipy.io.matlab import MatReadError

    try:
        raw = scipy.io.loadmat(path, squeeze_me=False, struct_as_record=True)
    except NotImplementedError:
        raise DataFileError(
            f"{str(path)!r}: is a MATLAB v7.3 (HDF5) file, which scipy.io cannot read; "
            "save it in MATLAB with save(..., '-v7')"
        ) from None
    except OSError as exc:
        if exc.errno is None:  # raised by scipy's reader on a short read, not by the OS
            raise DataFileError(f"{str(path)!r}: is not a valid MAT file (truncated or corrupt)") from None
        raise DataFileError(f"{str(path)!r}: cannot read: {_os_message(exc)}") from None
    except (MatReadError, ValueError, TypeError, EOFError, zipfile.BadZipFile) as exc:
        raise DataFileError(f"{str(path)!r}: is not a readable MATLAB .mat file ({exc})") from None
    return {k: v for k, v in raw.items() if not k.startswith("__")}


# ------------------------------------------------------------------ public


def list_columns(path: str | os.PathLike[str]) -> list[str]:
    """Names of the columns (CSV, TSV, ``.dat``/``.txt``) or arrays (``.npz``, ``.mat``) in a data file.

    A CSV file without a header gives ``"0", "1", ...``; a ``.dat``/``.txt`` file ``"col1", "col2", ...``.
    """
    path = Path(path)
    ext = _format_of(path)
    if ext in (".csv", ".tsv"):
        return list(_CSV(path, "\t" if ext == ".tsv" else None).names)
    if ext in WHITESPACE_EXTENSIONS:
        return list(_Whitespace(path).names)
    return list((_load_npz if ext == ".npz" else _load_mat)(path))


def read_columns(path: str | os.PathLike[str], columns: Sequence[Column]) -> list[NDArray[np.float64]]:
    """Read several signals from one data file.

    Parameters
    ----------
    path : path-like
        A ``.csv``, ``.tsv``, ``.dat``, ``.txt``, ``.npz`` or ``.mat`` file (format by
        extension; see the module docstring).
    columns : sequence of str or int
        Column names (CSV/TSV header names, array or variable names), or 0-based indices;
        for ``.dat``/``.txt`` files ``"col1"``, ``"col2"``, ... (1-based, no bare indices).

    Returns
    -------
    list of ndarray
        One finite, real, 1-D float64 array per requested column. Columns of a
        text file have equal lengths; arrays of ``.npz``/``.mat`` files need not.

    Raises
    ------
    DataFileError
        If the file is missing, unreadable or of an unknown type, a column is
        absent, or a value is not a finite real number.
    """
    path = Path(path)
    ext = _format_of(path)
    if ext in (".csv", ".tsv") or ext in WHITESPACE_EXTENSIONS:
        table = _Whitespace(path) if ext in WHITESPACE_EXTENSIONS else _CSV(path, "\t" if ext == ".tsv" else None)
        return [table.column(c) for c in columns]
    arrays = _load_npz(path) if ext == ".npz" else _load_mat(path)
    what = "array" if ext == ".npz" else "variable"
    names = list(arrays)
    out = []
    for spec in columns:
        name = names[_resolve(path, spec, names, what)]
        out.append(_as_record(path, f"{what} {name!r}", arrays[name], vectors=ext == ".mat"))
    return out


def read_column(path: str | os.PathLike[str], column: Column | None = None) -> NDArray[np.float64]:
    """Read one signal; with ``column=None`` the file must hold exactly one column (array, variable)."""
    path = Path(path)
    if column is None:
        names = list_columns(path)
        if len(names) != 1:
            raise DataFileError(
                f"{str(path)!r}: has {len(names)} columns ({_fmt_columns(names)}); choose one"
            )
        column = 0 if Path(path).suffix.lower() in (".csv", ".tsv") else names[0]
    return read_columns(path, [column])[0]


def _cell(value: object) -> str:
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return repr(float(value))  # shortest text that reads back to the same double


def write_csv(
    path: str | os.PathLike[str],
    columns: Mapping[str, ArrayLike],
    *,
    inputs: Iterable[str | os.PathLike[str]] = (),
) -> Path:
    """Write equal-length columns to a CSV file with a header, atomically.

    Floats are written with ``repr`` (the shortest text that reads back to the
    same double), integer arrays as integers. `inputs` are files that must not
    be overwritten.
    """
    names = list(columns)
    arrays = [np.asarray(columns[n]) for n in names]
    lengths = {a.shape for a in arrays}
    if len(lengths) > 1 or any(a.ndim != 1 for a in arrays):
        raise ValidationError(f"columns must be 1-D of equal lengths; got shapes {[a.shape for a in arrays]}")
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(names)
    lists = [a.tolist() for a in arrays]
    for row in zip(*lists):
        writer.writerow([_cell(v) for v in row])
    return atomic_write_text(path, buf.getvalue(), inputs=inputs)
