"""The lag window of a non-causal FIR model and the rows of its regression.

The model is paper eq. (2),

.. math:: F(q, \\theta) = \\sum_{k=-n_{ac}}^{n_c} \\theta_k q^{-k},

so that ``y(t) = sum_k theta_k u(t - k) + v(t)``; see ``docs/conventions.md``
for the lag order, the sign of lags and the edge conventions.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ffid.interop import DelayedSystem, fir_to_control, fir_to_dlti
from ffid.systems import fir_frequency_response
from ffid.util.validation import as_nonneg_int

__all__ = ["LagWindow", "NonCausalFIR", "EDGES", "Edges", "row_times", "n_rows"]

#: The edge conventions, the type of an ``edges`` argument (docs/conventions.md, Edges).
Edges = Literal["zero", "valid", "periodic"]
#: The values of :data:`Edges`.
EDGES: tuple[str, ...] = ("zero", "valid", "periodic")


@dataclass(frozen=True)
class LagWindow:
    """The lag window ``k = -n_ac, ..., n_c`` of a non-causal FIR model.

    Parameters
    ----------
    n_ac : int
        Number of anti-causal (preview) lags, ``k = -n_ac, ..., -1``.
    n_c : int
        Number of strictly causal lags, ``k = 1, ..., n_c``.

    Notes
    -----
    The direct term ``k = 0`` is always part of the window, so
    ``n_theta = n_ac + n_c + 1``. Coefficient vectors are ordered by
    increasing lag.
    """

    n_ac: int
    n_c: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "n_ac", as_nonneg_int(self.n_ac, "n_ac"))
        object.__setattr__(self, "n_c", as_nonneg_int(self.n_c, "n_c"))

    @property
    def n_theta(self) -> int:
        """Number of coefficients, ``n_ac + n_c + 1``."""
        return self.n_ac + self.n_c + 1

    @property
    def lags(self) -> NDArray[np.int64]:
        """The lags ``-n_ac, ..., n_c`` in coefficient order."""
        return np.arange(-self.n_ac, self.n_c + 1, dtype=np.int64)

    @property
    def causal(self) -> NDArray[np.bool_]:
        """Mask of the strictly causal lags ``k >= 1``."""
        return self.lags >= 1

    @property
    def anticausal(self) -> NDArray[np.bool_]:
        """Mask of the lags ``k <= 0`` (preview lags and the direct term)."""
        return self.lags <= 0

    def min_length(self, edges: Edges) -> int:
        """Shortest record for the edge convention: one sample for ``"zero"``; ``n_theta`` for
        ``"valid"`` (one row) and for ``"periodic"`` (a period at least as long as the window, so
        that no two lags fall on the same sample modulo the period)."""
        return 1 if edges == "zero" else self.n_ac + self.n_c + 1



def row_times(n: int, window: LagWindow, edges: Edges) -> NDArray[np.int64]:
    """Sample times of the regression rows of a record of length `n` (paper note 9); every
    sample for ``"zero"`` and ``"periodic"``, ``t = n_c, ..., n-1-n_ac`` for ``"valid"``."""
    if edges in ("zero", "periodic"):
        return np.arange(n, dtype=np.int64)
    return np.arange(window.n_c, n - window.n_ac, dtype=np.int64)


def n_rows(n: int, window: LagWindow, edges: str) -> int:
    """Number of regression rows of a record of length `n`."""
    return n if edges in ("zero", "periodic") else n - window.n_ac - window.n_c


@dataclass(frozen=True)
class NonCausalFIR:
    """Coefficients ``coef`` on the contiguous lags ``lags = -n_ac..n_c``: the data that an
    estimate (:class:`ffid.estimation.FIRResult`) and a model-based inverse
    (:class:`ffid.feedforward.StableInverse`, :class:`ffid.feedforward.ZPETC`) share."""

    lags: NDArray[np.int64]
    coef: NDArray[np.float64]

    @property
    def n_ac(self) -> int:
        return int(-self.lags[0])

    @property
    def n_c(self) -> int:
        return int(self.lags[-1])

    @property
    def window(self) -> LagWindow:
        return LagWindow(self.n_ac, self.n_c)

    def frequency_response(self, w: ArrayLike, *, fs: float | None = None) -> NDArray[np.complex128]:
        """``F(e^{i w}) = sum_k theta_k e^{-i w k}`` (:func:`ffid.systems.fir_frequency_response`).

        Parameters
        ----------
        w : array_like
            Frequencies in rad/sample, or in Hz when `fs` is given.
        fs : float, optional
            Sampling frequency in Hz.
        """
        return fir_frequency_response(self.coef, self.lags, w, fs=fs)

    def to_dlti(self, *, dt: float | None = None, shift: bool = True) -> DelayedSystem:
        """This filter as a :class:`scipy.signal.dlti`, shifted to be causal: ``(system, delay)``.

        The system is ``z^{-n_ac} F(z)`` (a dlti must be proper; ``F`` has
        ``z^{n_ac}``) and ``delay = n_ac``: its output is that of ``F`` delayed by
        ``n_ac`` samples. ``shift=False`` is allowed only for a causal filter
        (``n_ac = 0``). :func:`ffid.interop.fir_to_dlti`; docs/interop.md.
        """
        return fir_to_dlti(self.coef, self.lags, dt=dt, shift=shift)

    def to_control(self, *, dt: float | None = None, shift: bool = True) -> DelayedSystem:
        """As :meth:`to_dlti`, a python-control ``TransferFunction`` (needs ``pip install control``)."""
        return fir_to_control(self.coef, self.lags, dt=dt, shift=shift)
