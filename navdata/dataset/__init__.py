"""navdata datasets: LeRobot v3 writer/reader, presets, generation, validation.

    >>> from navdata.dataset import generate, load, validate
    >>> generate("corridor-expert-v1", episodes=100, out="out/corridor")
    >>> ds = load("out/corridor"); t = ds.transitions()
    >>> validate("out/corridor")   # [] when intact
"""

from __future__ import annotations

from navdata.dataset.format import (
    CODEBASE_VERSION,
    NAVDATA_FORMAT_VERSION,
    DatasetFormatError,
    Info,
)
from navdata.dataset.generate import generate
from navdata.dataset.presets import Preset, get_preset, presets
from navdata.dataset.reader import Episode, NavDataset, load
from navdata.dataset.validate import validate

__all__ = [
    "CODEBASE_VERSION",
    "NAVDATA_FORMAT_VERSION",
    "DatasetFormatError",
    "Episode",
    "Info",
    "NavDataset",
    "Preset",
    "generate",
    "get_preset",
    "load",
    "presets",
    "validate",
]
