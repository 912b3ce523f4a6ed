"""Helpers every layer may import: input validation (:mod:`~ffid.util.validation`), scratch
arrays reused across evaluations (:mod:`~ffid.util.workspace`), blocked matrix chores
(:mod:`~ffid.util.inplace`) and the
BLAS threads per operation (:mod:`~ffid.util.blas`, docs/threads.md). Imports nothing of ffid."""
