"""The ``ffid`` command line: a thin layer over the public API.

Results go to stdout as JSON; progress and logs go to stderr. Exit status 0 on
success, 2 for bad input (a one-line message naming the problem, including an
output that cannot be written: checked before the work starts), 1 for a
failure inside ffid; ``-v`` adds tracebacks. Ctrl-C gives 130, SIGTERM and
SIGHUP 128 + the signal number; none of them leaves a temporary file.

Commands::

    ffid fit DATA... --measured-output COL --reference COL --n-ac N --n-c N [kernel options] [--out MODEL.json] [--plot FIG]
             [--validate FILE [--validate-plot FIG]]
    ffid apply MODEL.json REFERENCE [--column C] [--out FF.csv] [--band [K]]
    ffid show MODEL.json [--plot FIG]
    ffid report DATA... --measured-output COL --reference COL --n-ac N --n-c N [kernel options] [--validate FILE] --out REPORT.html
    ffid reproduce case1 [--runs R] [--seed S] [--out DIR [--force]] [--jobs J | --scheduler ADDRESS] [--quick]
    ffid reproduce case2 [--seed S] [--out DIR [--force]]
    ffid reproduce mimo [--seed S] [--out DIR [--force]]

``--u`` and ``--y`` are the older spellings of ``--measured-output`` and ``--reference``.
Several columns, separated by commas (``--u a,b --y c,d``), fit a model of several inputs and
outputs (docs/mimo.md); ``apply``, ``show`` and ``report`` take such models too.

Nothing heavy (numpy, scipy, matplotlib) is imported at the top of this
module, so that ``ffid --version`` and argument errors answer fast; each
command imports what it needs.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import math
import os
import re
import shlex
import stat
import signal
import sys
import threading
import warnings
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

from ffid._version import __version__

log = logging.getLogger("ffid")

#: Figure formats accepted by --plot (matplotlib renders them without extra packages).
_FIGURE_SUFFIXES = (".png", ".pdf", ".svg")
_KERNELS = ("none", "obf", "tc", "dc", "ss", "auto")


class _BadInput(ValueError):
    """Bad input found by the CLI itself (converted to exit status 2)."""


def _emit(obj: Any) -> None:
    json.dump(obj, sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")


# ------------------------------------------------------------- argument types


def _int_at_least(low: int, what: str, words: tuple[str, ...] = ()) -> Callable[[str], int | str]:
    """A parser of integers ``>= low`` (or one of `words`, returned as given)."""
    def parse(text: str) -> int | str:
        if text in words:
            return text
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {what}; got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be {what}; got {text!r}")
        return value

    return parse


_positive_int = _int_at_least(1, "a positive integer")
_nonneg_int = _int_at_least(0, "a non-negative integer")
_folds = _int_at_least(2, "an integer >= 2")
_period = _int_at_least(1, "a positive integer (samples) or 'auto'", words=("auto",))


def _float_in(low: float, high: float, what: str) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {what}; got {text!r}") from None
        if not (math.isfinite(value) and low < value < high):
            raise argparse.ArgumentTypeError(f"must be {what}; got {text!r}")
        return value

    return parse


_positive_float = _float_in(0.0, math.inf, "a positive finite number")


def _noise_variance(text: str) -> float | str:
    if text in ("auto", "estimate", "tune", "periods"):
        return text
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be 'auto', 'estimate', 'tune', 'periods' or a positive number; got {text!r}")
    return value


def _parse_poles(text: str) -> tuple[list[complex], str | None]:
    """Poles from ``"p1, p2, ..."`` (Python complex literals) or ``"@FILE"``; returns (poles, file)."""
    source = None
    if text.startswith("@"):
        source = text[1:]
        try:
            raw = Path(source).read_text(encoding="utf-8")
        except FileNotFoundError:
            raise _BadInput(f"--poles: pole file {source!r} does not exist") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise _BadInput(f"--poles: cannot read pole file {source!r}: {exc}") from None
        lines = [line.split("#", 1)[0] for line in raw.splitlines()]
        tokens = [t for line in lines for t in line.split(",")]
        where = f"pole file {source!r} item"
    else:
        tokens = text.split(",")
        where = "item"
    poles = []
    for i, token in enumerate(tokens):
        item = "".join(token.split())
        if not item:
            if source is not None:
                continue
            raise _BadInput(f"--poles: item {i + 1} is empty; give comma-separated complex numbers like 0.895+0.285j")
        try:
            poles.append(complex(item.replace("i", "j") if item.endswith("i") else item))
        except ValueError:
            raise _BadInput(
                f"--poles: {where} {i + 1} {item!r} is not a complex number in Python notation "
                "(like 0.895+0.285j)"
            ) from None
    if not poles:
        raise _BadInput(f"--poles: {where.removesuffix(' item')} gives no poles")
    return poles, source


# ---------------------------------------------------------------- shared work


def _check_output(path: str | None, option: str, inputs: Sequence[str], suffixes: Sequence[str] | None = None) -> None:
    """Refuse an unusable output of `option` before any work (one line naming the option).

    Checks the suffix, that the output is no input and no directory, and that it
    can be written (:func:`ffid.io.atomic.check_output_path`: its folder exists or
    can be created, and may be written in).
    """
    if path is None:
        return
    if suffixes is not None and Path(path).suffix.lower() not in suffixes:
        raise _BadInput(
            f"{option}: unsupported file type {Path(path).suffix or '(none)'!r} for {path!r}; "
            f"use {', '.join(suffixes)}"
        )
    target = Path(path)
    for item in inputs:
        p = Path(item)
        if p.exists() and p.resolve() == target.resolve():
            raise _BadInput(f"{option}: output {path!r} is also an input file; refusing to overwrite it")
    if target.is_dir():
        raise _BadInput(f"{option}: output {path!r} is a directory")
    from ffid.io.atomic import check_output_path
    from ffid.util.validation import ValidationError

    try:
        check_output_path(target, inputs=inputs)
    except (ValidationError, OSError) as exc:
        raise _BadInput(f"{option}: {exc}") from None


def _check_output_folder(folder: Path, names: Sequence[str], force: bool) -> None:
    """Refuse an output folder of ``reproduce`` (or a file in it) that cannot be written, before the run.

    A folder that holds results of an earlier run (any of `names`) is refused
    unless `force`: they would be replaced.
    """
    if os.path.lexists(folder) and not folder.is_dir():
        raise _BadInput(f"--out: {str(folder)!r} is not a folder; reproduce writes {len(names)} files in it")
    for name in names:
        _check_output(str(folder / name), "--out", ())
    earlier = [name for name in names if os.path.lexists(folder / name)]
    if earlier and not force:
        shown = ", ".join(earlier[:3]) + (", ..." if len(earlier) > 3 else "")
        raise _BadInput(f"--out: {str(folder)!r} holds the results of an earlier run ({shown}); give --force to "
                        "replace them, or another --out folder")
    if earlier:
        log.info("replacing the earlier results in %s (--force)", folder)


def _distinct_outputs(*pairs: tuple[str, str | None]) -> None:
    """Refuse two outputs that are one file (two outputs to one character device, like /dev/null, are fine)."""
    seen: dict[Path, str] = {}
    for option, path in pairs:
        if path is None:
            continue
        try:
            if stat.S_ISCHR(os.stat(path).st_mode):
                continue
        except OSError:
            pass
        key = Path(path).resolve()
        if key in seen:
            raise _BadInput(f"{option}: output {path!r} is the same file as {seen[key]}")
        seen[key] = option


def _build_kernel(args: argparse.Namespace) -> Any:
    """The kernel asked for by --kernel and its options; None for least squares."""
    from ffid.util.validation import ValidationError, as_poles
    from ffid.kernels import DC, OBF, SS, TC

    kind = args.kernel
    # which kernels each kernel option applies to
    owners = {"--poles": ("obf",), "--n-inf": ("obf",), "--scale": ("obf", "tc", "dc", "ss"),
              "--decay": ("tc", "dc", "ss"), "--corr": ("dc",)}
    for opt, kernels in owners.items():
        if getattr(args, opt[2:].replace("-", "_")) is not None and kind not in kernels:
            raise _BadInput(f"{opt} applies to --kernel {'/'.join(kernels)}; got --kernel {kind}")
    scale = 1.0 if args.scale is None else args.scale
    if args.candidates is not None and kind != "auto":
        raise _BadInput(f"--candidates applies to --kernel auto; got --kernel {kind}")
    if kind == "none":
        return None
    if kind == "auto":
        if args.tune != "none":
            raise _BadInput(f"--kernel auto tunes each candidate by its own criterion; got --tune {args.tune} "
                            "(leave it out)")
        if args.pole_route is not None:
            raise _BadInput("--pole-route applies to --kernel obf --poles auto")
        from ffid.estimation import AUTO

        return AUTO
    if args.pole_route is not None and args.poles != "auto":
        raise _BadInput("--pole-route applies to --kernel obf --poles auto")
    if kind == "obf" and args.poles == "auto":
        for opt in ("--n-inf", "--scale"):
            if getattr(args, opt[2:].replace("-", "_")) is not None:
                raise _BadInput(f"{opt} does not apply to --poles auto: the search chooses it "
                                "(poles, order, n_inf and scale) by marginal likelihood")
        if args.tune in ("gcv", "cv"):
            raise _BadInput(f"--poles auto tunes by marginal likelihood; got --tune {args.tune} "
                            "(give --tune ml or leave it out)")
        from ffid.estimation import AUTO_OBF

        return AUTO_OBF
    if kind == "obf":
        poles: list[complex] = []
        if args.poles is not None:
            poles, _ = _parse_poles(args.poles)
            try:
                poles = list(as_poles(poles, "--poles"))
            except (ValidationError, TypeError) as exc:
                raise _BadInput(str(exc)) from None
        n_inf = 0 if args.n_inf is None else args.n_inf
        if not poles and n_inf == 0:
            raise _BadInput("--kernel obf needs --poles and/or --n-inf >= 1")
        try:
            return OBF(poles, n_inf=n_inf, scale=scale)
        except (ValidationError, TypeError) as exc:
            raise _BadInput(f"--kernel obf: {exc}") from None
    decay = 0.9 if args.decay is None else args.decay
    if kind == "dc":
        return DC(scale=scale, decay=decay, corr=0.5 if args.corr is None else args.corr)
    return (TC if kind == "tc" else SS)(scale=scale, decay=decay)


def _read_records(args: argparse.Namespace, paths: Sequence[str] | None = None) -> tuple[list[Any], list[Any]]:
    """The --u and --y columns of each DATA file (or of `paths`, e.g. the --validate files)."""
    from ffid.io.datafiles import read_columns

    us, ys = [], []
    opt_u, opt_y = _spelled(args, "u"), _spelled(args, "y")
    for path in args.data if paths is None else paths:
        if _same_column(path, args.u, args.y):
            raise _BadInput(
                f"{opt_u} {args.u!r} and {opt_y} {args.y!r} are the same column of {path!r}: the model would be "
                f"the identity; {opt_u} is the model's input (for an inverse model the measured output), "
                f"{opt_y} its output (the reference)"
            )
        u, y = read_columns(path, [args.u, args.y])
        if u.size != y.size:
            raise _BadInput(
                f"{path!r}: {opt_u} {args.u!r} has {u.size} samples but {opt_y} {args.y!r} has {y.size}; "
                "they must have equal lengths"
            )
        minimum = args.n_ac + args.n_c + 1 if args.edges in ("valid", "periodic") else 1
        if u.size < minimum:
            raise _BadInput(
                f"{path!r}: has {u.size} samples; --edges {args.edges} with --n-ac {args.n_ac} --n-c {args.n_c} "
                f"needs at least {minimum}"
            )
        log.debug("read %s: %d samples of %s %r and %s %r", path, u.size, opt_u, args.u, opt_y, args.y)
        us.append(u)
        ys.append(y)
    return us, ys


def _same_column(path: str, a: str, b: str) -> bool:
    """Whether the column specs `a` and `b` name one column of `path` (by name, or a name and its index)."""
    if a.strip() == b.strip():
        return True
    if not (a.strip().isdigit() or b.strip().isdigit()):
        return False  # two different names are two columns (a name twice in a header is refused as ambiguous)
    from ffid.io.datafiles import list_columns

    names = list_columns(path)

    def index(spec: str) -> int | None:
        spec = spec.strip()
        if spec in names:
            return names.index(spec)
        return int(spec) if spec.isdigit() else None

    return index(a) is not None and index(a) == index(b)


def _fit(args: argparse.Namespace) -> tuple[Any, list[Any], list[Any]]:
    """Read the DATA files and fit the model the options ask for."""
    from ffid.estimation import fit_fir
    from ffid.util.validation import ValidationError

    if _is_mimo(args):
        return _fit_mimo(args)
    for option, given in (("--per-pair", args.per_pair), ("--noise-covariance", args.noise_covariance)):
        if given:
            raise _BadInput(f"{option} applies to several --measured-output (--u) or --reference (--y) columns "
                            f"(--u a,b --y c,d); got one of each")
    kernel = _build_kernel(args)
    select = kernel == "auto"  # --kernel auto: the prior chosen by cross-validation
    auto = isinstance(kernel, str) and not select  # --poles auto: tuned by marginal likelihood whatever --tune says
    if args.tune != "none" and kernel is None:
        raise _BadInput(f"--tune {args.tune} needs a kernel (--kernel obf, tc, dc or ss); least squares has no hyperparameters")
    if args.noise_variance == "tune" and args.tune != "ml" and not (auto or select):
        raise _BadInput(f"--noise-variance tune needs --tune ml; got --tune {args.tune}")
    us, ys = _read_records(args)
    kwargs: dict[str, Any] = dict(n_ac=args.n_ac, n_c=args.n_c, kernel=kernel,
                                  noise_variance=args.noise_variance, edges=args.edges)
    if args.period is not None:
        if args.edges != "periodic":
            raise _BadInput(f"--period applies to --edges periodic; got --edges {args.edges}")
        kwargs["period"] = args.period
    elif args.noise_variance == "periods":
        raise _BadInput("--noise-variance periods needs --period (records of several whole periods)")
    if select:
        kwargs.update(n_restarts=args.restarts, rng=args.seed, candidates=args.candidates)
    elif auto:
        kwargs.update(n_restarts=args.restarts, rng=args.seed, pole_route=args.pole_route or "impulse")
    elif args.tune != "none":
        kwargs.update(tune=args.tune, n_restarts=args.restarts, rng=args.seed)
    if args.cv_folds is not None:
        if not select and (args.tune != "cv" or auto):
            raise _BadInput(f"--cv-folds applies to --tune cv or --kernel auto; got --tune {args.tune}")
        kwargs.update(cv_folds=args.cv_folds)
    if not auto and args.tune == "none" and args.restarts:
        raise _BadInput("--restarts applies to --tune ml/gcv/cv; got --tune none")
    many = len(us) > 1
    try:
        result = fit_fir(us if many else us[0], ys if many else ys[0], **kwargs)
    except ValidationError as exc:
        raise _BadInput(f"cannot fit {', '.join(args.data)}: {_cli_message(str(exc))}") from None
    if result.period is not None:
        log.info("averaged over %d periods of %d samples%s", result.n_periods, result.period,
                 " (period found in --u)" if args.period == "auto" else "")
    if result.selection is not None:  # logged after the fit, so that bad input still gives one line on stderr
        for line in str(result.selection).splitlines():
            log.info("%s", line)
    if result.pole_search is not None:
        log.info("found OBF poles from the data: %s", result.pole_search)
    elif args.tune != "none":
        log.info("tuned the kernel by %s (%d start(s), seed %d)", args.tune, args.restarts + 1, args.seed)
    log.info("fitted %d coefficients on %d rows (%s)", result.coef.size, result.n_samples,
             "least squares" if result.kernel is None else result.kernel.name)
    return result, us, ys


def _window_check(result: Any) -> Any:
    """The window check of the fit, as one log line (``-q`` hides it; the JSON summary and the
    report carry it too). Not a warning: a fit on a short window is often what was asked for
    (docs/validation.md)."""
    check = result.window_check()
    log.info("%s", check)
    return check


def _prior_check(result: Any) -> dict[str, Any] | None:
    """What the bands hold and whether the data contradict the prior, as log lines and the
    summary's ``prior_check`` entry (None for least squares; docs/uncertainty.md)."""
    log.info("bands: %s", result.band_method)
    check = result.prior_check(warn=False)
    if check is None:
        return None
    log.info("prior check: %s", check.message())
    return check.to_dict()


