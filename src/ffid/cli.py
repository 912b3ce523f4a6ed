"""The ``ffid`` command line: a thin layer over the public API.

Results go to stdout as JSON; progress and logs go to stderr. Exit status 0 on
success, 2 for bad input (a one-line message naming the problem), 1 for a
failure inside ffid; ``-v`` adds tracebacks.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from typing import Callable, Sequence

from ffid._validation import ValidationError
from ffid._version import __version__

log = logging.getLogger("ffid")


class _Progress:
    """A minimal progress bar on stderr, shown only when stderr is a terminal."""

    def __init__(self, label: str, enabled: bool) -> None:
        self.label = label
        self.enabled = enabled and sys.stderr.isatty()
        self.start = time.perf_counter()

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        width = 30
        filled = int(width * done / total)
        elapsed = time.perf_counter() - self.start
        sys.stderr.write(f"\r{self.label} [{'#' * filled}{'.' * (width - filled)}] {done}/{total} {elapsed:5.1f}s")
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def _cmd_reproduce(args: argparse.Namespace) -> int:
    # Imported here so that `ffid --version` stays fast.
    from ffid.cases.case1 import run_case1, write_case1

    if args.case == "case1":
        progress = _Progress("case1", not args.quiet)
        log.info("case1: %d runs, seed %d", args.runs, args.seed)
        study = run_case1(runs=args.runs, seed=args.seed, progress=progress)
        out = args.out or "results/case1"
        written = write_case1(study, out)
        for path in written:
            log.info("wrote %s", path)
        json.dump({"case": "case1", "summary": study.summary(), "files": [str(p) for p in written]},
                  sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    raise ValidationError(f"case must be one of 'case1'; got {args.case!r}")  # pragma: no cover


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer; got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer; got {text!r}")
    return value


def _nonneg_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer; got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer; got {text!r}")
    return value


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit status 2
        self.exit(2, f"ffid: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="ffid", description="Identification for feedforward: non-causal FIR inverse models.")
    parser.add_argument("--version", action="version", version=f"ffid {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log details and show tracebacks")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar or log lines")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    rep = sub.add_parser("reproduce", help="reproduce a case study of the paper (figures and tables)")
    rep.add_argument("case", choices=["case1"], help="which case study")
    rep.add_argument("--runs", type=_positive_int, default=200, help="Monte Carlo runs (default 200)")
    rep.add_argument("--seed", type=_nonneg_int, default=0, help="seed; run i uses default_rng([seed, i])")
    rep.add_argument("--out", default=None, help="output folder (default results/CASE)")
    rep.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
    rep.set_defaults(func=_cmd_reproduce)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ffid`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.WARNING if args.quiet else (logging.DEBUG if args.verbose else logging.INFO)
    logging.basicConfig(level=level, format="ffid: %(message)s", stream=sys.stderr)
    func: Callable[[argparse.Namespace], int] | None = getattr(args, "func", None)
    if func is None:
        parser.print_help(sys.stderr)
        return 2
    try:
        return func(args)
    except (ValidationError, TypeError, FileNotFoundError, PermissionError) as exc:
        if args.verbose:
            raise
        sys.stderr.write(f"ffid: error: {exc}\n")
        return 2
    except Exception as exc:  # noqa: BLE001 - the CLI's last line of defence
        if args.verbose:
            raise
        sys.stderr.write(f"ffid: internal error: {type(exc).__name__}: {exc} (run with -v for a traceback)\n")
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
