"""Batched exact 2D lidar: numba ray casting over packed worlds, and a brute-force reference.

Beam k of a B-beam scan points at angle k·2π/B counter-clockwise from the robot's
heading and returns the distance to the first segment or circle it hits, clipped to
[range_min, range_max]; a beam that hits nothing within range_max reads range_max.

The fast caster is a per-env angular sweep: for every item of the env's world within
range_max it computes the (small) interval of beam angles the item subtends and
intersects only those beams with it, exactly (the same ray/segment and ray/circle
formulas as the reference, evaluated in the robot frame). A world with S segments
costs O(S + B·depth) per scan, where depth is the number of items a beam crosses.
It also returns the exact clearance (distance from the lidar centre to the nearest
item), which the simulator reports. `scan_reference` is pure numpy: every ray against
every item, no culling, used by the tests.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from navdata.sim.geometry import (
    M_CIR_CNT,
    M_CIR_OFF,
    M_SEG_CNT,
    M_SEG_OFF,
    WorldPack,
    drop_stale_numba_cache,
    point_segment_distance,
)
from navdata.worlds.world import World

drop_stale_numba_cache(__file__, "geometry.py")

_S_EPS = 1e-9
"""Tolerance on the segment parameter, so a ray through a shared corner hits one of the
two segments despite rounding (both the fast and the reference caster use it)."""


def beam_table(beams: int) -> np.ndarray:
    """(2, beams) float64 beam directions in the robot frame: row 0 cos, row 1 sin (rows
    contiguous so the per-segment beam loop vectorises)."""
    ang = np.arange(beams) * (2.0 * np.pi / beams)
    return np.ascontiguousarray(np.stack([np.cos(ang), np.sin(ang)]))


_ATAN_ERR = 5e-4
"""Bound on |fast_atan2 − atan2| [rad] (the polynomial's measured max error is 2.1e-4);
beam intervals are widened by twice it so no beam an item subtends is skipped."""


@numba.njit(cache=True, inline="always")
def fast_atan2(y, x):
    """atan2 to within _ATAN_ERR, used only to pick candidate beams (never for ranges)."""
    ax, ay = abs(x), abs(y)
    mx, mn = max(ax, ay), min(ax, ay)
    if mx == 0.0:
        return 0.0
    a = mn / mx
    s = a * a
    r = ((-0.0464964749 * s + 0.15931422) * s - 0.327622764) * s * a + a
    if ay > ax:
        r = 1.5707963267948966 - r
    if x < 0.0:
        r = 3.141592653589793 - r
    if y < 0.0:
        r = -r
    return r


@numba.njit(cache=True, inline="always")
def _wrap_index(k, beams):
    # Candidate indices come from angles in [-3π/2 - ε, 2π + ε]: one add or subtract wraps
    # them (cheaper than an integer modulo in the innermost loop); the loops are for safety.
    while k < 0:
        k += beams
    while k >= beams:
        k -= beams
    return k


@numba.njit(cache=True, error_model="numpy")
def _segment_run(ax, ay, ex, ey, nt, cosb, sinb, out):
    """Every beam of the (sliced) tables against the robot-frame segment a + s·e.

    Ray k hits where t·u = a + s·e: t = nt / den, s = ns / den with den = u × e,
    nt = a × e (the same for every beam), ns = a × u. The s test is done multiplied by
    den² so only t needs a division; a parallel beam (den = 0) gives t = ±inf or NaN,
    which fails the tests. Written without early exits so LLVM vectorises it.
    """
    for k in range(out.shape[0]):
        ux, uy = cosb[k], sinb[k]
        den = ux * ey - uy * ex
        ns_den = (ax * uy - ay * ux) * den
        d2 = den * den
        t = nt / den
        ok = (t > 0.0) and (ns_den >= -_S_EPS * d2) and (ns_den <= (1.0 + _S_EPS) * d2) \
            and (t < out[k])
        out[k] = t if ok else out[k]


@numba.njit(cache=True, error_model="numpy")
def _sweep_segment(ax, ay, bx, by, cosb, sinb, out):
    """Intersect the beams the robot-frame segment a-b subtends with it (min into out)."""
    beams = out.shape[0]
    step = 2.0 * math.pi / beams
    a0 = fast_atan2(ay, ax)
    span = fast_atan2(ax * by - ay * bx, ax * bx + ay * by)  # signed angle a -> b
    lo = a0 if span >= 0.0 else a0 + span
    if lo < 0.0:
        lo += 2.0 * math.pi
    k0 = int(math.ceil((lo - 2.0 * _ATAN_ERR) / step))
    k1 = int(math.floor((lo + abs(span) + 2.0 * _ATAN_ERR) / step))
    n = min(k1 - k0 + 1, beams)
    k0 = _wrap_index(k0, beams)
    ex, ey = bx - ax, by - ay
    nt = ax * ey - ay * ex
    hi = min(k0 + n, beams)
    _segment_run(ax, ay, ex, ey, nt, cosb[k0:hi], sinb[k0:hi], out[k0:hi])
    if k0 + n > beams:
        hi = k0 + n - beams
        _segment_run(ax, ay, ex, ey, nt, cosb[:hi], sinb[:hi], out[:hi])


@numba.njit(cache=True, error_model="numpy")
def _sweep_circle(px, py, r, dirs, out):
    """Intersect the beams the robot-frame circle subtends with it (min into out)."""
    beams = dirs.shape[1]
    dd = px * px + py * py
    if dd <= r * r:  # lidar inside the disc: every beam is blocked at once
        for k in range(beams):
            out[k] = 0.0
        return
    step = 2.0 * math.pi / beams
    half = math.asin(r / math.sqrt(dd))
    phi = fast_atan2(py, px)
    k0 = int(math.ceil((phi - half - _ATAN_ERR) / step)) - 1
    k1 = int(math.floor((phi + half + _ATAN_ERR) / step)) + 1
    for kk in range(k0, k1 + 1):
        k = _wrap_index(kk, beams)
        proj = px * dirs[0, k] + py * dirs[1, k]
        disc = r * r - dd + proj * proj
        if proj > 0.0 and disc >= 0.0:
            t = proj - math.sqrt(disc)
            if t < out[k]:
                out[k] = t


@numba.njit(cache=True, error_model="numpy")
def scan_env(seg, cir, meta_row, x, y, th, dirs, range_min, range_max, out):
    """Exact scan of one env into out (B,); return the lidar centre's clearance [m]."""
    c, s = math.cos(th), math.sin(th)
    out[:] = np.inf
    clear = np.inf
    for j in range(meta_row[M_SEG_OFF], meta_row[M_SEG_OFF] + meta_row[M_SEG_CNT]):
        d = point_segment_distance(x, y, seg[j, 0], seg[j, 1], seg[j, 2], seg[j, 3])
        clear = min(clear, d)
        if d >= range_max:
            continue
        dx0, dy0, dx1, dy1 = seg[j, 0] - x, seg[j, 1] - y, seg[j, 2] - x, seg[j, 3] - y
        _sweep_segment(c * dx0 + s * dy0, -s * dx0 + c * dy0,
                       c * dx1 + s * dy1, -s * dx1 + c * dy1, dirs[0], dirs[1], out)
    for j in range(meta_row[M_CIR_OFF], meta_row[M_CIR_OFF] + meta_row[M_CIR_CNT]):
        dx, dy, r = cir[j, 0] - x, cir[j, 1] - y, cir[j, 2]
        d = math.sqrt(dx * dx + dy * dy) - r
        clear = min(clear, d)
        if d >= range_max:
            continue
        _sweep_circle(c * dx + s * dy, -s * dx + c * dy, r, dirs, out)
    for k in range(out.shape[0]):
        out[k] = min(max(out[k], range_min), range_max)
    return clear


@numba.njit(cache=True, parallel=True)
def _scan_batch(seg, cir, meta, env_slot, poses, dirs, range_min, range_max, out, clear):
    for i in numba.prange(poses.shape[0]):
        clear[i] = scan_env(seg, cir, meta[env_slot[i]], poses[i, 0], poses[i, 1], poses[i, 2],
                            dirs, range_min, range_max, out[i])


@numba.njit(cache=True)
def _scan_batch_serial(seg, cir, meta, env_slot, poses, dirs, range_min, range_max, out, clear):
    for i in range(poses.shape[0]):
        clear[i] = scan_env(seg, cir, meta[env_slot[i]], poses[i, 0], poses[i, 1], poses[i, 2],
                            dirs, range_min, range_max, out[i])


def cast_scans(
    worlds: list[World], poses: np.ndarray, beams: int, range_min: float, range_max: float
) -> tuple[np.ndarray, np.ndarray]:
    """Exact scans of N poses, each in its own world.

    Args:
        worlds: N worlds (or one, shared by all poses).
        poses: (N, 3) x [m], y [m], θ [rad].
    Returns:
        ranges (N, beams) float64 [m] and the lidar centre's clearance (N,) [m].
    """
    poses = np.ascontiguousarray(poses, dtype=np.float64).reshape(-1, 3)
    if len(worlds) == 1:
        worlds = list(worlds) * poses.shape[0]
    if len(worlds) != poses.shape[0]:
        raise ValueError(f"cast_scans: {len(worlds)} worlds for {poses.shape[0]} poses")
    pack = WorldPack()
    slots = np.array([pack.acquire(w) for w in worlds], np.int64)
    seg, cir, _, _, meta, _ = pack.arrays()
    out = np.empty((poses.shape[0], beams))
    clear = np.empty(poses.shape[0])
    _scan_batch(seg, cir, meta, slots, poses, beam_table(beams), float(range_min),
                float(range_max), out, clear)
    return out, clear


def scan_reference(
    world: World, poses: np.ndarray, beams: int, range_min: float, range_max: float
) -> np.ndarray:
    """Brute-force exact scans (pure numpy): every ray against every segment and circle.

    Args:
        poses: (N, 3) x [m], y [m], θ [rad].
    Returns:
        (N, beams) float64 ranges [m].
    """
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    items = max(len(world.segments) + len(world.circles), 1)
    chunk = max(1, 2_000_000 // (beams * items))
    if poses.shape[0] > chunk:
        return np.concatenate([
            scan_reference(world, poses[i : i + chunk], beams, range_min, range_max)
            for i in range(0, poses.shape[0], chunk)
        ])
    ang = poses[:, 2:3] + np.arange(beams) * (2.0 * np.pi / beams)  # (N, B)
    ux, uy = np.cos(ang)[..., None], np.sin(ang)[..., None]  # (N, B, 1)
    ox, oy = poses[:, 0, None, None], poses[:, 1, None, None]
    best = np.full(ang.shape, np.inf)
    seg = world.segments
    if len(seg):
        ax, ay = seg[:, 0] - ox, seg[:, 1] - oy  # (N, 1, S)
        ex, ey = seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            den = ux * ey - uy * ex
            t = (ax * ey - ay * ex) / den
            s = (ax * uy - ay * ux) / den
        ok = (den != 0) & (t > 0) & (s >= -_S_EPS) & (s <= 1 + _S_EPS)
        best = np.minimum(best, np.where(ok, t, np.inf).min(axis=2))
    cir = world.circles
    if len(cir):
        px, py, r = cir[:, 0] - ox, cir[:, 1] - oy, cir[:, 2]
        proj = px * ux + py * uy
        disc = r * r - (px * px + py * py) + proj * proj
        inside = (px * px + py * py) <= r * r
        with np.errstate(invalid="ignore"):
            t = np.where(inside, 0.0, proj - np.sqrt(disc))
        ok = inside | ((proj > 0) & (disc >= 0))
        best = np.minimum(best, np.where(ok, t, np.inf).min(axis=2))
    return np.clip(best, range_min, range_max)