def _residual_check(result: Any, us: list[Any], ys: list[Any], validation: Any) -> dict[str, Any]:
    """The whiteness and independence tests of the residuals (on the --validate data when given,
    else on the estimation data), as log lines and the summary's ``residuals`` entry (the tests'
    statistics and verdicts, without the correlation sequences)."""
    where = "estimation data" if validation is None else "validation data"
    vus, vys = (us, ys) if validation is None else (validation[1], validation[2])
    from ffid.util.validation import ValidationError

    try:
        ra = result.residual_analysis(vus, vys)
    except ValidationError as exc:  # e.g. a constant u, or fewer rows than lags: the fit itself stands
        log.info("residuals (%s): no analysis (%s)", where, exc)
        return {"data": where, "skipped": str(exc)}
    for line in ra.summary().splitlines():
        log.info("residuals (%s): %s", where, line)
    out = {k: v for k, v in ra.to_dict().items() if k not in ("autocorrelation", "cross_correlation")}
    return {"data": where, **out}


def _validate(args: argparse.Namespace, result: Any) -> tuple[Any, list[Any], list[Any]] | None:
    """Score the model on the --validate files (same columns as DATA): (score, us, ys), or None."""
    if not args.validate:
        return None
    from ffid.util.validation import ValidationError

    us, ys = _read_records(args, args.validate)
    try:
        score = result.score(us, ys)
    except ValidationError as exc:
        raise _BadInput(f"--validate: cannot score the model on {', '.join(args.validate)}: "
                        f"{_cli_message(str(exc))}") from None
    log.info("validation on %s: %s", ", ".join(args.validate), score)
    return score, us, ys


