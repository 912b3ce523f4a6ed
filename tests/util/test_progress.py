"""ffid.util.progress: when lines are written, what they say, bar or lines by stream."""

import io
import logging

import numpy as np
import pytest

from ffid.util.progress import LOGGER_NAME, Progress, ProgressHandler, ProgressState, format_duration
from ffid.util.validation import ValidationError


class Clock:
    """A clock the test moves by hand."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture
def captured():
    """The records of the ffid.progress logger (DEBUG and up), restored afterwards."""
    records: list[logging.LogRecord] = []

    class Keep(logging.Handler):
        def emit(self, record):
            records.append(record)

    logger = logging.getLogger(LOGGER_NAME)
    handler, level = Keep(), logger.level
    logger.addHandler(handler)
    logger.setLevel(logging.DEBUG)
    yield records
    logger.removeHandler(handler)
    logger.setLevel(level)


def _lines(records):
    return [r.getMessage() for r in records if r.levelno == logging.INFO]


def _steps(label, n, seconds, **kwargs):
    """Run a tracker over `n` steps of `seconds` each on a hand-moved clock."""
    clock = Clock()
    with Progress(label, clock=clock, **kwargs) as p:
        for _ in range(n):
            clock.now += seconds
            p.advance()


def test_lines_at_start_every_tenth_and_end(captured):
    _steps("study", 20, 3.0, total=20, unit="runs", interval=0)
    lines = _lines(captured)
    # 0 %, the ten tenths (2, 4, ..., 20 runs): 11 lines; every other update is DEBUG
    assert len(lines) == 11
    assert lines[0] == "study: 0/20 runs (0 %), 0.0 s elapsed"
    assert lines[1] == "study: 2/20 runs (10 %), 6.0 s elapsed, about 54 s left"  # 3 s a run, 18 to go
    assert lines[-1] == "study: 20/20 runs (100 %), done in 1 min 00 s"
    assert sum(r.levelno == logging.DEBUG for r in captured) == 10


def test_interval_limits_the_lines(captured):
    """A fast loop: a tenth every 1.25 s, lines at most every 5 s (the start and the end always)."""
    _steps("fast", 100, 0.125, total=100, unit="runs", interval=5.0)
    assert _lines(captured) == [
        "fast: 0/100 runs (0 %), 0.0 s elapsed",
        "fast: 40/100 runs (40 %), 5.0 s elapsed, about 7.5 s left",
        "fast: 80/100 runs (80 %), 10 s elapsed, about 2.5 s left",
        "fast: 100/100 runs (100 %), done in 12 s",
    ]


def test_delay_keeps_a_short_loop_quiet(captured):
    _steps("short", 3, 0.5, total=3, delay=2.0)
    assert _lines(captured) == []


def test_delay_then_lines_for_a_long_loop_without_total(captured):
    _steps("search", 8, 1.5, unit="candidates", delay=2.0, interval=10.0)
    lines = _lines(captured)
    # first line once 2 s have passed (at 3 s, 2 candidates), then every 10 s, and one at the end
    assert lines == ["search: 2 candidates, 3.0 s elapsed",
                     "search: 8 candidates, 12 s elapsed"]


def test_a_tracker_inside_another_is_silent(captured):
    clock = Clock()
    with Progress("outer", total=2, interval=0, clock=clock) as outer:
        for _ in range(2):
            with Progress("inner", total=5, interval=0, clock=clock) as inner:
                for _ in range(5):
                    clock.now += 1
                    inner.advance()
            outer.advance()
    assert all(r.getMessage().startswith("outer:") for r in captured)
    with Progress("after", total=1, interval=0, clock=clock) as p:  # the nesting was undone
        p.advance()
    assert _lines(captured)[-1].startswith("after: 1/1")


def test_quiet_without_logging_configuration(capsys, monkeypatch):
    """A library user who configured no logging sees nothing (Python's default: warnings only)."""
    for name in ("ffid", LOGGER_NAME):  # as in a fresh process (an in-process CLI test may have set them)
        logger = logging.getLogger(name)
        monkeypatch.setattr(logger, "handlers", [])
        monkeypatch.setattr(logger, "level", logging.NOTSET)
        monkeypatch.setattr(logger, "propagate", True)
    with Progress("lib", total=2, interval=0) as p:
        p.advance()
        p.advance()
    assert capsys.readouterr() == ("", "")


@pytest.mark.parametrize("seconds, text", [(0.0, "0.0 s"), (9.94, "9.9 s"), (59.4, "59 s"), (60, "1 min 00 s"),
                                           (3599.4, "59 min 59 s"), (3600, "1 h 00 min"), (7385, "2 h 03 min")])
def test_format_duration(seconds, text):
    assert format_duration(seconds) == text


@pytest.mark.parametrize("kwargs, match", [
    (dict(label=""), "label must be a non-empty string"),
    (dict(label="x", total=-1), "total must be a non-negative integer or None; got -1"),
    (dict(label="x", total=2.5), "total must be"),
    (dict(label="x", interval=-1.0), "interval must be a non-negative number of seconds; got -1.0"),
    (dict(label="x", delay=float("nan")), "delay must be"),
])
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValidationError, match=match):
        Progress(**kwargs)


