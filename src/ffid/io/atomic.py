"""Atomic file output: write to a temporary file beside the target, then rename.

A failed or interrupted write leaves no partial file behind, and a target that
is one of the run's input files is refused.

Only a regular file (or a path that does not exist yet) is ever replaced. What
else a target may be:

* a **symbolic link** is followed: the file it points to is replaced
  atomically and the link stays a link;
* a **character device** (``/dev/null``, ``/dev/stdout`` on a terminal) or a
  **FIFO** (a named pipe, ``/dev/stdout`` in a pipeline) is written directly:
  opened for writing, no temporary file, no rename;
* a **directory**, a **block device** or a **socket** is refused with a
  :class:`~ffid.util.validation.ValidationError`.

A write that fails for a reason of the operating system raises
:class:`OutputError`, an :class:`OSError` whose message names the target and the
reason in words (``cannot write out/m.json: permission denied in out``).
:func:`check_output_path` makes the same checks without writing anything, so
that a long computation can refuse an unusable output before it starts.
"""

from __future__ import annotations

import contextlib
import errno
import io
import json
import os
import secrets
import stat
from pathlib import Path
from typing import Any, Iterable

from ffid.util.validation import ValidationError

__all__ = [
    "OutputError",
    "check_output_path",
    "atomic_write_bytes",
    "atomic_write_text",
    "atomic_write_json",
    "atomic_savefig",
]

class OutputError(OSError):
    """An output could not be written; ``str()`` names the target and the reason.

    An :class:`OSError` (``errno``, ``strerror`` and ``filename`` are those of the
    failure) whose message reads ``cannot write PATH: REASON``, for example
    ``cannot write /dev/full: No space left on device`` or
    ``cannot write out/m.json: permission denied in out``.

    Parameters
    ----------
    path : str or os.PathLike
        The output, as the caller named it.
    reason : str
        What went wrong, in words.
    errno : int, optional
        The error number of the failure (``errno.EACCES``, ...).
    """

    def __init__(self, path: str | os.PathLike[str], reason: str, errno: int | None = None) -> None:
        super().__init__(errno, reason, str(path))
        self.reason = reason

    def __str__(self) -> str:
        return f"cannot write {self.filename}: {self.reason}"

    def __reduce__(self) -> tuple[Any, ...]:  # picklable (errors cross process boundaries)
        return (type(self), (self.filename, self.reason, self.errno))


def _kind(mode: int) -> str | None:
    """What a file of this mode is, in words; None for a regular file."""
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISFIFO, "a FIFO")):
        if test(mode):
            return name
    return None if stat.S_ISREG(mode) else "not a regular file"


def _is_stream(mode: int) -> bool:
    """Targets written directly: character devices and FIFOs."""
    return stat.S_ISCHR(mode) or stat.S_ISFIFO(mode)


def _check_inputs(path: Path, inputs: Iterable[str | os.PathLike[str]]) -> None:
    target = path.resolve()
    for item in inputs:
        p = Path(item)
        if p.exists() and p.resolve() == target:
            raise ValidationError(f"output {str(path)!r} is also an input file; refusing to overwrite it")


def _where(path: Path) -> str:
    """A folder as a user would name it ('.' for the current one)."""
    return str(path) if str(path) else "."


def _existing_ancestor(real: Path, path: Path) -> Path:
    """The nearest existing folder above the target; OutputError if it is not a directory.

    Walks up `path` as the caller wrote it when it goes through no symbolic link
    (so that messages name the folders the user gave), else up `real`.
    """
    parent = path.parent if os.path.realpath(path) == os.path.abspath(path) else real.parent
    while not os.path.lexists(parent) and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(path, f"{_where(parent)} is not a directory", errno.ENOTDIR)
    return parent


def _refuse(path: Path, mode: int) -> None:
    """ValidationError for a target that is neither a regular file, a character device nor a FIFO."""
    kind = _kind(mode)
    if kind is not None and not _is_stream(mode):
        raise ValidationError(
            f"cannot write {path}: it is {kind}; outputs are regular files, "
            "character devices (like /dev/null) or FIFOs"
        )


def _reason(exc: OSError, path: Path, real: Path) -> OutputError:
    """The OutputError for an OSError raised while writing `path` (resolved: `real`)."""
    if isinstance(exc, OutputError):
        return exc
    code = exc.errno
    if code in (errno.EACCES, errno.EPERM):
        try:
            folder = _existing_ancestor(real, path)
        except OutputError as inner:
            return inner
        return OutputError(path, f"permission denied in {_where(folder)}", code)
    if code in (errno.ENOTDIR, errno.EEXIST):  # mkdir of a parent that is a file
        try:
            _existing_ancestor(real, path)
        except OutputError as inner:
            return inner
    if code == errno.EROFS:
        return OutputError(path, "read-only file system", code)
    return OutputError(path, exc.strerror or type(exc).__name__, code)