def _validation_summary(args: argparse.Namespace, validation: tuple[Any, list[Any], list[Any]] | None) -> Any:
    if validation is None:
        return None
    return {"files": list(args.validate), **validation[0].to_dict()}


def _summary_figure(result: Any, std: Any, dt: float | None, title: str) -> Any:
    from ffid.report import summary_figure

    return summary_figure(result, std=std, dt=dt, title=title)


def _command_line(argv: Sequence[str] | None) -> str:
    return shlex.join(["ffid", *(sys.argv[1:] if argv is None else argv)])


# ------------------------------------------------------------------- commands


def _inputs(args: argparse.Namespace) -> list[str]:
    """Every input file of a fit: DATA, --validate files and a pole file."""
    return (list(args.data) + list(args.validate or [])
            + ([args.poles[1:]] if args.poles and args.poles.startswith("@") else []))


def _cmd_fit(args: argparse.Namespace) -> int:
    inputs = _inputs(args)
    _check_output(args.out, "--out", inputs)
    _check_output(args.plot, "--plot", inputs, _FIGURE_SUFFIXES)
    _check_output(args.validate_plot, "--validate-plot", inputs, _FIGURE_SUFFIXES)
    if args.validate_plot and not args.validate:
        raise _BadInput("--validate-plot needs --validate FILE (the data the model is compared on)")
    _distinct_outputs(("--out", args.out), ("--plot", args.plot), ("--validate-plot", args.validate_plot))
    result, us, ys = _fit(args)
    if _is_mimo(args):
        return _fit_mimo_output(args, result, inputs)
    check = _window_check(result)
    validation = _validate(args, result)
    residuals = _residual_check(result, us, ys, validation)
    prior = _prior_check(result)

    from ffid.io.atomic import atomic_savefig
    from ffid.io.modelfile import model_to_dict, save_model
    from ffid.report import model_summary

    if args.plot:
        fig = _summary_figure(result, result.std, args.dt, f"ffid fit: {', '.join(args.data)}")
        atomic_savefig(fig, args.plot, inputs=inputs)
        log.info("wrote %s", args.plot)
    if args.validate_plot and validation is not None:
        from ffid.estimation.validation import compare
        from ffid.plotting import plot_compare

        _, vus, vys = validation
        fig = plot_compare(compare({"model": result}, vus, vys), dt=args.dt)
        fig.axes[0].set_title(f"validation on {args.validate[0]}", fontsize=9)
        atomic_savefig(fig, args.validate_plot, inputs=inputs)
        log.info("wrote %s", args.validate_plot)
    if args.out is None:
        _emit(model_to_dict(result, dt=args.dt, command=args.command_line, include_cov=args.save_cov))
        return 0
    save_model(result, args.out, dt=args.dt, command=args.command_line, include_cov=args.save_cov, inputs=inputs)
    log.info("wrote %s", args.out)
    _emit({"command": "fit", "model": args.out, "plot": args.plot,
           "summary": model_summary(result, dt=args.dt),
           "window_check": check.to_dict(), "residuals": residuals, "prior_check": prior,
           "validation": _validation_summary(args, validation)})
    return 0


def _cmd_apply(args: argparse.Namespace) -> int:
    inputs = [args.model, args.reference]
    _check_output(args.out, "--out", inputs, (".csv", ".npz"))
    from ffid.estimation.results import FIRResult
    from ffid.io.datafiles import list_columns, read_column
    from ffid.signals import apply_fir
    from ffid.io.modelfile import load_model

    model = load_model(args.model)
    if not isinstance(model.result, FIRResult):
        return _apply_mimo(args, model, inputs)
    if args.band is not None and not model.has_cov:
        why = ("it was saved without it; fit again with --save-cov" if model.std is not None
               else "it has no covariance at all (a rank-deficient least-squares fit)")
        raise _BadInput(f"--band needs the model's covariance, and {args.model!r} has none: {why}")
    if args.column is None:
        names = list_columns(args.reference)
        if len(names) != 1:
            shown = ", ".join(repr(n) for n in names[:12])
            raise _BadInput(f"{args.reference!r} has {len(names)} columns ({shown}); choose the reference with --column")
    r = read_column(args.reference, args.column)
    signal = apply_fir(model.result, r)
    t, ff = signal.t, signal.values
    log.info("feedforward: %d samples, t = %d .. %d (%d of pre-actuation)", ff.size, t[0], t[-1], model.result.n_ac)
    info: dict[str, Any] = {
        "command": "apply",
        "model": args.model,
        "reference": args.reference,
        "n_reference": int(r.size),
        "n": int(ff.size),
        "t_first": int(t[0]),
        "t_last": int(t[-1]),
        "preactuation_samples": model.result.n_ac,
        "dt": model.dt,
        "max_abs": float(abs(ff).max()),
    }
    columns: dict[str, Any] = {"t": t}
    if model.dt is not None:
        columns["time"] = signal.time(dt=model.dt)
    columns["ff"] = ff
    if args.band is not None:
        columns["lower"], columns["upper"] = signal.lower(args.band), signal.upper(args.band)
        info.update(band=args.band, max_std=float(signal.std.max()))
    return _write_columns(args, info, columns, inputs)


