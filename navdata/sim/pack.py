"""Many compiled worlds in one set of flat arrays, so one numba kernel serves N envs that
all drive in different worlds.

A `WorldPack` is an arena with reference counts: one slot per world content hash, rows
appended to growable flat arrays, per-world offsets in `meta` (columns `M_*` of
`navdata.sim.geometry`), compaction when dead worlds hold most of it. With a lidar range
it also holds the culled lidar's per-cell visit lists (`navdata.sim.visibility`).
"""

from __future__ import annotations

import numpy as np

from navdata.sim.geometry import (
    CULL_MIN_ITEMS,
    M_VCELL_OFF,
    M_VIS_OFF,
    CompiledWorld,
    compile_world,
)
from navdata.sim.visibility import visit_lists
from navdata.worlds.world import World

COMPACT_MIN_ROWS = 100_000
"""A `WorldPack` compacts once dead worlds hold more than this many rows and more than
the live ones (so compaction is amortised O(1) per added row)."""


class _Arena:
    """A growable flat array with append-and-return-offset."""

    def __init__(self, width: int, dtype: type) -> None:
        self.width = width
        self.data = np.zeros((64, width) if width else 64, dtype=dtype)
        self.size = 0

    def append(self, rows: np.ndarray) -> int:
        n = rows.shape[0]
        while self.size + n > self.data.shape[0]:
            grown = np.zeros((2 * self.data.shape[0],) + self.data.shape[1:], self.data.dtype)
            grown[: self.size] = self.data[: self.size]
            self.data = grown
        off = self.size
        self.data[off : off + n] = rows
        self.size += n
        return off

    def view(self) -> np.ndarray:
        return self.data[: max(self.size, 1)]


class WorldPack:
    """Many compiled worlds in one flat structure (see module docstring).

    `acquire(world)` returns a slot index (reference-counted, one slot per content hash);
    `release(slot)` drops a reference. When dead slots hold more than half the arena,
    `compact()` rebuilds it and returns the old -> new slot mapping.

    With `list_range` [m], worlds of at least CULL_MIN_ITEMS items also get the per-cell
    visit lists of the culled lidar for scans of range <= list_range
    (`navdata.sim.visibility.visit_lists`; `vis_arrays()`).
    """

    def __init__(self, list_range: float | None = None) -> None:
        self.list_range = list_range
        self._reset_arenas()

    def _reset_arenas(self) -> None:
        self.seg = _Arena(4, np.float64)
        self.cir = _Arena(3, np.float64)
        self.cell_start = _Arena(0, np.int64)
        self.items = _Arena(0, np.int64)
        self.vis_start = _Arena(0, np.int64)
        self.vis_cells = _Arena(0, np.int32)
        self._meta: list[list[int]] = []
        self._origin: list[tuple[float, float]] = []
        self._worlds: list[CompiledWorld | None] = []
        self._refs: list[int] = []
        self._slot_of: dict[str, int] = {}
        self._dead_rows = 0
        self._live_rows = 0
        self._arrays: tuple[np.ndarray, ...] | None = None
        self._rows_of: list[int] = []

    def acquire(self, world: World) -> int:
        slot = self._slot_of.get(world.content_hash)
        if slot is None:
            slot = self._add(compile_world(world))
        self._refs[slot] += 1
        return slot

    def release(self, slot: int) -> None:
        self._refs[slot] -= 1
        if self._refs[slot] == 0:
            cw = self._worlds[slot]
            assert cw is not None
            del self._slot_of[cw.content_hash]
            self._worlds[slot] = None
            self._dead_rows += self._rows_of[slot]
            self._live_rows -= self._rows_of[slot]

    def _add(self, cw: CompiledWorld) -> int:
        meta = [
            self.seg.append(cw.segments), cw.segments.shape[0],
            self.cir.append(cw.circles), cw.circles.shape[0],
            cw.shape[0], cw.shape[1],
            self.cell_start.append(cw.cell_start), self.items.append(cw.items), -1, -1,
        ]
        rows = _rows(cw)
        if self.list_range is not None and \
                cw.segments.shape[0] + cw.circles.shape[0] >= CULL_MIN_ITEMS:
            lists = visit_lists(cw, self.list_range)
            if lists is not None:
                meta[M_VIS_OFF] = self.vis_start.append(lists[0])
                meta[M_VCELL_OFF] = self.vis_cells.append(lists[1])
                rows += lists[0].shape[0] + lists[1].shape[0] // 2
        self._meta.append(meta)
        self._origin.append((float(cw.origin[0]), float(cw.origin[1])))
        self._worlds.append(cw)
        self._refs.append(0)
        self._rows_of.append(rows)
        self._slot_of[cw.content_hash] = len(self._worlds) - 1
        self._live_rows += rows
        self._arrays = None
        return len(self._worlds) - 1

    def needs_compaction(self) -> bool:
        return self._dead_rows > max(self._live_rows, COMPACT_MIN_ROWS)

    def compact(self) -> np.ndarray:
        """Drop dead slots; return int64 mapping old slot -> new slot (-1 for dead)."""
        old_worlds, old_refs = self._worlds, self._refs
        self._reset_arenas()
        mapping = np.full(len(old_worlds), -1, np.int64)
        for i, cw in enumerate(old_worlds):
            if cw is not None:
                mapping[i] = self._add(cw)
                self._refs[mapping[i]] = old_refs[i]
        return mapping

    @property
    def n_slots(self) -> int:
        """Slots in the arena, live or dead."""
        return len(self._worlds)

    def world(self, slot: int) -> CompiledWorld:
        cw = self._worlds[slot]
        if cw is None:
            raise KeyError(f"world slot {slot} is not live")
        return cw

    def arrays(self) -> tuple[np.ndarray, ...]:
        """(segments, circles, cell_start, items, meta (W, 10) int64, origin (W, 2)) for
        kernels."""
        if self._arrays is None:
            meta = np.array(self._meta, np.int64).reshape(-1, 10)
            origin = np.array(self._origin, np.float64).reshape(-1, 2)
            self._arrays = (self.seg.view(), self.cir.view(), self.cell_start.view(),
                            self.items.view(), meta, origin)
        return self._arrays

    def vis_arrays(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(visit-list starts int64, visit-list cells int32, their range [m], 0.0 when the
        pack builds no lists) for `navdata.sim.lidar.scan_env_culled`."""
        return (self.vis_start.view(), self.vis_cells.view(),
                0.0 if self.list_range is None else float(self.list_range))


def _rows(cw: CompiledWorld) -> int:
    return cw.segments.shape[0] + cw.circles.shape[0] + cw.items.shape[0] + cw.cell_start.shape[0]
