"""Generation: byte identity across executors/workers, kill -9 resume, atomicity, replay."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from navdata.dataset import format as fmt
from navdata.dataset import generate, get_preset, load, validate
from navdata.dataset.presets import WorldCache, episode_key, perturb_actions
from navdata.dataset.replay import replay

from .conftest import SMOKE_EPISODES


def _tree_bytes(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


def test_same_bytes_for_1_worker_2_workers_and_dask(smoke_dir, tmp_path):
    from distributed import LocalCluster

    ref = _tree_bytes(smoke_dir)
    two = tmp_path / "two"
    generate("smoke-v1", SMOKE_EPISODES, two, workers=2, progress=False)
    assert _tree_bytes(two) == ref
    with LocalCluster(n_workers=2, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        dk = tmp_path / "dask"
        generate("smoke-v1", SMOKE_EPISODES, dk, executor="dask",
                 scheduler=cluster.scheduler_address, progress=False)
    assert _tree_bytes(dk) == ref
    assert not (tmp_path / "two.partial").exists() and not (tmp_path / "dask.partial").exists()


def test_different_seed_gives_different_data(smoke_dir, tmp_path):
    p = dataclasses.replace(get_preset("smoke-v1"), seed=123)
    out = generate(p, SMOKE_EPISODES, tmp_path / "other", progress=False)
    a = _tree_bytes(smoke_dir)["data/chunk-000/file-000.parquet"]
    assert _tree_bytes(out)["data/chunk-000/file-000.parquet"] != a


def test_kill_9_mid_run_then_rerun_is_identical(smoke_dir, tmp_path):
    """SIGKILL the CLI after its first shard is on disk, rerun the same command."""
    out = tmp_path / "killed"
    episodes = 40  # 20 shards of 2: the kill lands mid-run
    cmd = [sys.executable, "-m", "navdata", "generate", "--preset", "smoke-v1", "--episodes",
           str(episodes), "--out", str(out), "--shard-size", "2", "--no-progress"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    shards = out.with_name("killed.partial") / "shards"
    deadline = time.monotonic() + 120
    while not list(shards.glob("*.episodes.parquet")):
        assert proc.poll() is None, "generation ended before it could be killed"
        assert time.monotonic() < deadline
        time.sleep(0.005)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done_before = len(list(shards.glob("*.episodes.parquet")))
    assert 1 <= done_before < episodes // 2
    assert not out.exists()  # a reader never sees a half-written dataset
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ref = tmp_path / "ref"
    generate("smoke-v1", episodes, ref, shard_size=2, progress=False)
    assert _tree_bytes(out) == _tree_bytes(ref)
    assert not out.with_name("killed.partial").exists()
    assert validate(out) == []


def test_rerun_on_finished_dataset_is_a_noop(smoke_copy):
    before = _tree_bytes(smoke_copy)
    generate("smoke-v1", SMOKE_EPISODES, smoke_copy, progress=False)
    assert _tree_bytes(smoke_copy) == before


def test_existing_other_output_is_refused(smoke_copy, tmp_path):
    with pytest.raises(ValueError, match="holds a different dataset"):
        generate("smoke-v1", SMOKE_EPISODES + 1, smoke_copy, progress=False)
    (tmp_path / "junk").mkdir()
    with pytest.raises(ValueError, match="not a navdata dataset"):
        generate("smoke-v1", 2, tmp_path / "junk", progress=False)


def test_partial_of_another_job_is_refused(tmp_path):
    partial = tmp_path / "ds.partial"
    partial.mkdir()
    fmt.write_json(partial / "job.json", {"preset": {"name": "x"}, "episodes": 3})
    with pytest.raises(ValueError, match="unfinished different job"):
        generate("smoke-v1", 2, tmp_path / "ds", progress=False)


def test_transitions_equal_the_environment_replay(smoke_dir):
    ds = load(smoke_dir)
    sim = replay(ds)
    t = ds.transitions()
    assert np.array_equal(sim["state"], t["s"])
    assert np.array_equal(sim["action"], t["a"])
    assert np.array_equal(sim["reward"], t["r"])
    assert np.array_equal(sim["next_state"], t["s_next"])
    assert np.array_equal(sim["terminated"], t["terminated"])
    assert np.array_equal(sim["truncated"], t["truncated"])
    assert t["s"].dtype == np.float32 and t["r"].dtype == np.float64
    for d4rl, ours in (("observations", "s"), ("actions", "a"), ("rewards", "r"),
                       ("next_observations", "s_next"), ("terminals", "terminated"),
                       ("timeouts", "truncated")):
        assert t[d4rl] is t[ours]
    frames = ds.read_frames()
    for col, key in (("observation.scan", "scan"), ("observation.pose", "pose"),
                     ("next.cause", "cause"), ("next.reward.collision", "collision")):
        assert np.array_equal(fmt.to_numpy(frames.column(col)), sim[key])
    ts = ds.transitions(scan=True)
    assert np.array_equal(ts["scan_next"][:-1][~(t["terminated"] | t["truncated"])[:-1]],
                          ts["scan"][1:][~(t["terminated"] | t["truncated"])[:-1]])


def test_transitions_torch_backend_matches_numpy(smoke_dir):
    torch = pytest.importorskip("torch")
    ds = load(smoke_dir)
    a, b = ds.transitions(), ds.transitions(backend="torch")
    assert set(a) == set(b)
    for k in a:
        assert isinstance(b[k], torch.Tensor)
        assert np.array_equal(b[k].numpy(), a[k])
    with pytest.raises(ValueError, match="backend"):
        ds.transitions(backend="jax")


def test_replay_detects_tampered_actions(smoke_copy):
    ds = load(smoke_copy)
    import pyarrow.parquet as pq

    path = smoke_copy / fmt.DATA_PATH.format(chunk_index=0, file_index=0)
    t = pq.read_table(path)
    # An episode that terminated (goal or collision) before the step limit; standing still
    # instead, it cannot end at that step.
    i = next(k for k in range(len(ds)) if ds.episode(k).terminated[-1])
    lo = sum(ds.episode(k).length for k in range(i))
    a = fmt.to_numpy(t.column("action")).copy()
    a[lo : lo + ds.episode(i).length] = [-1.0, 0.0]
    t = t.set_column(t.schema.get_field_index("action"), "action",
                     fmt.to_arrow(a, t.schema.field("action").type))
    pq.write_table(t, path)
    with pytest.raises(ValueError, match=f"episode {i}: the simulator did not end"):
        replay(load(smoke_copy), [i])


def test_episode_specs_depend_only_on_preset_and_index():
    p = get_preset("smoke-v1")
    a, b = WorldCache(p), WorldCache(p)
    for i in (7, 3, 0):
        b.spec(i)
    assert [a.spec(i) for i in range(8)] == [b.spec(i) for i in range(8)]
    f = len(p.families)
    for i in range(8):
        s = a.spec(i)
        assert s.family == p.families[i % f] and s.task_index == i % f
        assert s.task_slot == (i // f) % p.tasks_per_world
        assert s.world_index == (i // f // p.tasks_per_world) * f + i % f
    assert {a.spec(i).family for i in range(f)} == set(p.families)
    keys = episode_key(p, np.array([1, 2, 3]))
    acts = np.zeros((3, 2), np.float32)
    x = perturb_actions(p, acts, keys, np.array([0, 0, 0], np.uint64))
    y = perturb_actions(p, acts[::-1], keys[::-1], np.array([0, 0, 0], np.uint64))[::-1]
    assert np.array_equal(x, y)  # noise follows the episode, not the slot
    assert not np.array_equal(x[0], x[1]) and (np.abs(x) <= 1).all()


def test_noisy_presets_perturb_and_mix_random_actions():
    p = get_preset("universal-noisy-v1")
    n = 20000
    keys = episode_key(p, np.arange(n) % 50)
    frames = (np.arange(n) // 50).astype(np.uint64)
    out = perturb_actions(p, np.zeros((n, 2), np.float32), keys, frames)
    assert (np.abs(out) <= 1).all()
    # 80 % N(0, 0.3²) and 20 % U(-1, 1): var = 0.8·0.09 + 0.2/3, std 0.372
    assert abs(float(out[:, 1].std()) - 0.372) < 0.015
    clean = get_preset("universal-expert-v1")
    assert np.array_equal(perturb_actions(clean, out, keys, frames), out)


def test_generated_metadata_json_is_independent_of_executor(smoke_dir):
    meta = json.loads((smoke_dir / fmt.NAVDATA_PATH).read_text())
    assert "workers" not in json.dumps(meta["job"]) and "executor" not in json.dumps(meta)