def test_update_before_start():
    with pytest.raises(ValidationError, match="started tracker"):
        Progress("x", total=1).update(1)


def _make(state, line):
    rec = logging.makeLogRecord({"name": LOGGER_NAME, "levelno": logging.INFO if line else logging.DEBUG,
                                 "msg": state.line(), "ffid_progress": state, "ffid_progress_line": line})
    return rec


def test_handler_in_a_log_writes_only_the_lines():
    out = io.StringIO()
    h = ProgressHandler(out)  # StringIO is not a terminal
    assert not h.bar
    h.emit(_make(ProgressState("s", 1, 10, "runs", 2.0), line=False))
    h.emit(_make(ProgressState("s", 5, 10, "runs", 10.0), line=True))
    h.emit(logging.makeLogRecord({"msg": "wrote x"}))
    assert out.getvalue() == "s: 5/10 runs (50 %), 10 s elapsed, about 10 s left\nwrote x\n"
    assert "\r" not in out.getvalue()


def test_handler_on_a_terminal_draws_one_bar():
    out = io.StringIO()
    h = ProgressHandler(out, bar=True)
    h.emit(_make(ProgressState("s", 0, 4, "runs", 0.0), line=True))
    h.emit(logging.makeLogRecord({"msg": "a log line"}))  # clears the bar first
    h.emit(_make(ProgressState("s", 4, 4, "runs", 8.0), line=True))
    text = out.getvalue()
    assert text.startswith("\rs [........................] 0/4 runs, 0.0 s elapsed")
    assert "\ra log line\n" in text
    assert text.endswith("\rs [########################] 4/4 runs, done in 8.0 s\n")
    assert text.count("\n") == 2  # the log line and the end of the bar


def _task(i, rng):
    return i


@pytest.mark.parametrize("jobs", [1, 2])
def test_monte_carlo_reports_its_runs(captured, jobs):
    """Serial and joblib paths: a line at the start and at the end, with the counts."""
    from ffid.montecarlo import monte_carlo

    assert monte_carlo(_task, 3, jobs=jobs, label="study") == [0, 1, 2]
    lines = _lines(captured)
    assert lines[0] == "study: 0/3 runs (0 %), 0.0 s elapsed"
    assert lines[-1].startswith("study: 3/3 runs (100 %), done in ")
    assert [r.ffid_progress.done for r in captured] == [0, 1, 2, 3]


def test_pole_search_reports_its_candidates(captured, monkeypatch):
    """The obf-auto search (number of candidates not known beforehand) counts the orders it screened."""
    import warnings

    import ffid.estimation.polesearch as polesearch
    from ffid.estimation.tuning import BoundaryWarning
    from ffid.regression import LagWindow, RegressionData

    monkeypatch.setattr(polesearch, "_PROGRESS_DELAY", 0.0)
    rng = np.random.default_rng(7)
    u = rng.standard_normal(300)
    y = np.convolve(u, 0.8 ** np.arange(30))[:300] + 0.1 * rng.standard_normal(300)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundaryWarning)
        search = polesearch.find_obf_kernel(RegressionData.from_signals(u, y, LagWindow(10, 20)),
                                            max_order=2, max_n_inf=1)
    lines = _lines(captured)
    assert lines[0] == "obf-auto pole search: 0 candidate orders screened, 0.0 s elapsed"
    counts = [r.ffid_progress.done for r in captured]
    assert counts == sorted(counts) and counts[-1] >= len(search.screened) >= len(search.candidates)
