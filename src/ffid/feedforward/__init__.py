"""Feedforward: applying a non-causal filter, model-based inverses, the closed loop.

* :func:`apply_fir`, :class:`FeedforwardSignal` -- a non-causal FIR applied to a reference,
  with its pre-actuation and its standard deviation (:func:`convolution_std`; defined in
  :mod:`ffid.signals`, re-exported here);
* :mod:`~ffid.feedforward.inversion` -- exact stable inversion and ZPETC, the model-based
  references an estimated filter is compared against;
* :mod:`~ffid.feedforward.loop` -- closed-loop simulation with serial feedforward, closed-loop
  experiments and the backward regression on their data.

May import everything below it: :mod:`ffid.util`, :mod:`ffid.systems`, :mod:`ffid.signals`,
:mod:`ffid.regression`, :mod:`ffid.kernels`, :mod:`ffid.estimation`.
"""

from ffid.feedforward.inversion import ZPETC, StableInverse, relative_degree, stable_inverse, zpetc
from ffid.feedforward.loop import (
    ClosedLoop,
    ClosedLoopExperiment,
    ClosedLoopNoiseWarning,
    TrackingResult,
    UnstableLoopError,
    closed_loop,
    closed_loop_experiment,
    fit_inverse_model,
    simulate,
    tracking_measures,
)
from ffid.signals import FeedforwardSignal, NonCausalFilter, apply_fir, as_fir, convolution_std

__all__ = [
    "apply_fir",
    "as_fir",
    "convolution_std",
    "FeedforwardSignal",
    "NonCausalFilter",
    "StableInverse",
    "ZPETC",
    "stable_inverse",
    "zpetc",
    "relative_degree",
    "ClosedLoop",
    "ClosedLoopExperiment",
    "ClosedLoopNoiseWarning",
    "TrackingResult",
    "UnstableLoopError",
    "closed_loop",
    "closed_loop_experiment",
    "fit_inverse_model",
    "simulate",
    "tracking_measures",
]
