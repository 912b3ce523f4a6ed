"""Progress of long loops, as records of the ``ffid.progress`` logger.

A long loop in ffid (the runs of a Monte Carlo study, the candidates of a pole
search, the records of a Gram computation) reports its progress through a
:class:`Progress` tracker::

    with Progress("case1", total=runs, unit="runs") as progress:
        for i in range(runs):
            ...
            progress.advance()

The tracker writes log records to the ``ffid.progress`` logger, so a library
user sees nothing unless logging is configured for it (Python's default shows
only warnings). The records at 0 %, at every tenth of the total (at most one
every `interval` seconds) and at 100 % are ``INFO`` records whose message is a
line such as ``case1: 40/200 runs (20 %), 1 min 02 s elapsed, about 4 min 08 s
left``; every other update is a ``DEBUG`` record, for a bar on a terminal.
:class:`ProgressHandler` (which the ``ffid`` command installs on stderr) draws
them as a one-line bar with carriage returns when its stream is a terminal and
writes the ``INFO`` lines when it is not (a log file).

A tracker started while another one is active in the same thread (a pole
search inside a Monte Carlo run) is silent, so that the outer loop's line is
the only one.
"""

from __future__ import annotations

import contextvars
import logging
import math
import time
from dataclasses import dataclass
from typing import Any, Callable, TextIO

from ffid.util.validation import ValidationError

__all__ = ["LOGGER_NAME", "Progress", "ProgressHandler", "ProgressState", "format_duration"]

#: The logger the trackers write to (a child of ``"ffid"``).
LOGGER_NAME = "ffid.progress"

#: Shortest time between two log lines of one tracker, in seconds (the first and last lines excepted).
INTERVAL = 5.0

# How many trackers are active in this thread (or task): those started inside another are silent.
_depth: contextvars.ContextVar[int] = contextvars.ContextVar("ffid_progress_depth", default=0)


def format_duration(seconds: float) -> str:
    """A duration as a reader writes it: ``"0.4 s"``, ``"42 s"``, ``"3 min 05 s"``, ``"1 h 02 min"``.

    Examples
    --------
    >>> format_duration(0.42), format_duration(42.4), format_duration(185), format_duration(3725)
    ('0.4 s', '42 s', '3 min 05 s', '1 h 02 min')
    """
    if not (isinstance(seconds, (int, float)) and math.isfinite(seconds) and seconds >= 0):
        raise ValidationError(f"seconds must be a non-negative finite number; got {seconds!r}")
    if seconds < 10:
        return f"{seconds:.1f} s"
    whole = int(round(seconds))
    if whole < 60:
        return f"{whole} s"
    if whole < 3600:
        return f"{whole // 60} min {whole % 60:02d} s"
    minutes = int(round(seconds / 60))
    return f"{minutes // 60} h {minutes % 60:02d} min"


@dataclass(frozen=True)
class ProgressState:
    """Where a loop is: `done` of `total` (None when unknown) steps after `elapsed` seconds."""

    label: str
    done: int
    total: int | None
    unit: str
    elapsed: float

    @property
    def fraction(self) -> float | None:
        """``done / total``, or None when the total is unknown."""
        return None if not self.total else self.done / self.total

    @property
    def remaining(self) -> float | None:
        """Seconds left at the mean rate so far; None before the first step or without a total."""
        if self.total is None or self.done == 0:
            return None
        return self.elapsed / self.done * (self.total - self.done)

    @property
    def finished(self) -> bool:
        return self.total is not None and self.done >= self.total

    def _counts(self) -> str:
        if self.total is None:
            return f"{self.done} {self.unit}"
        return f"{self.done}/{self.total} {self.unit}"

    def _times(self) -> str:
        elapsed = f"{format_duration(self.elapsed)} elapsed"
        if self.finished:
            return f"done in {format_duration(self.elapsed)}"
        remaining = self.remaining
        if remaining is None:
            return elapsed
        return f"{elapsed}, about {format_duration(remaining)} left"

    def line(self) -> str:
        """One log line: label, counts, percentage, elapsed and remaining time."""
        share = "" if self.fraction is None else f" ({100 * self.fraction:.0f} %)"
        return f"{self.label}: {self._counts()}{share}, {self._times()}"

    def bar(self, width: int = 24) -> str:
        """The same as a one-line bar (without a total: a count)."""
        if self.fraction is None:
            return f"{self.label}: {self._counts()}, {self._times()}"
        filled = int(width * min(self.fraction, 1.0))
        return f"{self.label} [{'#' * filled}{'.' * (width - filled)}] {self._counts()}, {self._times()}"


