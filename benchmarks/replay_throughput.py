"""Replay verification throughput against generation throughput, in the same run.

    .venv/bin/python benchmarks/replay_throughput.py [--preset universal-expert-v1]
        [--episodes 512] [--workers 2]

1. generate: ``generate(preset, episodes, workers=W)`` end to end (frames/s);
2. replay: ``navdata.dataset.replay.verify`` of that dataset with the same W workers
   (re-simulation and bit-for-bit comparison only, frames/s);
3. validate: ``validate(replay=True)`` end to end (every stage: checksums, the cheap
   semantic checks, stats recomputed, then replay), frames/s.

Target: replay >= generation. Last line: JSON with generate_frames_per_s,
replay_frames_per_s, validate_frames_per_s, replay_over_generate,
validate_over_generate, frames, workers.
"""

from __future__ import annotations

import argparse
import json
import logging
import shutil
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from navdata.dataset import generate, load, validate  # noqa: E402
from navdata.dataset.replay import verify  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="universal-expert-v1")
    ap.add_argument("--episodes", type=int, default=512)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    tmp = Path(tempfile.mkdtemp(prefix="navdata-replay-bench-"))
    try:
        out = tmp / "ds"
        t0 = time.perf_counter()
        generate(args.preset, args.episodes, out, workers=args.workers, progress=False)
        t_gen = time.perf_counter() - t0
        frames = load(out).total_frames
        st: dict[str, float] = {}
        problems = verify(out, workers=args.workers, stats=st)
        assert problems == [], problems
        assert st["frames"] == frames, st
        t0 = time.perf_counter()
        problems = validate(out, replay=True, workers=args.workers)
        t_val = time.perf_counter() - t0
        assert problems == [], problems
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    res = {
        "preset": args.preset, "episodes": args.episodes, "frames": frames,
        "workers": args.workers,
        "generate_frames_per_s": round(frames / t_gen, 1),
        "replay_frames_per_s": round(frames / st["seconds"], 1),
        "validate_frames_per_s": round(frames / t_val, 1),
    }
    res["replay_over_generate"] = round(res["replay_frames_per_s"]
                                        / res["generate_frames_per_s"], 2)
    res["validate_over_generate"] = round(res["validate_frames_per_s"]
                                          / res["generate_frames_per_s"], 2)
    print(f"generate  {res['generate_frames_per_s']:>10,.0f} frames/s  ({t_gen:.1f} s)")
    print(f"replay    {res['replay_frames_per_s']:>10,.0f} frames/s  ({st['seconds']:.1f} s)  "
          f"{res['replay_over_generate']:.2f}x generation")
    print(f"validate  {res['validate_frames_per_s']:>10,.0f} frames/s  ({t_val:.1f} s)  "
          f"{res['validate_over_generate']:.2f}x generation (all stages + replay)")
    print(json.dumps(res))


if __name__ == "__main__":
    main()
