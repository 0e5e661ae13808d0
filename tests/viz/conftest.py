"""Shared fixtures of the viz tests: a tiny smoke dataset and an .rrd reader."""

from __future__ import annotations

import dataclasses
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from navdata.dataset import generate
from navdata.dataset.presets import get_preset

pytest.importorskip("rerun", reason="the viz extra (rerun-sdk) is not installed")


@pytest.fixture(scope="session")
def smoke_ds(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 3-episode smoke-v1 dataset (scripted driver, 40-step episodes). Read-only."""
    out = tmp_path_factory.mktemp("viz-smoke") / "ds"
    preset = dataclasses.replace(get_preset("smoke-v1"), shard_size=3)
    generate(preset, 3, out, workers=1, progress=False)
    return out


class Rrd:
    """The temporal and static chunks of an .rrd file, read with Rerun's own reader."""

    def __init__(self, path: Path) -> None:
        from rerun.chunk import RrdReader

        self.reader = RrdReader(str(path))
        self.temporal: dict[str, list[Any]] = defaultdict(list)
        self.static: dict[str, list[Any]] = defaultdict(list)
        for ch in self.reader.stream().to_chunks():
            target = self.static if ch.is_static else self.temporal
            target[ch.entity_path].append(ch.to_record_batch())

    @property
    def entities(self) -> set[str]:
        return set(self.temporal) | set(self.static)

    def rows(self, entity: str, component: str) -> tuple[np.ndarray, list[Any]]:
        """(frames (R,), values per row) of a temporal component, sorted by frame."""
        frames: list[int] = []
        values: list[Any] = []
        for b in self.temporal[entity]:
            if component not in b.schema.names:
                continue
            frames += b.column("frame").to_pylist()
            values += b.column(component).to_pylist()
        order = np.argsort(frames, kind="stable")
        return np.asarray(frames)[order], [values[i] for i in order]

    def view_origins(self) -> dict[str, str]:
        """The stored blueprint's views: origin -> view class ("2D", "TimeSeries", ...)."""
        out = {}
        for entry in self.reader.blueprints():
            for ch in self.reader.stream(store=entry).to_chunks():
                b = ch.to_record_batch()
                if "ViewBlueprint:space_origin" in b.schema.names:
                    origin = b.column("ViewBlueprint:space_origin")[0].as_py()[0]
                    kind = b.column("ViewBlueprint:class_identifier")[0].as_py()[0]
                    out[origin] = kind
        return out

    def static_values(self, entity: str, component: str) -> list[Any]:
        return [v for b in self.static[entity] if component in b.schema.names
                for v in b.column(component).to_pylist()]


@pytest.fixture()
def read_rrd():
    return Rrd