def _write_columns(args: argparse.Namespace, info: dict[str, Any], columns: dict[str, Any], inputs: list[str]) -> int:
    """The signals of ``ffid apply``: into `info` on stdout without --out, else to the --out file (.csv or .npz)."""
    from ffid.io.datafiles import write_csv

    if args.out is None:
        info.update({k: v.tolist() for k, v in columns.items()})
        _emit(info)
        return 0
    if Path(args.out).suffix.lower() == ".npz":
        import io

        import numpy as np

        from ffid.io.atomic import atomic_write_bytes

        buf = io.BytesIO()
        np.savez(buf, **columns)
        atomic_write_bytes(args.out, buf.getvalue(), inputs=inputs)
    else:
        write_csv(args.out, columns, inputs=inputs)
    log.info("wrote %s", args.out)
    info["out"] = args.out
    _emit(info)
    return 0


def _cmd_show(args: argparse.Namespace) -> int:
    _check_output(args.plot, "--plot", [args.model], _FIGURE_SUFFIXES)
    from ffid.io.modelfile import load_model
    from ffid.report import model_summary

    model = load_model(args.model)
    if model.version == 2:
        return _show_mimo(args, model)
    if args.plot:
        from ffid.io.atomic import atomic_savefig

        if not model.has_cov and model.std is not None:
            log.info("%s has no covariance: the Bode diagram has no band (fit with --save-cov)", args.model)
        fig = _summary_figure(model.result, model.std, model.dt, f"ffid show: {args.model}")
        atomic_savefig(fig, args.plot, inputs=[args.model])
        log.info("wrote %s", args.plot)
    _emit({
        "command": "show",
        "model": args.model,
        "version": model.version,
        "ffid_version": model.ffid_version,
        "produced_by": model.command,
        "has_cov": model.has_cov,
        "tuning": model.tuning,
        "plot": args.plot,
        "summary": model_summary(model.result, std=model.std, dt=model.dt),
    })
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    inputs = _inputs(args)
    _check_output(args.out, "--out", inputs, (".html", ".htm"))
    if _is_mimo(args) and args.feedforward_from is not None:
        raise _BadInput("--feedforward-from applies to one --measured-output (--u) and one --reference (--y) column; "
                        "the report of a model of several axes has no feedforward panel")
    result, us, ys = _fit(args)
    if _is_mimo(args):
        return _report_mimo(args, result, us, ys, inputs)
    check = _window_check(result)
    validation = _validate(args, result)
    residuals = _residual_check(result, us, ys, validation)
    prior = _prior_check(result)
    from ffid.io.datafiles import read_columns
    from ffid.report import fit_report, model_summary, write_report

    ref_col = args.y if args.feedforward_from is None else args.feedforward_from
    reference = ys[0] if ref_col == args.y else read_columns(args.data[0], [ref_col])[0]
    page = fit_report(result, u=us, y=ys, reference=reference, dt=args.dt, sources=args.data,
                      columns=(args.u, args.y), reference_label=_reference_label(args, ref_col),
                      command=args.command_line,
                      validation=None if validation is None else (validation[1], validation[2], args.validate))
    write_report(args.out, page, inputs=inputs)
    log.info("wrote %s", args.out)
    _emit({"command": "report", "out": args.out, "figures": page.count("<img "),
           "summary": model_summary(result, dt=args.dt),
           "window_check": check.to_dict(), "residuals": residuals, "prior_check": prior,
           "validation": _validation_summary(args, validation)})
    return 0


def _reference_label(args: argparse.Namespace, column: str) -> str:
    """What the report's feedforward panel applies F to, and why that column."""
    where = f"column {column!r} of {args.data[0]}"
    if args.feedforward_from is None:
        return (f"{where} (the --reference (--y) column: for an inverse model the reference r the machine "
                "tracked, so the panel shows the feedforward that would have been sent on the identification "
                "task; choose another column with --feedforward-from)")
    return f"{where} (chosen with --feedforward-from)"


def _case1_report(study: Any, out: Path, written: Sequence[Path]) -> Path:
    from ffid.report import Section, html_page, write_report

    figures = [(p.name, p.read_bytes()) for p in written if p.suffix == ".png"]
    rows = [(name, ", ".join(f"{k.replace('_', ' ')} {v:.4g}" for k, v in row.items()))
            for name, row in study.summary().items()]
    s = study.setup
    page = html_page(
        "ffid reproduce case1",
        [Section("Case I (paper section VI-A)",
                 paragraphs=[f"Ts = {s.dt} s, N = {s.n_samples}, n_ac = {s.n_ac}, n_c = {s.n_c}, "
                             f"noise variance {s.noise_variance}; {study.runs} Monte Carlo runs, seed {study.seed}."],
                 table=rows, figures=figures)],
    )
    return write_report(out / "report.html", page)


def _check_scheduler(args: argparse.Namespace) -> None:
    """--scheduler excludes --jobs and needs the dask extra (one-line errors before any run)."""
    if args.jobs != 1:
        raise _BadInput(f"--jobs applies to local worker processes; with --scheduler the cluster's workers "
                        f"run the runs (got --jobs {args.jobs} --scheduler {args.scheduler})")
    from ffid.montecarlo import import_distributed

    try:
        import_distributed()
    except ImportError as exc:
        raise _BadInput(f"--scheduler: {exc}") from None


def _cmd_reproduce(args: argparse.Namespace) -> int:
    # Imported here so that `ffid --version` stays fast.
    from ffid.cases.case1 import CASE1_FILES, default_case1_estimators, run_case1, write_case1

    if args.case == "case1":
        out = Path(args.out or "results/case1")
        _check_output_folder(out, (*CASE1_FILES, "report.html"), args.force)
        if args.scheduler is not None:
            _check_scheduler(args)
        log.info("case1: %d runs, seed %d%s", args.runs, args.seed,
                 "" if args.scheduler is None else f", on the Dask cluster at {args.scheduler}")
        estimators = default_case1_estimators(tuned=not args.quick)
        study = run_case1(runs=args.runs, seed=args.seed, jobs=args.jobs,
                          scheduler=args.scheduler, estimators=estimators)
        written = write_case1(study, out)
        written.append(_case1_report(study, out, written))
        for path in written:
            log.info("wrote %s", path)
        _emit({"case": "case1", "summary": study.summary(), "files": [str(p) for p in written]})
        return 0
    if args.case in ("case2", "mimo"):  # one seeded experiment each
        if args.case == "case2":
            from ffid.cases.case2 import CASE2_FILES as files, run_case2 as run, write_case2 as write
            what = "printer stand-in, docs/printer.md"
        else:
            from ffid.cases.mimo import MIMO_FILES as files, run_mimo as run, write_mimo as write
            what = "the two-axis stand-in, docs/twoaxis.md"
        out = Path(args.out or f"results/{args.case}")
        _check_output_folder(out, files, args.force)
        log.info("%s: seed %d (%s)", args.case, args.seed, what)
        study = run(seed=args.seed)
        written = write(study, out)
        for path in written:
            log.info("wrote %s", path)
        _emit({"case": args.case, "summary": study.summary(), "files": [str(p) for p in written]})
        return 0
    raise _BadInput(f"case must be one of 'case1', 'case2', 'mimo'; got {args.case!r}")  # pragma: no cover


# ------------------------------------------------------------ several axes


def _column_list(spec: str, option: str, path: str) -> list[str]:
    """The columns of a --u/--y/--column value: one, or several separated by commas (unless the
    whole value is one column's name in `path`)."""
    if "," not in spec:
        return [spec]
    from ffid.io.datafiles import list_columns

    if spec in list_columns(path):
        return [spec]
    parts = [part.strip() for part in spec.split(",")]
    if not all(parts):
        raise _BadInput(f"{option}: {spec!r} has an empty column name; give columns separated by commas, like a,b")
    return parts


