"""The `World`: plain 2D geometry plus metadata, with an exact JSON round trip.

A world is what the robot drives in. It knows nothing about robots: it is line
segments (walls, box sides), circles (cylinders, table legs) and a bounding box,
all in metres, plus the metadata that says how it was made (family, seed,
generator version, generator parameters). Everything else (occupancy grids,
reachable free space, start/goal tasks) is derived from it.

The on-disk form is JSON (`WORLD_FORMAT_VERSION`). Floats are written with
`repr` precision so the round trip is exact, and a sha256 `content_hash` over the
canonical JSON of the content is stored beside it and verified on read.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import stat
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

WORLD_FORMAT_VERSION = "navdata.world/1"

MAX_WORLD_FILE_BYTES = 64 * 2**20
"""Largest world file `World.load` reads [bytes] (64 MiB; the generated worlds are
10-500 kB, a world traced from a large building map a few MB)."""


class WorldFileError(ValueError):
    """A world file or JSON document that cannot be read (one-line message)."""


def _freeze_params(params: Mapping[str, Any] | None) -> dict[str, Any]:
    # Round-trip through JSON so params are guaranteed JSON-able and canonical.
    try:
        return json.loads(json.dumps(dict(params or {}), sort_keys=True, allow_nan=False))
    except (TypeError, ValueError) as e:
        raise ValueError(f"world params must be JSON-serialisable: {e}") from None


@dataclass(frozen=True, eq=False)
class World:
    """A 2D floor plan.

    Attributes:
        family: generator family name (`corridor`, `house`, `office`, `maze`,
            `custom`, `rosmap`, ...).
        seed: generator seed (non-negative int); -1 for hand-made worlds.
        generator_version: version string of the generator that made it.
        params: generator parameters (JSON-able), recorded for provenance.
        bounds: (xmin, ymin, xmax, ymax) [m]; all geometry lies inside.
        segments: (S, 4) float64, rows (x0, y0, x1, y1) [m]; zero-thickness walls.
        circles: (C, 3) float64, rows (cx, cy, r) [m]; solid discs.
        name: optional human-readable name.
    """

    family: str
    seed: int
    generator_version: str
    bounds: tuple[float, float, float, float]
    segments: np.ndarray
    circles: np.ndarray
    params: dict[str, Any] = field(default_factory=dict)
    name: str = ""

    def __post_init__(self) -> None:
        seg = np.ascontiguousarray(np.asarray(self.segments, dtype=np.float64).reshape(-1, 4))
        cir = np.ascontiguousarray(np.asarray(self.circles, dtype=np.float64).reshape(-1, 3))
        if not (np.isfinite(seg).all() and np.isfinite(cir).all()):
            raise ValueError("world geometry contains NaN or Inf")
        if (cir[:, 2] <= 0).any():
            raise ValueError("world circles must have positive radius")
        b = tuple(float(x) for x in self.bounds)
        if len(b) != 4 or not all(math.isfinite(x) for x in b) or b[2] <= b[0] or b[3] <= b[1]:
            raise ValueError(f"world bounds must be finite (xmin, ymin, xmax, ymax), got {b}")
        seg.setflags(write=False)
        cir.setflags(write=False)
        object.__setattr__(self, "segments", seg)
        object.__setattr__(self, "circles", cir)
        object.__setattr__(self, "bounds", b)
        object.__setattr__(self, "params", _freeze_params(self.params))
        object.__setattr__(self, "seed", int(self.seed))

    # --- identity -------------------------------------------------------------------------

    def content(self) -> dict[str, Any]:
        """The canonical JSON-able content (everything but the hash)."""
        return {
            "format": WORLD_FORMAT_VERSION,
            "family": self.family,
            "seed": self.seed,
            "generator_version": self.generator_version,
            "name": self.name,
            "params": self.params,
            "bounds": list(self.bounds),
            "segments": self.segments.tolist(),
            "circles": self.circles.tolist(),
        }

    @property
    def content_hash(self) -> str:
        """sha256 hex digest of the canonical content JSON."""
        cached = self.__dict__.get("_hash")
        if cached is None:
            cached = hashlib.sha256(_canonical(self.content()).encode()).hexdigest()
            object.__setattr__(self, "_hash", cached)
        return cached

    def __eq__(self, other: object) -> bool:
        return isinstance(other, World) and other.content_hash == self.content_hash

    def __hash__(self) -> int:
        return hash(self.content_hash)

    def __repr__(self) -> str:
        return (
            f"World(family={self.family!r}, seed={self.seed}, version={self.generator_version!r}, "
            f"bounds={self.bounds}, segments={self.segments.shape}, circles={self.circles.shape}, "
            f"hash={self.content_hash[:12]})"
        )

    @property
    def size(self) -> tuple[float, float]:
        """(width, height) of the bounds [m]."""
        return self.bounds[2] - self.bounds[0], self.bounds[3] - self.bounds[1]

    # --- serialisation --------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        d = self.content()
        d["content_hash"] = self.content_hash
        return d

    def to_json(self) -> str:
        return _canonical(self.to_dict())

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], *, verify: bool = True) -> World:
        if not isinstance(d, Mapping):
            raise WorldFileError("world document is not a JSON object")
        fmt = d.get("format")
        if fmt != WORLD_FORMAT_VERSION:
            raise WorldFileError(
                f"unsupported world format {fmt!r} (expected {WORLD_FORMAT_VERSION})"
            )
        try:
            w = cls(
                family=str(d["family"]),
                seed=int(d["seed"]),
                generator_version=str(d["generator_version"]),
                name=str(d.get("name", "")),
                params=d.get("params", {}),
                bounds=tuple(d["bounds"]),
                segments=np.asarray(d["segments"], dtype=np.float64).reshape(-1, 4),
                circles=np.asarray(d["circles"], dtype=np.float64).reshape(-1, 3),
            )
        except KeyError as e:
            raise WorldFileError(f"world document is missing field {e.args[0]!r}") from None
        except (TypeError, ValueError) as e:
            raise WorldFileError(f"world document has invalid geometry: {e}") from None
        if verify:
            stored = d.get("content_hash")
            if stored is None:
                raise WorldFileError("world document has no content_hash")
            if stored != w.content_hash:
                raise WorldFileError(
                    f"world content_hash mismatch: file says {str(stored)[:12]}…, "
                    f"content hashes to {w.content_hash[:12]}… (file modified or corrupt)"
                )
        return w

    @classmethod
    def from_json(cls, text: str, *, verify: bool = True) -> World:
        try:
            d = json.loads(text)
        except json.JSONDecodeError as e:
            raise WorldFileError(
                f"world file is not valid JSON ({e.msg} at line {e.lineno})"
            ) from None
        return cls.from_dict(d, verify=verify)

    def save(self, path: str | Path) -> Path:
        """Write atomically (temp file + rename) and return the path; on failure the temp
        file is removed and nothing is left behind."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        try:
            tmp.write_text(self.to_json())
            tmp.replace(path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        return path

    @classmethod
    def load(cls, path: str | Path, *, verify: bool = True) -> World:
        """Read a world file: a regular file of at most `MAX_WORLD_FILE_BYTES`, else a
        one-line `WorldFileError` (devices, FIFOs and directories are refused unread)."""
        path = Path(path)
        try:
            text = _read_bounded(path, MAX_WORLD_FILE_BYTES)
        except FileNotFoundError:
            raise WorldFileError(f"world file not found: {path}") from None
        except (OSError, UnicodeDecodeError) as e:
            raise WorldFileError(f"cannot read world file {path}: {e}") from None
        try:
            return cls.from_json(text, verify=verify)
        except WorldFileError as e:
            raise WorldFileError(f"{path}: {e}") from None


def _read_bounded(path: Path, limit: int) -> str:
    """UTF-8 text of the regular file `path`, refusing other file kinds and files larger
    than `limit` [bytes] (checked on the open descriptor, and again while reading)."""
    if path.exists() and not path.is_file():
        raise WorldFileError(f"world file {path} is not a regular file")
    with path.open("rb") as f:
        if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
            raise WorldFileError(f"world file {path} is not a regular file")
        data = f.read(limit + 1)
    if len(data) > limit:
        raise WorldFileError(f"world file {path} is larger than {limit // 2**20} MiB")
    return data.decode("utf-8")


def _canonical(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)
