"""The render backends the renderer tests run on: torch always, numba where it is installed."""

import importlib.util

import pytest

HAVE_NUMBA = importlib.util.find_spec("numba") is not None
BACKENDS = ["torch", pytest.param("numba", marks=pytest.mark.skipif(not HAVE_NUMBA, reason="numba is not installed"))]