def _channels(args: argparse.Namespace) -> tuple[list[str], list[str]]:
    """The --u and --y columns (one or several), resolved on the first DATA file."""
    cached = getattr(args, "_channels", None)
    if cached is None:
        first = args.data[0]
        cached = (_column_list(args.u, _spelled(args, "u"), first), _column_list(args.y, _spelled(args, "y"), first))
        args._channels = cached
    return cached


def _is_mimo(args: argparse.Namespace) -> bool:
    """Whether --u or --y names several columns (a model of several inputs or outputs)."""
    ucols, ycols = _channels(args)
    return len(ucols) > 1 or len(ycols) > 1


def _read_channels(args: argparse.Namespace) -> tuple[list[Any], list[Any]]:
    """The --u columns (N, m) and the --y columns (N, p) of each DATA file."""
    import numpy as np

    from ffid.io.datafiles import read_columns

    ucols, ycols = _channels(args)
    opt_u, opt_y = _spelled(args, "u"), _spelled(args, "y")
    us, ys = [], []
    for path in args.data:
        named = [(opt_u, c) for c in ucols] + [(opt_y, c) for c in ycols]
        for a in range(len(named)):
            for b in range(a + 1, len(named)):
                if _same_column(path, named[a][1], named[b][1]):
                    raise _BadInput(f"{named[a][0]} {named[a][1]!r} and {named[b][0]} {named[b][1]!r} are the same "
                                    f"column of {path!r}; every input and output must be a column of its own")
        columns = read_columns(path, [*ucols, *ycols])
        lengths = {c.size for c in columns}
        if len(lengths) > 1:
            shown = ", ".join(f"{o} {c!r} {a.size}" for (o, c), a in zip(named, columns))
            raise _BadInput(f"{path!r}: the columns have different lengths ({shown} samples); they must be equal")
        n = columns[0].size
        minimum = args.n_ac + args.n_c + 1 if args.edges in ("valid", "periodic") else 1
        if n < minimum:
            raise _BadInput(f"{path!r}: has {n} samples; --edges {args.edges} with --n-ac {args.n_ac} --n-c "
                            f"{args.n_c} needs at least {minimum}")
        us.append(np.column_stack(columns[:len(ucols)]))
        ys.append(np.column_stack(columns[len(ucols):]))
        log.debug("read %s: %d samples of %d input and %d output columns", path, n, len(ucols), len(ycols))
    return us, ys


def _single_axis_options(args: argparse.Namespace) -> list[tuple[str, bool]]:
    """The options of one input and one output (refused with several columns), each with whether it was given."""
    return [
        ("--kernel auto", args.kernel == "auto"),
        ("--candidates", args.candidates is not None),
        ("--period", args.period is not None),
        ("--noise-variance periods", args.noise_variance == "periods"),
        ("--tune cv", args.tune == "cv"),
        ("--cv-folds", args.cv_folds is not None),
        ("--pole-route frf", args.pole_route == "frf"),
        ("--validate", bool(args.validate)),
        ("--validate-plot", bool(getattr(args, "validate_plot", None))),
    ]


def _fit_mimo(args: argparse.Namespace) -> tuple[Any, list[Any], list[Any]]:
    """Read the DATA files' columns and fit the model of several inputs and outputs."""
    from ffid.estimation import fit_fir
    from ffid.util.validation import ValidationError

    ucols, ycols = _channels(args)
    for option, given in _single_axis_options(args):
        if given:
            raise _BadInput(f"{option} applies to one --measured-output (--u) and one --reference (--y) column; "
                            f"got {len(ucols)} and {len(ycols)} columns")
    kernel = _build_kernel(args)
    auto = isinstance(kernel, str)  # --poles auto: poles shared by every entry, tuned by marginal likelihood
    if args.tune != "none" and kernel is None:
        raise _BadInput(f"--tune {args.tune} needs a kernel (--kernel obf, tc, dc or ss); least squares has no "
                        "hyperparameters")
    if args.per_pair and kernel is None:
        raise _BadInput("--per-pair needs a kernel (--kernel obf, tc, dc or ss): it gives each pair its own "
                        "hyperparameters")
    if args.noise_variance == "tune" and args.tune != "ml" and not auto:
        raise _BadInput(f"--noise-variance tune needs --tune ml; got --tune {args.tune}")
    if args.noise_covariance == "full" and args.noise_variance != "auto":
        raise _BadInput(f"--noise-variance applies to --noise-covariance diagonal; got --noise-variance "
                        f"{args.noise_variance} with --noise-covariance full (each rotated output's noise variance "
                        "is an eigenvalue of the covariance)")
    if auto and args.restarts:
        raise _BadInput("--restarts applies to --tune ml/gcv; --poles auto with several columns starts once "
                        "from the realised poles")
    if not auto and args.tune == "none" and args.restarts:
        raise _BadInput("--restarts applies to --tune ml/gcv; got --tune none")
    us, ys = _read_channels(args)
    kwargs: dict[str, Any] = dict(n_ac=args.n_ac, n_c=args.n_c, kernel=kernel, noise_variance=args.noise_variance,
                                  edges=args.edges, noise_covariance=args.noise_covariance or "diagonal",
                                  per_pair=args.per_pair)
    if args.tune != "none" and not auto:
        kwargs.update(tune=args.tune, n_restarts=args.restarts, rng=args.seed)
    many = len(us) > 1
    try:
        result = fit_fir(us if many else us[0], ys if many else ys[0], **kwargs)
    except ValidationError as exc:
        raise _BadInput(f"cannot fit {', '.join(args.data)}: {_cli_message(str(exc))}") from None
    if result.pole_search is not None:
        poles = ", ".join(f"{z:.4g}" for z in result.pole_search.poles)
        log.info("found OBF poles shared by every entry: %s (n_inf %d)", poles, result.pole_search.n_inf)
    elif args.tune != "none":
        log.info("tuned each output row by %s (%d start(s), seed %d)", args.tune, args.restarts + 1, args.seed)
    log.info("fitted %d x %d filters of %d coefficients on %d rows (%s, noise covariance %s)",
             result.n_outputs, result.n_inputs, result.lags.size, result.n_samples,
             "least squares" if result.kernel is None else result.kernel.name, result.noise_covariance_method)
    return result, us, ys


def _mimo_figure(result: Any, std: Any, dt: float | None, title: str, labels: Any = (None, None)) -> Any:
    from ffid.plotting import plot_impulse_grid

    return plot_impulse_grid(result, std=std, dt=dt, inputs=labels[0], outputs=labels[1], title=title)


def _fit_mimo_output(args: argparse.Namespace, result: Any, inputs: list[str]) -> int:
    """The files and the JSON of ``ffid fit`` for a model of several axes."""
    from ffid.io.atomic import atomic_savefig
    from ffid.io.modelfile import model_to_dict, save_model
    from ffid.report import mimo_summary

    if args.plot:
        fig = _mimo_figure(result, result.std, args.dt, f"ffid fit: {', '.join(args.data)}", _channels(args))
        atomic_savefig(fig, args.plot, inputs=inputs)
        log.info("wrote %s", args.plot)
    if args.out is None:
        _emit(model_to_dict(result, dt=args.dt, command=args.command_line, include_cov=args.save_cov))
        return 0
    save_model(result, args.out, dt=args.dt, command=args.command_line, include_cov=args.save_cov, inputs=inputs)
    log.info("wrote %s", args.out)
    ucols, ycols = _channels(args)
    _emit({"command": "fit", "model": args.out, "plot": args.plot, "inputs": ucols, "outputs": ycols,
           "summary": mimo_summary(result, dt=args.dt)})
    return 0