def check_output_path(path: str | os.PathLike[str], *, inputs: Iterable[str | os.PathLike[str]] = ()) -> Path:
    """Check that `path` can be written by :func:`atomic_write_bytes`, writing nothing.

    Refuses an input file, a target that is a directory, a block device or a
    socket, a path whose nearest existing ancestor is not a directory, and a
    folder (the nearest existing one: missing folders are created by the write)
    that this process may not write in; for a character device or a FIFO, the
    target itself must be writable.

    Parameters
    ----------
    path : str or os.PathLike
        The output.
    inputs : iterable of str or os.PathLike, optional
        Files of the run that the output must not be.

    Returns
    -------
    pathlib.Path
        The file that a write would replace (symbolic links resolved).

    Raises
    ------
    ValidationError
        If `path` is an input, or what it is cannot be written (a directory, ...).
    OutputError
        If the operating system would refuse the write (``permission denied in DIR``,
        ``PARENT is not a directory``, ``read-only file system``).
    """
    path = Path(path)
    _check_inputs(path, inputs)
    real = Path(os.path.realpath(path))
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as exc:  # ENOTDIR: a parent is a file; EACCES: a parent cannot be searched
        raise _reason(exc, path, real) from None
    if mode is not None:
        _refuse(path, mode)
        if _is_stream(mode):
            if not os.access(path, os.W_OK):
                raise OutputError(path, "permission denied", errno.EACCES)
            return real
    folder = _existing_ancestor(real, path)
    if not os.access(folder, os.W_OK | os.X_OK):
        if os.access(folder, os.F_OK) and _read_only_fs(folder):
            raise OutputError(path, "read-only file system", errno.EROFS)
        raise OutputError(path, f"permission denied in {_where(folder)}", errno.EACCES)
    return real


def _read_only_fs(folder: Path) -> bool:
    try:
        return bool(os.statvfs(folder).f_flag & os.ST_RDONLY)
    except (OSError, AttributeError):  # pragma: no cover - no statvfs on this platform
        return False


def _write_stream(path: Path, data: bytes) -> None:
    """Write to a character device or a FIFO: open, write everything, close."""
    try:
        fd = os.open(path, os.O_WRONLY | getattr(os, "O_NOCTTY", 0))
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view):]
        finally:
            os.close(fd)
    except OSError as exc:
        denied = exc.errno in (errno.EACCES, errno.EPERM)
        raise OutputError(path, "permission denied" if denied else (exc.strerror or type(exc).__name__),
                          exc.errno) from exc


def _temporary_name(real: Path) -> str:
    """A hidden name beside `real` for its temporary file: ``.NAME.XXXXXXXX.tmp``."""
    return str(real.with_name(f".{real.name}.{secrets.token_hex(4)}.tmp"))


def _replace(path: Path, real: Path, data: bytes) -> None:
    """Write `data` to a temporary file beside `real`, then rename it over `real`.

    The temporary file's name is chosen before the file is created, so that an
    exception raised at any moment (a signal handler's) finds it and removes it.
    It is created with mode ``0o666`` under the umask, as ``open`` would.
    """
    real.parent.mkdir(parents=True, exist_ok=True)
    tmp: str | None = None
    try:
        while True:
            tmp = _temporary_name(real)
            try:
                fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
                break
            except FileExistsError:  # pragma: no cover - 32 random bits taken
                tmp = None
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, real)
    except BaseException:
        if tmp is not None:
            with contextlib.suppress(OSError):  # not created yet, or already renamed
                os.unlink(tmp)
        raise


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes, *, inputs: Iterable[str | os.PathLike[str]] = ()) -> Path:
    """Write `data` to `path`: atomically for a file, directly for a device or a FIFO.

    A regular file (or a new one) is written to a temporary file in the same
    folder, flushed to disk and renamed over the target (``os.replace``): a
    failed or interrupted write (an exception, ``KeyboardInterrupt``, the
    ``SystemExit`` of the CLI's SIGTERM handler) removes the temporary file and
    leaves an older target as it was. Missing folders are created. A symbolic
    link is followed: the file it points to is replaced, the link stays. A
    character device or a FIFO is opened and written directly (``/dev/null``
    discards, a FIFO feeds its reader; opening a FIFO waits for a reader).

    Parameters
    ----------
    path : str or os.PathLike
        The output.
    data : bytes
        Its content.
    inputs : iterable of str or os.PathLike, optional
        Files of the run that `path` must not be.

    Returns
    -------
    pathlib.Path
        `path`.

    Raises
    ------
    ValidationError
        If `path` is one of `inputs`, a directory, a block device or a socket.
    OutputError
        If the operating system refuses the write (``cannot write /dev/full: No
        space left on device``, ``... permission denied in DIR``, ``... PARENT is
        not a directory``).
    """
    path = Path(path)
    _check_inputs(path, inputs)
    real = Path(os.path.realpath(path))
    try:
        try:
            mode: int | None = os.stat(path).st_mode
        except FileNotFoundError:
            mode = None
        if mode is not None:
            _refuse(path, mode)
        if mode is not None and _is_stream(mode):
            _write_stream(path, data)
        else:
            _replace(path, real, data)
    except OSError as exc:
        raise _reason(exc, path, real) from exc
    return path


def atomic_write_text(path: str | os.PathLike[str], text: str, **kwargs: Any) -> Path:
    """Write `text` as UTF-8 with :func:`atomic_write_bytes` (same keywords)."""
    return atomic_write_bytes(path, text.encode("utf-8"), **kwargs)


def atomic_write_json(path: str | os.PathLike[str], obj: Any, **kwargs: Any) -> Path:
    """Write `obj` as indented JSON (no NaN) with :func:`atomic_write_bytes` (same keywords)."""
    return atomic_write_text(path, json.dumps(obj, indent=2, allow_nan=False) + "\n", **kwargs)


def atomic_savefig(fig: Any, path: str | os.PathLike[str], *, dpi: int = 120, **kwargs: Any) -> Path:
    """Render a matplotlib figure to memory, then write it with :func:`atomic_write_bytes`.

    The format comes from the suffix of `path` (png without one); `kwargs` are
    those of :func:`atomic_write_bytes`.
    """
    buf = io.BytesIO()
    fmt = Path(path).suffix.lstrip(".") or "png"
    fig.savefig(buf, format=fmt, dpi=dpi)
    return atomic_write_bytes(path, buf.getvalue(), **kwargs)
