"""Dataset throughput: writer vs lerobot's own writer, end-to-end generation, transitions().

    .venv/bin/python benchmarks/dataset_throughput.py [--episodes 1024] [--load-frames 1000000]

1. write: the same frames (the first `--write-frames` of a generated universal-expert-v1
   dataset) written by navdata's bulk writer (best of 3) and by lerobot 0.4.4's
   ``LeRobotDataset.create / add_frame / save_episode / finalize`` (in .venv-lerobot,
   built by scripts/lerobot_env.sh if missing, via subprocess);
2. generate: ``navdata generate --preset universal-expert-v1`` end to end with 2 workers,
   against 1 worker (in-process) on the same episodes;
3. load: ``transitions()`` of a `--load-frames` dataset (the generated frames tiled).

Last line: JSON with write_frames_per_s, lerobot_write_frames_per_s, write_ratio,
generate_frames_per_s, transitions_load_frames_per_s (and the references).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow as pa

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from navdata.dataset import format as fmt  # noqa: E402
from navdata.dataset import generate, load  # noqa: E402
from navdata.dataset.writer import write_dataset  # noqa: E402

PRESET = "universal-expert-v1"


def _parts_of(ds, max_frames: int | None = None, tiles: int = 1):
    """(frames, episodes) parts of a loaded dataset, optionally cut or tiled (renumbered)."""
    frames = ds.read_frames()
    eps = ds.episodes_table
    if max_frames is not None:
        lengths = fmt.to_numpy(eps.column("length"))
        n_ep = max(1, int(np.searchsorted(np.cumsum(lengths), max_frames, side="right")))
        eps = eps.slice(0, n_ep)
        frames = frames.slice(0, int(lengths[:n_ep].sum()))
    keep = ["episode_index", "length"] + [c for c in eps.column_names
                                         if c.startswith(("navdata/", "final/"))]
    task = pa.array([ds.meta["tasks"].index(t[0]) for t in eps.column("tasks").to_pylist()],
                    pa.int64())
    part = eps.select(keep).append_column("task_index", task)
    n_ep = part.num_rows
    ep_col = fmt.to_numpy(frames.column("episode_index"))
    for k in range(tiles):
        f = frames.set_column(frames.schema.get_field_index("episode_index"),
                              frames.schema.field("episode_index"), pa.array(ep_col + k * n_ep))
        e = part.set_column(0, part.schema.field(0),
                            pa.array(np.arange(n_ep, dtype=np.int64) + k * n_ep))
        yield f, e


def _write(ds, out: Path, **kw) -> tuple[float, int]:
    parts = list(_parts_of(ds, **kw))
    n = sum(f.num_rows for f, _ in parts)
    meta = {k: v for k, v in ds.meta.items() if k not in ("files", "summary")}
    t0 = time.perf_counter()
    write_dataset(out, parts, scan_beams=ds.info.scan_beams, tasks=ds.meta["tasks"],
                  navdata_meta=meta)
    return time.perf_counter() - t0, n


def bench_generate(tmp: Path, episodes: int) -> dict[str, float]:
    res: dict[str, float] = {}
    for workers in (1, 2):
        out = tmp / f"gen-{workers}"
        t0 = time.perf_counter()
        generate(PRESET, episodes, out, workers=workers, progress=False)
        dt = time.perf_counter() - t0
        frames = load(out).total_frames
        res[f"generate_{workers}w_frames_per_s"] = frames / dt
        res["generate_frames"] = frames
        logging.info("generate %d workers: %d frames in %.1f s = %.0f frames/s",
                     workers, frames, dt, frames / dt)
    same = {p.relative_to(tmp / "gen-1"): p.read_bytes() for p in (tmp / "gen-1").rglob("*")
            if p.is_file()} == {p.relative_to(tmp / "gen-2"): p.read_bytes()
                                for p in (tmp / "gen-2").rglob("*") if p.is_file()}
    res["generate_identical_1w_2w"] = bool(same)
    return res


def bench_write(tmp: Path, src: Path, write_frames: int) -> dict[str, float]:
    ds = load(src)
    best = np.inf
    for k in range(3):
        out = tmp / f"nav-write-{k}"
        dt, n = _write(ds, out, max_frames=write_frames)
        best = min(best, dt)
    subset = tmp / "nav-write-0"
    peer = REPO / ".venv-lerobot" / "bin" / "python"
    subprocess.run(["bash", str(REPO / "scripts" / "lerobot_env.sh")], check=True)
    env = dict(os.environ, HF_HUB_OFFLINE="1", HF_HOME=str(tmp / "hf"), TQDM_DISABLE="1")
    proc = subprocess.run([str(peer), str(REPO / "benchmarks" / "_lerobot_write.py"),
                           str(subset), str(tmp / "lerobot-write")], capture_output=True,
                          text=True, env=env, check=True)
    lr = json.loads(proc.stdout.strip().splitlines()[-1])
    if lr["frames"] != n:
        raise RuntimeError(f"lerobot wrote {lr['frames']} frames, navdata {n}")
    logging.info("write %d frames: navdata %.0f frames/s, lerobot %.0f frames/s", n, n / best,
                 lr["frames_per_s"])
    return {"write_frames": n, "write_frames_per_s": n / best,
            "lerobot_write_frames_per_s": lr["frames_per_s"],
            "write_ratio": (n / best) / lr["frames_per_s"]}


def bench_load(tmp: Path, src: Path, load_frames: int) -> dict[str, float]:
    ds = load(src)
    tiles = int(np.ceil(load_frames / ds.total_frames))
    big = tmp / "big"
    dt_w, n = _write(ds, big, tiles=tiles)
    big_ds = load(big)
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        t = big_ds.transitions()
        best = min(best, time.perf_counter() - t0)
        assert t["s"].shape == (n, 40)
        del t
    logging.info("load %d frames: transitions() %.2f s = %.0f frames/s; bulk write %.0f frames/s",
                 n, best, n / best, n / dt_w)
    return {"load_frames": n, "transitions_load_frames_per_s": n / best,
            "bulk_write_frames_per_s_at_load_size": n / dt_w}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=1024,
                    help="episodes generated per run (4 shards of 256)")
    ap.add_argument("--write-frames", type=int, default=3000, help="frames for the write race")
    ap.add_argument("--load-frames", type=int, default=1_000_000, help="frames for transitions()")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    tmp = Path(tempfile.mkdtemp(prefix="navdata-bench-"))
    try:
        res: dict[str, float] = {}
        res.update(bench_generate(tmp, args.episodes))
        src = tmp / "gen-2"
        res.update(bench_write(tmp, src, args.write_frames))
        res.update(bench_load(tmp, src, args.load_frames))
        res["generate_frames_per_s"] = res["generate_2w_frames_per_s"]
        res["universal_1M_frames_minutes_2w"] = 1e6 / res["generate_frames_per_s"] / 60
        res["cpu_count"] = os.cpu_count() or 0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(json.dumps({k: (round(v, 3) if isinstance(v, float) else v) for k, v in res.items()}))


if __name__ == "__main__":
    main()