def _apply_mimo(args: argparse.Namespace, model: Any, inputs: list[str]) -> int:
    """``ffid apply`` with a model of several axes: one feedforward column per output."""
    import numpy as np

    from ffid.io.datafiles import list_columns, read_columns

    result = model.result
    m, p = result.n_inputs, result.n_outputs
    if args.band is not None and not model.has_cov:
        raise _BadInput(f"--band needs the model's covariance, and {args.model!r} has none: it was saved without "
                        "it; fit again with --save-cov")
    names = list_columns(args.reference)
    if args.column is None:
        if len(names) != m:
            shown = ", ".join(repr(x) for x in names[:12])
            raise _BadInput(f"{args.reference!r} has {len(names)} columns ({shown}) and the model has {m} inputs; "
                            f"choose them with --column C1,C2,...")
        cols = list(names)
    else:
        cols = _column_list(args.column, "--column", args.reference)
        if len(cols) != m:
            raise _BadInput(f"--column: the model {args.model!r} has {m} inputs; got {len(cols)} column(s) "
                            f"{args.column!r}")
    signals = read_columns(args.reference, cols)
    if len({s.size for s in signals}) > 1:
        raise _BadInput(f"{args.reference!r}: the --column columns have different lengths "
                        f"({', '.join(str(s.size) for s in signals)} samples); they must be equal")
    r = np.column_stack(signals)
    from ffid.signals import apply_fir

    signal = apply_fir(result, r)  # every output with its pre-actuation (docs/mimo.md)
    ff = signal.values
    std = signal.std if args.band is not None else None
    t = np.arange(-result.n_ac, r.shape[0] + result.n_c, dtype=np.int64)
    log.info("feedforward: %d samples of %d axes, t = %d .. %d (%d of pre-actuation)", t.size, p, t[0], t[-1],
             result.n_ac)
    info: dict[str, Any] = {
        "command": "apply", "model": args.model, "reference": args.reference, "columns": cols,
        "n_reference": int(r.shape[0]), "n": int(t.size), "n_outputs": p,
        "t_first": int(t[0]), "t_last": int(t[-1]), "preactuation_samples": result.n_ac, "dt": model.dt,
        "max_abs": [float(np.abs(ff[:, i]).max()) for i in range(p)],
    }
    columns: dict[str, Any] = {"t": t}
    if model.dt is not None:
        columns["time"] = t * model.dt
    for i in range(p):
        columns[f"ff{i}"] = ff[:, i]
    if std is not None:
        for i in range(p):
            columns[f"lower{i}"], columns[f"upper{i}"] = ff[:, i] - args.band * std[:, i], ff[:, i] + args.band * std[:, i]
        info.update(band=args.band, max_std=[float(std[:, i].max()) for i in range(p)])
    return _write_columns(args, info, columns, inputs)


def _show_mimo(args: argparse.Namespace, model: Any) -> int:
    from ffid.report import mimo_summary

    if args.plot:
        from ffid.io.atomic import atomic_savefig

        fig = _mimo_figure(model.result, model.std, model.dt, f"ffid show: {args.model}")
        atomic_savefig(fig, args.plot, inputs=[args.model])
        log.info("wrote %s", args.plot)
    _emit({
        "command": "show", "model": args.model, "version": model.version, "ffid_version": model.ffid_version,
        "produced_by": model.command, "has_cov": model.has_cov, "tuning": list(model.tuning),
        "pole_search": model.pole_search, "plot": args.plot,
        "summary": mimo_summary(model.result, std=model.std, dt=model.dt),
    })
    return 0


def _report_mimo(args: argparse.Namespace, result: Any, us: list[Any], ys: list[Any], inputs: list[str]) -> int:
    from ffid.report import mimo_report, mimo_summary, write_report

    page = mimo_report(result, u=us, y=ys, dt=args.dt, sources=args.data, columns=_channels(args),
                       command=args.command_line)
    write_report(args.out, page, inputs=inputs)
    log.info("wrote %s", args.out)
    _emit({"command": "report", "out": args.out, "figures": page.count("<img "),
           "summary": mimo_summary(result, dt=args.dt)})
    return 0


# --------------------------------------------------------------------- parser


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit status 2
        self.exit(2, f"ffid: error: {message}{_hint(message)}\n")


#: Options whose value may start with '-' but is no plain negative number (which argparse takes
#: as a value), with an example.
_DASH_VALUES = {"--poles": "--poles=-0.5,0.3"}


def _hint(message: str) -> str:
    """The hint for an argparse message: a value starting with '-' must be attached with '='."""
    for option, example in _DASH_VALUES.items():
        if message.startswith(f"argument {option}: expected one argument"):
            return f" (a value that starts with '-' must be attached with '=', like {example})"
    if "expected one argument" in message:
        option = message.split(":", 1)[0].removeprefix("argument ").split("/")[0]
        return f" (if the value starts with '-', attach it with '=': {option}=VALUE)"
    return ""


