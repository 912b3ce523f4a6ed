"""Input/output records, validated once at the public entry point.

A :class:`Records` holds one or several experiments ``(u_i, y_i)`` as finite,
real, 1-D float64 arrays of pairwise equal lengths. Every public function that
takes signals (``fit_fir``, ``RegressionData.from_signals``,
``regression_statistics``, ``frf_estimate``) builds one with
:meth:`Records.from_signals`; everything below it takes the validated object
and checks nothing again.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ffid.regression.window import EDGES, LagWindow
from ffid.util.validation import ValidationError, as_choice, as_signal, require_memory

__all__ = ["ChannelRecords", "Records", "as_channel_records", "as_records"]


def as_records(x: ArrayLike | Sequence[ArrayLike], name: str) -> list[NDArray[np.float64]]:
    """Interpret `x` as one record (a 1-D array) or several (a list of 1-D arrays)."""
    if isinstance(x, (list, tuple)) and len(x) > 0 and all(np.ndim(r) >= 1 for r in x):
        return [as_signal(r, f"{name}[{i}]") for i, r in enumerate(x)]
    return [as_signal(x, name)]


#: Largest sum of squares of a signal accepted: the Gram matrix, the cross terms and the
#: residual sum of squares are sums of such products and must stay finite in double precision.
_MAX_SUM_OF_SQUARES = float(np.finfo(np.float64).max) / 1e3


def _check_magnitude(records: list[NDArray[np.float64]], name: str) -> None:
    """Refuse signals whose sum of squares overflows double precision (the noise variance would be inf)."""
    peak = max(float(np.max(np.abs(r))) for r in records)
    if peak == 0.0:
        return
    # sum of squares computed scaled, so that the check itself cannot overflow
    log_ss = 2 * np.log10(peak) + np.log10(sum(float(np.sum((r / peak) ** 2)) for r in records))
    if log_ss > np.log10(_MAX_SUM_OF_SQUARES):
        raise ValidationError(
            f"{name} must have a sum of squares below {_MAX_SUM_OF_SQUARES:.3g} (products of the samples "
            f"must not overflow double precision); got 10^{log_ss:.1f} (largest |{name}| = {peak:.3g}); "
            f"rescale the data"
        )


@dataclass(frozen=True)
class Records:
    """Validated records ``(u_i, y_i)``: finite real 1-D float64 arrays, equal lengths pairwise.

    Build with :meth:`from_signals`; the arrays are not copied.
    """

    u: tuple[NDArray[np.float64], ...]
    y: tuple[NDArray[np.float64], ...]

    @classmethod
    def from_signals(cls, u: ArrayLike | Sequence[ArrayLike], y: ArrayLike | Sequence[ArrayLike]) -> "Records":
        """Validate one record (1-D arrays) or several (lists of 1-D arrays)."""
        us, ys = as_records(u, "u"), as_records(y, "y")
        if len(us) != len(ys):
            raise ValidationError(
                f"u and y must hold the same number of records; got {len(us)} and {len(ys)}"
            )
        for i, (ui, yi) in enumerate(zip(us, ys)):
            label = "" if len(us) == 1 else f"[{i}]"
            if ui.size != yi.size:
                raise ValidationError(
                    f"u{label} and y{label} must have equal lengths; got {ui.size} and {yi.size}"
                )
        _check_magnitude(us, "u")
        _check_magnitude(ys, "y")
        return cls(tuple(us), tuple(ys))

    @property
    def n_records(self) -> int:
        return len(self.u)

    @property
    def shortest(self) -> int:
        """Length of the shortest record."""
        return min(x.size for x in self.u)

    def __iter__(self) -> Iterator[tuple[NDArray[np.float64], NDArray[np.float64]]]:
        return iter(zip(self.u, self.y))

    def check_window(self, window: LagWindow, edges: str) -> str:
        """`window` a :class:`LagWindow` and `edges` one of :data:`EDGES` (returned), every record
        long enough for at least one regression row of `window`, and the window small enough for
        the ``(n_theta + 1) x (n_theta + 1)`` factor of ``[Phi y]`` (the smallest matrix every
        estimate forms) to fit in memory."""
        if not isinstance(window, LagWindow):
            raise TypeError(f"window must be a ffid.regression.LagWindow; got {type(window).__name__}")
        edges = as_choice(edges, "edges", EDGES)
        require_memory((window.n_theta + 1, window.n_theta + 1),
                       f"the lag window (n_ac={window.n_ac}, n_c={window.n_c})", "the factor R of [Phi y]")
        minimum = window.min_length(edges)  # type: ignore[arg-type]
        for i, ui in enumerate(self.u):
            label = "" if self.n_records == 1 else f"[{i}]"
            if ui.size < minimum:
                why = " (a period at least as long as the lag window)" if edges == "periodic" else ""
                raise ValidationError(
                    f"u{label} must have at least {minimum} samples for edges={edges!r}{why} with "
                    f"n_ac={window.n_ac}, n_c={window.n_c}; got {ui.size}"
                )
        return edges


def as_channel_records(x: ArrayLike | Sequence[ArrayLike], name: str) -> list[NDArray[np.float64]]:
    """Interpret `x` as one record of shape ``(N,)`` or ``(N, c)``, or a list of them, each
    returned as a finite real float64 array of shape ``(N_i, c)`` (one column per channel,
    the same number of channels in every record)."""
    if isinstance(x, (list, tuple)) and len(x) > 0 and all(np.ndim(r) >= 1 for r in x):
        items, labels = list(x), [f"{name}[{i}]" for i in range(len(x))]
    else:
        items, labels = [x], [name]
    out = []
    for item, label in zip(items, labels):
        arr = getattr(item, "values", item)  # a pandas DataFrame by its values
        arr = np.asarray(arr) if not isinstance(arr, (str, bytes)) else arr
        if isinstance(arr, np.ndarray) and arr.ndim == 2:
            if arr.shape[1] == 0:
                raise ValidationError(f"{label} must have at least one column (channel); got shape {arr.shape}")
            cols = [as_signal(arr[:, j], f"{label}[:, {j}]") for j in range(arr.shape[1])]
            out.append(np.ascontiguousarray(np.stack(cols, axis=1)))
        elif isinstance(arr, np.ndarray) and arr.ndim > 2:
            raise ValidationError(f"{label} must be 1-D (N,) or 2-D (N, channels); got an array of shape {arr.shape}")
        else:
            out.append(as_signal(item, label)[:, None])
    widths = {r.shape[1] for r in out}
    if len(widths) > 1:
        raise ValidationError(
            f"every record of {name} must have the same number of columns (channels); got "
            + ", ".join(str(r.shape[1]) for r in out))
    return out


@dataclass(frozen=True)
class ChannelRecords:
    """Validated records of a system with several inputs and outputs.

    ``u[i]`` has shape ``(N_i, m)`` and ``y[i]`` shape ``(N_i, p)``: finite, real float64,
    equal lengths pairwise, the same ``m`` and ``p`` in every record. Build with
    :meth:`from_signals`; a 1-D signal is one channel.
    """

    u: tuple[NDArray[np.float64], ...]
    y: tuple[NDArray[np.float64], ...]

    @classmethod
    def from_signals(cls, u: ArrayLike | Sequence[ArrayLike], y: ArrayLike | Sequence[ArrayLike]) -> "ChannelRecords":
        """Validate one record (arrays ``(N,)`` or ``(N, channels)``) or several (lists of them)."""
        us, ys = as_channel_records(u, "u"), as_channel_records(y, "y")
        if len(us) != len(ys):
            raise ValidationError(
                f"u and y must hold the same number of records; got {len(us)} and {len(ys)}")
        for i, (ui, yi) in enumerate(zip(us, ys)):
            label = "" if len(us) == 1 else f"[{i}]"
            if ui.shape[0] != yi.shape[0]:
                raise ValidationError(
                    f"u{label} and y{label} must have equal lengths (rows); got {ui.shape[0]} and {yi.shape[0]}")
        for j in range(us[0].shape[1]):
            _check_magnitude([r[:, j] for r in us], f"u[:, {j}]")
        for j in range(ys[0].shape[1]):
            _check_magnitude([r[:, j] for r in ys], f"y[:, {j}]")
        return cls(tuple(us), tuple(ys))

    @property
    def n_inputs(self) -> int:
        return int(self.u[0].shape[1])

    @property
    def n_outputs(self) -> int:
        return int(self.y[0].shape[1])

    @property
    def n_records(self) -> int:
        return len(self.u)

    def __iter__(self) -> Iterator[tuple[NDArray[np.float64], NDArray[np.float64]]]:
        return iter(zip(self.u, self.y))

    def channel(self, j: int, i: int) -> Records:
        """The single-channel records of input `j` and output `i` (views, not copies)."""
        return Records(tuple(np.ascontiguousarray(r[:, j]) for r in self.u),
                       tuple(np.ascontiguousarray(r[:, i]) for r in self.y))

    def check_window(self, window: LagWindow, edges: str) -> str:
        """As :meth:`Records.check_window`, with the factor of ``[Phi_1 ... Phi_m Y]``."""
        edges = self.channel(0, 0).check_window(window, edges)
        size = self.n_inputs * window.n_theta + self.n_outputs
        require_memory((size, size), f"the lag window (n_ac={window.n_ac}, n_c={window.n_c}) with "
                       f"{self.n_inputs} inputs", "the factor R of [Phi Y]")
        return edges
