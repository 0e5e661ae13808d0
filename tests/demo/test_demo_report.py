"""The demo's dataset numbers say what they are: reward per frame, return per episode."""

from __future__ import annotations

import numpy as np

from navdata.dataset import load
from navdata.demo import DemoConfig, _dataset_stage, format_report


def test_dataset_stage_reports_per_frame_and_per_episode(tmp_path):
    cfg = DemoConfig(out=tmp_path, preset="smoke-v1", episodes=3, workers=1)
    d = _dataset_stage(cfg, tmp_path)
    ds = load(d["path"])
    r = np.asarray(ds.transitions()["r"])
    assert d["frames"] == len(r) == ds.total_frames and d["episodes"] == 3
    assert d["mean_reward_per_frame"] == round(float(r.mean()), 3)
    assert d["mean_return_per_episode"] == round(float(r.sum()) / 3, 2)
    o = {"success": 1.0, "collision": 0.0, "timeout": 0.0, "spl": 0.9}
    report = {"worlds": {"families": {}, "picture": "p.png"}, "dataset": d, "seconds": 1.0,
              "eval": {"suite": "s", "tasks": 1, "policies": {"expert": {"overall": o}},
                       "leaderboard": "L.md"}}
    line = next(ln for ln in format_report(report).splitlines() if ln.startswith("dataset:"))
    assert f"reward per frame {d['mean_reward_per_frame']} (mean)" in line
    assert f"return per episode {d['mean_return_per_episode']} (mean)" in line
