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
from navdata.dataset.replay import replay, verify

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
                      dashboard_address="127.0.0.1:0", scheduler_kwargs={"dashboard": False},
                      ) as cluster:
        dk = tmp_path / "dask"
        generate("smoke-v1", SMOKE_EPISODES, dk, executor="dask",
                 scheduler=cluster.scheduler_address, progress=False)
        assert validate(dk, replay=True, executor="dask",
                        scheduler=cluster.scheduler_address) == []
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


def _alive(procs) -> list:
    import psutil

    out = []
    for p in procs:
        try:
            if p.status() != psutil.STATUS_ZOMBIE:
                out.append(p)
        except psutil.NoSuchProcess:
            pass
    return out


def test_kill_9_of_the_parent_leaves_no_worker_behind(tmp_path):
    """SIGKILL only the parent of a 2-worker generation: its workers exit with it and write
    no further shard."""
    psutil = pytest.importorskip("psutil")
    out = tmp_path / "orphans"
    cmd = [sys.executable, "-m", "navdata", "generate", "--preset", "smoke-v1", "--episodes",
           "400", "--out", str(out), "--shard-size", "2", "--workers", "2", "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    shards = out.with_name("orphans.partial") / "shards"
    deadline = time.monotonic() + 120
    kids: list = []
    try:
        while not list(shards.glob("*.episodes.parquet")):
            assert proc.poll() is None, "generation ended before it could be killed"
            assert time.monotonic() < deadline
            time.sleep(0.01)
        kids = psutil.Process(proc.pid).children(recursive=True)
        assert len(kids) >= 2  # the two pool workers (and multiprocessing's resource tracker)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        psutil.wait_procs(kids, timeout=30)
        assert _alive(kids) == []
        done = len(list(shards.glob("*.episodes.parquet")))
        time.sleep(1.0)
        assert len(list(shards.glob("*.episodes.parquet"))) == done < 200
    finally:
        if proc.poll() is None:
            proc.kill()
        for p in _alive(kids):  # only if the test failed: leave nothing running
            p.kill()


def test_truncated_partial_shard_is_regenerated_and_the_result_identical(
    smoke_dir, tmp_path, monkeypatch, caplog
):
    import importlib

    gen = importlib.import_module("navdata.dataset.generate")  # the package exports generate()
    out = tmp_path / "ds"

    def crash(*args, **kwargs):
        raise RuntimeError("simulated crash before finalisation")

    monkeypatch.setattr(gen, "_finalize", crash)
    with pytest.raises(RuntimeError, match="simulated crash"):
        generate("smoke-v1", SMOKE_EPISODES, out, progress=False)
    monkeypatch.undo()
    shards = out.with_name("ds.partial") / "shards"
    frames1 = shards / "shard-000001.frames.parquet"
    frames1.write_bytes(frames1.read_bytes()[: frames1.stat().st_size // 2])
    eps2 = shards / "shard-000002.episodes.parquet"
    eps2.write_bytes(eps2.read_bytes()[:-9])
    with caplog.at_level("WARNING", logger="navdata.dataset.generate"):
        generate("smoke-v1", SMOKE_EPISODES, out, progress=False)
    damaged = [r.getMessage() for r in caplog.records if "damaged" in r.getMessage()]
    assert len(damaged) == 2 and "shard 1" in damaged[0] and "shard 2" in damaged[1]
    assert _tree_bytes(out) == _tree_bytes(smoke_dir)


def test_dask_generation_is_quiet_and_shuts_down_cleanly(smoke_dir, tmp_path):
    """No `INFO distributed.*` lines, no CommClosedError, no kill warning; the same bytes."""
    pytest.importorskip("distributed")
    out = tmp_path / "dask"
    run = subprocess.run([sys.executable, "-m", "navdata", "generate", "--preset", "smoke-v1",
                          "--episodes", str(SMOKE_EPISODES), "--out", str(out), "--executor",
                          "dask", "--workers", "1", "--no-progress"], capture_output=True,
                         text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    noise = [ln for ln in run.stderr.splitlines() if not ln.startswith("INFO navdata.")]
    assert noise == []
    assert _tree_bytes(out) == _tree_bytes(smoke_dir)


def test_noisy_lidar_dataset_replays_bit_for_bit(tmp_path):
    """Lidar noise and dropout streams are derived from the preset seed and the episode
    index, so a noisy dataset replays exactly; a tampered range is found."""
    from navdata.sim.config import LidarConfig, SimConfig

    from .test_dataset_mutations import edit_frames, reseal

    p = dataclasses.replace(get_preset("smoke-v1"), name="smoke-noisy-lidar", sim=SimConfig(
        max_steps=40, lidar=LidarConfig(noise_std=0.02, dropout=0.05)))
    out = generate(p, 6, tmp_path / "noisy", progress=False)
    assert validate(out, replay=True) == []

    def nudge(c, row):
        c["observation.scan"][row(4, 3), 100] += np.float32(0.001)

    edit_frames(out, nudge)
    reseal(out, stats=True)
    (msg,) = verify(out)
    assert msg.startswith("replay: episode 4, frame 3: observation.scan differs ([100] "), msg
