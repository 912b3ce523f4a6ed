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

__all__ = ["Records", "as_records"]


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