class _Column(argparse.Action):
    """A data column option with two spellings (--measured-output / --u): refuses both at once."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        spelled: dict[str, str] = dict(getattr(namespace, "_spelled", {}))
        if self.dest in spelled and spelled[self.dest] != option_string:
            hint = ("; the column the report computes the feedforward from is --feedforward-from"
                    if self.dest == "y" else "")
            parser.error(f"{spelled[self.dest]} and {option_string} are two spellings of one option; give one{hint}")
        spelled[self.dest] = str(option_string)
        namespace._spelled = spelled
        setattr(namespace, self.dest, values)


def _spelled(args: argparse.Namespace, dest: str) -> str:
    """How the user spelled the column option `dest` ("u" or "y"): --measured-output, --u, ..."""
    return getattr(args, "_spelled", {}).get(dest, f"--{dest}")


def _common(p: argparse.ArgumentParser) -> None:
    """-v and -q after the command as well as before it."""
    p.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
    p.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)


def _fit_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("data", nargs="+", metavar="DATA",
                   help="data files (.csv or .tsv with a header, .dat or .txt: whitespace-separated numbers without "
                        "header as in DaISy, .npz, .mat); several files are several experiments")
    g = p.add_argument_group("data columns", "an inverse model F ~ T^-1 maps the measured output of the closed "
                                             "loop to its reference: r = F(q) y_meas + v")
    g.add_argument("--measured-output", "--u", dest="u", required=True, metavar="COLUMN", action=_Column,
                   help="the measured output of the closed loop: the model's input u; name or 0-based index; "
                        "in a .dat/.txt file col1, col2, ... (1-based, e.g. --measured-output col3 --reference col1)")
    g.add_argument("--reference", "--y", dest="y", required=True, metavar="COLUMN", action=_Column,
                   help="the reference of the closed loop: the model's output y; as --measured-output")
    g.add_argument("--dt", type=_positive_float, default=None, metavar="SECONDS",
                   help="sampling time (stored in the model file; axes in s and Hz)")
    m = p.add_argument_group("model")
    m.add_argument("--n-ac", type=_nonneg_int, required=True, metavar="N", help="anti-causal (preview) lags")
    m.add_argument("--n-c", type=_nonneg_int, required=True, metavar="N", help="strictly causal lags")
    m.add_argument("--kernel", choices=_KERNELS, default="none",
                   help="prior: none (least squares, default), obf (the paper's kernel), tc, dc, ss; "
                        "auto: the candidate prior with the smallest cross-validated prediction error "
                        "(docs/selection.md)")
    m.add_argument("--candidates", default=None, metavar="LIST",
                   help="with --kernel auto: comma-separated candidate names (default all: "
                        "ls,ridge-ml,ridge-gcv,tc-ml,tc-gcv,dc-ml,dc-gcv,obf-auto,obf+ridge-ml,obf+tc-ml)")
    m.add_argument("--poles", default=None, metavar="LIST|@FILE|auto",
                   help="OBF poles by location, comma-separated Python complex numbers with their conjugates "
                        "(0.895+0.285j,0.895-0.285j,1.054+0.153j,1.054-0.153j), or @FILE; "
                        "write --poles=-0.5,... when the first pole is negative; 'auto': find poles, "
                        "order and n_inf from the data, tuned by marginal likelihood (ffid.estimation.polesearch)")
    m.add_argument("--pole-route", choices=("impulse", "frf"), default=None,
                   help="with --poles auto: extract the poles from a pilot two-sided TC estimate (impulse, "
                        "default) or from a Welch frequency response of the data (frf)")
    m.add_argument("--n-inf", type=_nonneg_int, default=None, metavar="K", help="OBF poles at infinity (default 0)")
    m.add_argument("--scale", type=_positive_float, default=None, metavar="X", help="kernel scale (default 1)")
    m.add_argument("--decay", type=_float_in(0.0, 1.0, "a number in (0, 1)"), default=None, metavar="X",
                   help="TC/DC/SS decay rate (default 0.9)")
    m.add_argument("--corr", type=_float_in(-1.0, 1.0, "a number in (-1, 1)"), default=None, metavar="X",
                   help="DC correlation (default 0.5)")
    m.add_argument("--noise-variance", type=_noise_variance, default="auto",
                   metavar="VALUE|auto|estimate|tune|periods",
                   help="noise variance: a number, 'estimate' from least-squares residuals, 'tune' (with "
                        "--tune ml), 'auto' (default): 'estimate' when there are enough spare rows "
                        "(N - n_theta >= max(20, n_theta/2)), else 'tune' with --tune ml; or 'periods': from "
                        "the variation of --y between the periods, divided by their number (with --period)")
    m.add_argument("--tune", choices=("none", "ml", "gcv", "cv"), default="none",
                   help="tune the kernel's hyperparameters by marginal likelihood, GCV or cross-validation "
                        "(default none)")
    m.add_argument("--cv-folds", type=_folds, default=None, metavar="K",
                   help="with --tune cv or --kernel auto: K blocked cross-validation folds (default 5; "
                        "several DATA files without --cv-folds: leave one file out)")
    m.add_argument("--restarts", type=_nonneg_int, default=0, metavar="R", help="extra random starts for --tune")
    m.add_argument("--seed", type=_nonneg_int, default=0, metavar="S", help="seed of the restarts (default 0)")
    m.add_argument("--edges", choices=("zero", "valid", "periodic"), default="zero",
                   help="signals are zero outside the record (default), or only rows inside it are used, "
                        "or each record holds whole periods (circular regressor, no edge transient)")
    m.add_argument("--period", type=_period, default=None, metavar="SAMPLES|auto",
                   help="with --edges periodic: each record holds several periods of this many samples "
                        "('auto': found in --u); they are averaged and the model is fitted on the average")
    x = p.add_argument_group("several axes", "with several --measured-output (--u) or --reference (--y) columns "
                                             "(--u a,b --y c,d; docs/mimo.md)")
    x.add_argument("--per-pair", action="store_true",
                   help="hyperparameters per input-output pair (default: one set per output row)")
    x.add_argument("--noise-covariance", choices=("diagonal", "full"), default=None,
                   help="noise independent across outputs (diagonal, default) or a full covariance estimated "
                        "from the least-squares residuals")
    v = p.add_argument_group("validation")
    v.add_argument("--validate", action="append", default=None, metavar="FILE",
                   help="score the model (fit %%, R^2, RMSE) on this data file, read with the same "
                        "--measured-output and --reference columns; repeat for several records (docs/validation.md)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="ffid", description="Identification for feedforward: non-causal FIR inverse models.")
    parser.add_argument("--version", action="version", version=f"ffid {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log details and show tracebacks")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar or log lines")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    fit = sub.add_parser("fit", help="fit a non-causal FIR model to data files; JSON on stdout",
                         description="Fit y = F(q) u + v on lags -n_ac..n_c. Without --out the model "
                                     "document is printed to stdout; with --out it is written there and "
                                     "a summary is printed.")
    _fit_options(fit)
    o = fit.add_argument_group("output")
    o.add_argument("--out", default=None, metavar="MODEL.json", help="write the model file here")
    o.add_argument("--save-cov", action="store_true", help="also store the full posterior covariance")
    o.add_argument("--plot", default=None, metavar="FIGURE.png", help="impulse response and Bode diagram (.png/.pdf/.svg)")
    o.add_argument("--validate-plot", default=None, metavar="FIGURE.png",
                   help="measured and predicted output on the first --validate file (.png/.pdf/.svg)")
    _common(fit)
    fit.set_defaults(func=_cmd_fit)

    app = sub.add_parser("apply", help="feedforward F(q) r of a model on a reference signal",
                         description="The feedforward signal on the extended time axis t = -n_ac..N-1+n_c "
                                     "(pre-actuation at t < 0). Without --out it is printed as JSON.")
    app.add_argument("model", metavar="MODEL.json")
    app.add_argument("reference", metavar="REFERENCE",
                     help="data file with the reference (.csv, .tsv, .dat, .txt, .npz, .mat)")
    app.add_argument("--column", default=None, metavar="C",
                     help="column of the reference (needed if the file has several); for a model of several "
                          "inputs, its columns separated by commas (C1,C2,...)")
    app.add_argument("--out", default=None, metavar="FF.csv", help="write t[, time], ff[, lower, upper] here (.csv or .npz)")
    app.add_argument("--band", type=_positive_float, nargs="?", const=1.96, default=None, metavar="K",
                     help="also write columns lower and upper, ff -/+ K posterior standard deviations "
                          "(K defaults to 1.96); needs a model saved with --save-cov")
    _common(app)
    app.set_defaults(func=_cmd_apply)

    show = sub.add_parser("show", help="summary of a model file; JSON on stdout")
    show.add_argument("model", metavar="MODEL.json")
    show.add_argument("--plot", default=None, metavar="FIGURE.png",
                      help="impulse response with its band and Bode diagram (band needs --save-cov)")
    _common(show)
    show.set_defaults(func=_cmd_show)

    rpt = sub.add_parser("report", help="fit, then write one self-contained HTML report",
                         description="Fit as `ffid fit` does and write an HTML page with the data, the model, "
                                     "its uncertainty, its frequency response and its feedforward on the reference.")
    _fit_options(rpt)
    rpt.add_argument("--out", required=True, metavar="REPORT.html", help="the HTML file to write")
    rpt.add_argument("--feedforward-from", default=None, metavar="COLUMN",
                     help="column of the first DATA file to compute the feedforward from (default: the "
                          "--reference (--y) column)")
    _common(rpt)
    rpt.set_defaults(func=_cmd_report)

    rep = sub.add_parser("reproduce", help="reproduce a case study of the paper (figures, tables, report.html)")
    rep.add_argument("case", choices=["case1", "case2", "mimo"],
                     help="which case study (case2 and mimo, the two-axis stand-in, are one seeded experiment each; "
                          "--runs, --jobs, --scheduler, --quick apply to case1)")
    rep.add_argument("--runs", type=_positive_int, default=200, help="Monte Carlo runs (default 200)")
    rep.add_argument("--seed", type=_nonneg_int, default=0, help="seed; run i uses default_rng([seed, i])")
    rep.add_argument("--out", default=None, help="output folder (default results/CASE)")
    rep.add_argument("--force", action="store_true",
                     help="replace the results of an earlier run in the --out folder (refused without it)")
    rep.add_argument("--jobs", type=_positive_int, default=1, help="parallel worker processes (default 1)")
    rep.add_argument("--scheduler", default=None, metavar="ADDRESS",
                     help="run the runs on the Dask cluster whose scheduler is at ADDRESS (like "
                          "tcp://127.0.0.1:8786; needs pip install \"ffid[dask]\"); same numbers as --jobs 1")
    rep.add_argument("--quick", action="store_true",
                     help="only LS and the paper's fixed kernel (no tuned kernels): seconds instead of minutes")
    _common(rep)
    rep.set_defaults(func=_cmd_reproduce)
    return parser


def _configure_logging(level: int) -> None:
    """Log lines ``ffid: ...`` on the current stderr (replacing the handler of an earlier call).

    Progress (:mod:`ffid.util.progress`) is a bar redrawn in place when stderr is a
    terminal, and lines with counts, elapsed time and time left when it is not
    (a log file); ``-q`` hides both.
    """
    from ffid.util.progress import LOGGER_NAME, ProgressHandler

    logger = logging.getLogger("ffid")
    for handler in list(logger.handlers):
        if getattr(handler, "_ffid_cli", False):
            logger.removeHandler(handler)
    handler = ProgressHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("ffid: %(message)s"))
    handler._ffid_cli = True  # type: ignore[attr-defined]
    logger.addHandler(handler)
    logger.setLevel(level)
    logger.propagate = False
    # every update of a bar on a terminal (DEBUG records of ffid.progress); lines only in a log
    bar = handler.bar and level <= logging.INFO
    logging.getLogger(LOGGER_NAME).setLevel(logging.DEBUG if bar else logging.NOTSET)


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


#: Python argument names of the library and the options the CLI spells them with.
_OPTIONS = {
    "n_ac": "--n-ac", "n_c": "--n-c", "noise_variance": "--noise-variance", "edges": "--edges",
    "period": "--period", "cv_folds": "--cv-folds", "n_restarts": "--restarts", "rng": "--seed",
    "tune": "--tune", "kernel": "--kernel", "candidates": "--candidates", "pole_route": "--pole-route",
    "n_inf": "--n-inf", "scale": "--scale", "decay": "--decay", "corr": "--corr", "runs": "--runs",
    "jobs": "--jobs", "seed": "--seed", "scheduler": "--scheduler", "dt": "--dt", "poles": "--poles",
}
#: Values that the CLI spells differently (None is "none" for these options).
_VALUES = {("kernel", "obf-auto"): "obf --poles auto", ("kernel", "None"): "none", ("tune", "None"): "none"}
_ASSIGNMENT = re.compile(r"\b(" + "|".join(_OPTIONS) + r")=(\"[^\"]*\"|'[^']*'|[\w.+-]*)")
_LEADING = re.compile(r"(^|: )(" + "|".join(_OPTIONS) + r")(?= must\b)")
_BARE = re.compile(r"(?<![\w'-])(" + "|".join(n for n in _OPTIONS if "_" in n) + r")\b(?!=)")


def _cli_message(text: str) -> str:
    """A library message with the CLI's spellings: ``noise_variance='estimate'`` -> ``--noise-variance estimate``.

    Used on the errors and warnings of a fit (not on those about files, whose
    field names are not options). Messages of the library name Python
    arguments; one that says both ("Python:
    ...; CLI: ...") keeps its CLI part. An argument that is given a value
    (``name=value``) becomes ``--option value``, ``name=None`` becomes "no
    --option" (``--kernel none``, ``--tune none``); a bare argument name with
    an underscore (``n_ac``) becomes its option. Names without an option
    (``N``, ``n_theta``) stay.
    """
    text = re.sub(r"\(Python: [^;()]*; CLI: ([^()]*)\)", r"(\1)", text)
    # "name=value (CLI: --option value)": the CLI spelling alone
    text = re.sub(r"\b\w+=(?:\"[^\"]*\"|'[^']*'|[\w.+-]*) \(CLI: ([^()]*)\)", r"\1", text)
    text = re.sub(r"\(CLI: ([^()]*)\)", r"(\1)", text)

    def assignment(m: re.Match[str]) -> str:
        name, value = m.group(1), m.group(2).strip("'\"")
        value = _VALUES.get((name, value), value)
        if value == "None":
            return f"no {_OPTIONS[name]}"
        return f"{_OPTIONS[name]} {value}" if value else _OPTIONS[name]

    text = _ASSIGNMENT.sub(assignment, text)
    text = _LEADING.sub(lambda m: m.group(1) + _OPTIONS[m.group(2)], text)
    return _BARE.sub(lambda m: _OPTIONS[m.group(1)], text)


class _Terminated(SystemExit):
    """SIGTERM or SIGHUP, turned into an exception by :func:`main` (exit status 128 + signal number).

    Raised in the main thread by the handler of :func:`_signals_as_exceptions`, it
    unwinds the command like ``KeyboardInterrupt`` does, so that a write in
    progress removes its temporary file (:mod:`ffid.io.atomic`).
    """

    def __init__(self, signum: int) -> None:
        super().__init__(128 + signum)
        self.signum = signum


#: The signals that :func:`main` turns into :class:`_Terminated` (SIGINT is KeyboardInterrupt already).
_TERMINATING = tuple(getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name))


@contextlib.contextmanager
def _signals_as_exceptions() -> Iterator[None]:
    """SIGTERM and SIGHUP raise :class:`_Terminated` in the main thread for the duration.

    Installed only in the main thread (elsewhere Python refuses signal
    handlers), and not over a signal that is ignored (``nohup`` ignores SIGHUP).
    The previous handlers are restored on exit. A second signal while the first
    unwinds takes the default action at once; so does a forked child process
    that inherited the handler.
    """
    previous: dict[int, Any] = {}
    if threading.current_thread() is threading.main_thread():
        pid = os.getpid()
        fired: list[int] = []

        def handler(signum: int, frame: Any) -> None:
            if os.getpid() != pid or fired:
                signal.signal(signum, signal.SIG_DFL)
                os.kill(os.getpid(), signum)
                return
            fired.append(signum)
            raise _Terminated(signum)

        for signum in _TERMINATING:
            if signal.getsignal(signum) is not signal.SIG_IGN:
                previous[signum] = signal.signal(signum, handler)
    try:
        yield
    finally:
        for signum, old in previous.items():
            signal.signal(signum, signal.SIG_DFL if old is None else old)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ffid`` console script; returns the exit status.

    Bad input gives 2 and one line on stderr, a failure inside ffid 1, Ctrl-C
    130. While it runs (in the main thread), SIGTERM and SIGHUP stop the command
    the way Ctrl-C does -- a file being written is not left behind half-written
    or as a temporary file -- and give ``128 + signal number`` (143 for SIGTERM,
    129 for SIGHUP) with the line ``ffid: terminated by SIGTERM``; the previous
    signal handlers are restored when it returns.
    """
    with _signals_as_exceptions():
        try:
            return _main(argv)
        except _Terminated as exc:
            sys.stderr.write(f"ffid: terminated by {signal.Signals(exc.signum).name}\n")
            return 128 + exc.signum


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.command_line = _command_line(argv)
    _configure_logging(logging.WARNING if args.quiet else (logging.DEBUG if args.verbose else logging.INFO))
    func: Callable[[argparse.Namespace], int] | None = getattr(args, "func", None)
    if func is None:
        parser.print_help(sys.stderr)
        return 2

    def show_warning(message: Any, category: type, filename: str, lineno: int, file: Any = None, line: Any = None) -> None:
        log.warning("warning: %s", _cli_message(" ".join(str(message).split())))

    from ffid.util.validation import ValidationError

    try:
        with warnings.catch_warnings():
            warnings.showwarning = show_warning  # one line per warning, on stderr
            return func(args)
    except BrokenPipeError:  # stdout closed early (`ffid ... | head`): not an error of ffid
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except (_BadInput, ValidationError, OSError) as exc:  # bad input or an unusable path
        if args.verbose:
            raise
        sys.stderr.write(f"ffid: error: {_one_line(exc)}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("ffid: interrupted\n")
        return 130
    except Exception as exc:  # noqa: BLE001 - the CLI's last line of defence
        if args.verbose:
            raise
        sys.stderr.write(f"ffid: internal error: {type(exc).__name__}: {_one_line(exc)} (run with -v for a traceback)\n")
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
