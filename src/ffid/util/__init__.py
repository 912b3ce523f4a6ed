"""Helpers every layer may import: input validation (:mod:`~ffid.util.validation`) and the
BLAS threads per operation (:mod:`~ffid.util.blas`, docs/threads.md). Imports nothing of ffid."""
