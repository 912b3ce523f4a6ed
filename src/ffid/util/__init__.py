"""Helpers every layer may import: input validation (:mod:`~ffid.util.validation`) and the
BLAS thread limit of the compressed solvers (:mod:`~ffid.util.blas`). Imports nothing of ffid."""
