"""Feedforward: applying a non-causal filter, model-based inverses, the closed loop.

* :func:`apply_fir`, :class:`FeedforwardSignal` -- a non-causal FIR applied to a reference,
  with its pre-actuation and its standard deviation (:func:`convolution_std`; defined in
  :mod:`ffid.signals`, re-exported here);
* :mod:`~ffid.feedforward.inversion` -- exact stable inversion and ZPETC, the model-based
  references an estimated filter is compared against (for square MIMO systems too);
* :mod:`~ffid.feedforward.loop` -- closed-loop simulation with serial feedforward, closed-loop
  experiments and the backward regression on their data.

May import everything below it: :mod:`ffid.util`, :mod:`ffid.systems`, :mod:`ffid.signals`,
:mod:`ffid.regression`, :mod:`ffid.kernels`, :mod:`ffid.estimation`.
"""

from ffid.feedforward.inversion import (
    ZPETC,
    MIMOStableInverse,
    StableInverse,
    inverse_fir_from_frf,
    mimo_stable_inverse,
    relative_degree,
    stable_inverse,
    zpetc,
)
from ffid.feedforward.loop import (
    ClosedLoop,
    ClosedLoopExperiment,
    ClosedLoopNoiseWarning,
    MIMOClosedLoop,
    MIMOTrackingResult,
    TrackingResult,
    UnstableLoopError,
    closed_loop,
    closed_loop_experiment,
    fit_inverse_model,
    mimo_closed_loop,
    simulate,
    tracking_measures,
)
from ffid.signals import FeedforwardSignal, NonCausalFilter, apply_fir, as_fir, as_mimo_fir, convolution_std

__all__ = [
    "apply_fir",
    "as_fir",
    "as_mimo_fir",
    "convolution_std",
    "FeedforwardSignal",
    "NonCausalFilter",
    "StableInverse",
    "ZPETC",
    "stable_inverse",
    "zpetc",
    "relative_degree",
    "MIMOStableInverse",
    "mimo_stable_inverse",
    "inverse_fir_from_frf",
    "ClosedLoop",
    "ClosedLoopExperiment",
    "ClosedLoopNoiseWarning",
    "TrackingResult",
    "UnstableLoopError",
    "closed_loop",
    "closed_loop_experiment",
    "fit_inverse_model",
    "mimo_closed_loop",
    "simulate",
    "tracking_measures",
]
