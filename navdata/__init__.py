"""navdata: datasets, a batched simulator and a benchmark for mapless 2D-laser navigation."""

__version__ = "0.1.0"

import os as _os

# numba vectorises math.sin & co. with Intel's SVML when icc_rt is installed: per-CPU
# bits, which exact generation rules out (docs/datasets.md). Only if numba is not loaded yet.
_os.environ.setdefault("NUMBA_DISABLE_INTEL_SVML", "1")

from navdata import envs as _envs  # noqa: E402,F401  (registers the gymnasium environments)
