"""navdata: datasets, a batched simulator and a benchmark for mapless 2D-laser navigation."""

__version__ = "0.1.0"

from navdata import envs as _envs  # noqa: E402,F401  (registers the gymnasium environments)
