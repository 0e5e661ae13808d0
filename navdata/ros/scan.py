"""A `sensor_msgs/LaserScan` of any geometry -> the dataset's scan convention.

The dataset's scan has `LidarConfig.beams` B beams (360), beam k pointing at
k·2π/B counter-clockwise from the robot's heading, ranges in
[range_min, range_max] of the dataset's `LidarConfig`. A ROS scan has N beams at
angle_min + i·angle_increment in the laser frame (counter-clockwise about the
laser's z axis; a negative increment with angle_max < angle_min sweeps clockwise).

Resampling (`ScanGeometry.resample`): every input beam is placed at its angle in
the robot frame (plus the mount yaw `offset`; mirrored with `flipped` for an
upside-down laser) and falls into output bin k, the arc
[k·2π/B − π/B, k·2π/B + π/B). A bin that holds input beams takes their minimum (the
nearest return, as the state's pooling does); an empty bin inside the scanned field
of view takes the nearest input beam (a scan sparser than B); a bin outside the field
of view reads "no return". A scan with exactly B beams starting at 0 maps beam i to
bin i (the exported bags of `navdata export-bag` round-trip exactly).

Ranges, as the simulator reports them (`LidarConfig`): +inf, NaN and 0.0 (the value
drivers such as the TurtleBot3 LDS-01's publish for an invalid beam) and readings above
the message's range_max are "no return" and read the dataset's range_max; −inf and
readings below the message's range_min are "too close" and read the dataset's
range_min (the simulator clips short readings up); the rest is clipped to
[range_min, range_max].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from navdata.sim.config import LidarConfig


class ScanGeometryError(ValueError):
    """A LaserScan whose geometry cannot be resampled (zero beams, bad increment)."""


@dataclass(frozen=True)
class ScanGeometry:
    """The angular layout of one LaserScan stream (hashable: resampling tables are cached)."""

    beams: int
    """N input beams."""
    angle_min: float
    """Angle of beam 0 in the laser frame [rad]."""
    angle_increment: float
    """Angle between beams [rad]; negative: clockwise."""
    offset: float = 0.0
    """Yaw of the laser frame in the robot frame [rad] (the mount)."""
    flipped: bool = False
    """Laser mounted upside down (its angles are mirrored in the robot frame)."""

    @classmethod
    def from_message(cls, msg: object, offset: float = 0.0, flipped: bool = False
                     ) -> ScanGeometry:
        """The geometry of a LaserScan message; raises ScanGeometryError if it has none."""
        n = len(msg.ranges)  # type: ignore[attr-defined]
        a0 = float(msg.angle_min)  # type: ignore[attr-defined]
        a1 = float(msg.angle_max)  # type: ignore[attr-defined]
        inc = float(msg.angle_increment)  # type: ignore[attr-defined]
        check_geometry(n, a0, a1, inc)
        return cls(n, a0, inc, float(offset), bool(flipped))

    def robot_angles(self) -> np.ndarray:
        """(N,) angle of each input beam in the robot frame [rad], CCW from the heading."""
        a = self.angle_min + np.arange(self.beams) * self.angle_increment
        return (-a if self.flipped else a) + self.offset


def check_geometry(n: int, angle_min: float, angle_max: float, inc: float) -> None:
    """Raise ScanGeometryError unless the scan has beams and a usable increment."""
    if n == 0:
        raise ScanGeometryError("scan has zero beams")
    if not all(math.isfinite(x) for x in (angle_min, angle_max, inc)):
        raise ScanGeometryError("scan angles are not finite")
    if n > 1 and inc == 0.0:
        raise ScanGeometryError("scan has angle_increment 0")
    span = angle_max - angle_min
    if n > 1 and abs(span) > abs(inc) / 2 and (span > 0) != (inc > 0):
        raise ScanGeometryError(
            f"scan has a {'negative' if inc < 0 else 'positive'} angle_increment {inc:.6g} "
            f"but angle_max - angle_min = {span:.6g} (the increment must sweep from angle_min "
            "to angle_max)")
    if n > 1 and abs(inc) * (n - 1) > 2 * math.pi + abs(inc):
        raise ScanGeometryError(f"scan of {n} beams at increment {inc:.6g} covers more than 2π")


@dataclass(frozen=True)
class _Table:
    order: np.ndarray
    """Input beams sorted by output bin."""
    starts: np.ndarray
    """reduceat starts of the non-empty bins in `order`."""
    bins: np.ndarray
    """The non-empty bins."""
    fill_bins: np.ndarray
    """Empty bins inside the field of view."""
    fill_from: np.ndarray
    """Their nearest input beam."""


_TABLES: dict[tuple[ScanGeometry, int], _Table] = {}


def _table(geom: ScanGeometry, out_beams: int) -> _Table:
    key = (geom, out_beams)
    tab = _TABLES.get(key)
    if tab is not None:
        return tab
    step = 2 * math.pi / out_beams
    ang = geom.robot_angles()
    bins = np.floor(ang / step + 0.5).astype(np.int64) % out_beams
    order = np.argsort(bins, kind="stable")
    sb = bins[order]
    first = np.flatnonzero(np.concatenate([[True], sb[1:] != sb[:-1]]))
    used = np.zeros(out_beams, bool)
    used[sb[first]] = True
    # empty bins inside the field of view: centre within half an increment of a beam
    centres = np.arange(out_beams) * step
    diff = np.abs((centres[:, None] - ang[None, :] + math.pi) % (2 * math.pi) - math.pi)
    nearest = diff.argmin(axis=1)
    reach = max(abs(geom.angle_increment), step) / 2 + 1e-12 if geom.beams > 1 else step / 2
    fill = ~used & (diff[np.arange(out_beams), nearest] <= reach)
    tab = _Table(order, first, sb[first], np.flatnonzero(fill), nearest[fill])
    if len(_TABLES) > 64:
        _TABLES.clear()
    _TABLES[key] = tab
    return tab


def clean_ranges(ranges: np.ndarray, msg_min: float, msg_max: float,
                 lidar: LidarConfig) -> np.ndarray:
    """(..., N) raw ranges -> float64 ranges as the simulator reports them (module doc)."""
    r = np.asarray(ranges, np.float64)
    lo, hi = float(lidar.range_min), float(lidar.range_max)
    with np.errstate(invalid="ignore"):
        none = np.isnan(r) | (r == 0.0) | (r > msg_max)
        close = ~none & (r < msg_min)
    out = np.clip(np.nan_to_num(r, nan=hi, posinf=hi, neginf=lo), lo, hi)
    out[none] = hi
    out[close] = lo
    return out


def resample(geom: ScanGeometry, ranges: np.ndarray, msg_min: float, msg_max: float,
             lidar: LidarConfig) -> np.ndarray:
    """(S, N) or (N,) raw ranges of scans of one geometry -> (S, B) or (B,) float32 scans
    in the dataset's convention (module doc), B = `lidar.beams`."""
    r = clean_ranges(ranges, msg_min, msg_max, lidar)
    one = r.ndim == 1
    r = r.reshape(-1, geom.beams)
    tab = _table(geom, lidar.beams)
    out = np.full((r.shape[0], lidar.beams), float(lidar.range_max))
    out[:, tab.bins] = np.minimum.reduceat(r[:, tab.order], tab.starts, axis=1)
    out[:, tab.fill_bins] = r[:, tab.fill_from]
    out32 = out.astype(np.float32)
    return out32[0] if one else out32