class Progress:
    """A tracker of one long loop; writes its progress to the ``ffid.progress`` logger.

    Parameters
    ----------
    label : str
        What runs (``"case1"``, ``"pole search"``); starts each line.
    total : int, optional
        Number of steps; None when it is not known beforehand (lines then give the
        count and the elapsed time, at most one every `interval` seconds).
    unit : str
        What a step is (``"runs"``, ``"candidates"``).
    interval : float, optional
        Shortest time in seconds between two log lines (default :data:`INTERVAL`); the
        line at 0 % and the last one are always written.
    delay : float
        Write nothing unless the loop is still running after this many seconds
        (for loops that are usually short); the first line then reports where it is.
    clock : callable, optional
        Seconds as a float (default :func:`time.monotonic`); for tests.

    Notes
    -----
    Used as a context manager (or :meth:`start` / :meth:`close`). A tracker
    started while another one is active in the same thread writes nothing.
    Also callable as ``progress(done, total)``, the callback form of
    :func:`ffid.montecarlo.monte_carlo`.
    """

    def __init__(self, label: str, total: int | None = None, *, unit: str = "steps",
                 interval: float | None = None, delay: float = 0.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if not isinstance(label, str) or not label:
            raise ValidationError(f"label must be a non-empty string; got {label!r}")
        if total is not None and (isinstance(total, bool) or not isinstance(total, int) or total < 0):
            raise ValidationError(f"total must be a non-negative integer or None; got {total!r}")
        interval = INTERVAL if interval is None else interval
        for name, value in (("interval", interval), ("delay", delay)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValidationError(f"{name} must be a non-negative number of seconds; got {value!r}")
        self.label, self.total, self.unit = label, total, unit
        self.interval, self.delay, self._clock = float(interval), float(delay), clock
        self._logger = logging.getLogger(LOGGER_NAME)
        self._token: contextvars.Token[int] | None = None
        self._silent = True
        self._start = 0.0
        self._done = 0
        self._last_line: float | None = None  # clock time of the last INFO line
        self._last_tenth = -1

    # -- lifetime
    def start(self) -> Progress:
        """Start the clock (and the 0 % line, unless `delay`); silent inside another tracker."""
        self._silent = _depth.get() > 0
        self._token = _depth.set(_depth.get() + 1)
        self._start = self._clock()
        self._done = 0
        self._emit(force=self.delay == 0)
        return self

    def close(self) -> None:
        """End the tracker (its last line, if it wrote any and has not reached its total)."""
        if self._token is None:
            return
        if self._last_line is not None and not (self.total is not None and self._done >= self.total):
            self._emit(force=True)
        _depth.reset(self._token)
        self._token = None

    def __enter__(self) -> Progress:
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # -- steps
    def advance(self, steps: int = 1) -> None:
        """`steps` more steps done."""
        self.update(self._done + steps)

    def update(self, done: int) -> None:
        """`done` steps done so far."""
        if self._token is None:
            raise ValidationError("Progress.update needs a started tracker (use it in a with block or call start())")
        self._done = int(done)
        self._emit(force=False)

    def __call__(self, done: int, total: int) -> None:
        self.update(done)

    @property
    def state(self) -> ProgressState:
        return ProgressState(self.label, self._done, self.total, self.unit, self._clock() - self._start)

    def _emit(self, *, force: bool) -> None:
        if self._silent:
            return
        state = self.state
        if self._last_line is None and state.elapsed < self.delay and not force:
            return  # a short loop says nothing
        now = self._clock()
        if self.total:
            tenth = int(10 * self._done / self.total)
            due = tenth > self._last_tenth and (self._last_line is None or now - self._last_line >= self.interval)
        else:
            due = self._last_line is None or now - self._last_line >= self.interval
        line = force or due or state.finished
        if line:
            self._last_line = now
            if self.total:
                self._last_tenth = int(10 * self._done / self.total)
        if self._logger.isEnabledFor(logging.INFO if line else logging.DEBUG):
            self._logger.log(logging.INFO if line else logging.DEBUG, "%s", state.line(),
                             extra={"ffid_progress": state, "ffid_progress_line": line})


class ProgressHandler(logging.StreamHandler):  # type: ignore[type-arg]
    """A log handler for a stream that shows :class:`Progress` records as a bar or as lines.

    On a terminal (``stream.isatty()``, or `bar` given), progress records redraw
    one line with a carriage return (at most every 0.1 s, and at the end); any
    other record first clears that line. Elsewhere (a log file), only the
    progress records that are lines (``INFO``: 0 %, every tenth, 100 %) are
    written, one per line, like any other record.
    """

    def __init__(self, stream: TextIO, *, bar: bool | None = None) -> None:
        super().__init__(stream)
        if bar is None:
            isatty = getattr(stream, "isatty", None)
            bar = bool(isatty()) if callable(isatty) else False
        self.bar = bar
        self._shown = 0  # characters of the bar now on the line
        self._drawn_at = -math.inf

    def emit(self, record: logging.LogRecord) -> None:
        state: ProgressState | None = getattr(record, "ffid_progress", None)
        try:
            if state is None:
                self._clear()
                super().emit(record)
            elif self.bar:
                self._draw(state)
            elif getattr(record, "ffid_progress_line", False):
                super().emit(record)
        except Exception:  # noqa: BLE001 - logging's own convention
            self.handleError(record)

    def _draw(self, state: ProgressState) -> None:
        now = time.monotonic()
        if not state.finished and now - self._drawn_at < 0.1:
            return
        self._drawn_at = now
        text = state.bar()
        self.stream.write("\r" + text + " " * max(0, self._shown - len(text)))
        if state.finished:
            self.stream.write("\n")
            self._shown = 0
        else:
            self._shown = len(text)
        self.flush()

    def _clear(self) -> None:
        if self._shown:
            self.stream.write("\r" + " " * self._shown + "\r")
            self._shown = 0
