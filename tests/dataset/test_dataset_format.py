"""The on-disk contract: info, schema, tasks, stats, card, round trips through pyarrow."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import yaml

from navdata.dataset import format as fmt
from navdata.dataset.reader import load


def test_info_round_trip_and_self_validation(smoke_dir):
    d = json.loads((smoke_dir / fmt.INFO_PATH).read_text())
    info = fmt.Info.from_dict(d)
    assert info.to_dict() == d
    assert d["codebase_version"] == "v3.0" and d["fps"] == 2
    assert d["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert d["features"]["observation.state"]["shape"] == [40]
    assert d["features"]["observation.scan"]["shape"] == [360]
    assert d["features"]["next.cause"]["dtype"] == "float32"  # Rerun's reader skips ints
    # the action is normalised, the state physical: names and descriptions say so
    assert d["features"]["action"]["names"] == ["v_norm", "w_norm"]
    assert "v = (a[0] + 1) / 2 * v_max [m/s]" in d["features"]["action"]["description"]
    assert "omega = a[1] * w_max [rad/s]" in d["features"]["action"]["description"]
    assert d["features"]["observation.state"]["names"][-4:] == [
        "goal_distance_m", "goal_bearing_rad", "prev_v_mps", "prev_w_radps"]
    assert "2 = collision" in d["features"]["next.cause"]["description"]
    for bad, msg in [
        ({"codebase_version": "v2.1"}, "codebase_version"),
        ({"fps": 0}, "fps"),
        ({"fps": 2.5}, "fps"),
        ({"data_path": "data/{episode_index}.parquet"}, "data_path"),
    ]:
        with pytest.raises(fmt.DatasetFormatError, match=msg):
            fmt.Info.from_dict({**d, **bad})
    feats = dict(d["features"])
    feats["action"] = {"dtype": "float64", "shape": [2], "names": ["v", "w"]}
    with pytest.raises(fmt.DatasetFormatError, match="action"):
        fmt.Info.from_dict({**d, "features": feats})
    del feats["action"]
    with pytest.raises(fmt.DatasetFormatError, match="features differ"):
        fmt.Info.from_dict({**d, "features": feats})
    with pytest.raises(fmt.DatasetFormatError, match="missing or malformed"):
        fmt.Info.from_dict({k: v for k, v in d.items() if k != "total_frames"})


def test_arrow_schema_vectors_fixed_size_scalars_plain(smoke_dir):
    t = pq.read_table(smoke_dir / fmt.DATA_PATH.format(chunk_index=0, file_index=0))
    s = t.schema
    assert s.field("observation.state").type == pa.list_(pa.float32(), 40)
    assert s.field("observation.scan").type == pa.list_(pa.float32(), 360)
    assert s.field("observation.pose").type == pa.list_(pa.float64(), 3)
    assert s.field("action").type == pa.list_(pa.float32(), 2)
    for k in ("next.reward", "next.reward.distance", "next.reward.arrive"):
        assert s.field(k).type == pa.float64()
    assert s.field("next.done").type == pa.bool_()
    assert s.field("next.cause").type == pa.float32()
    assert s.field("timestamp").type == pa.float32()
    for k in ("frame_index", "episode_index", "index", "task_index"):
        assert s.field(k).type == pa.int64()
    ts = fmt.to_numpy(t.column("timestamp"))
    assert np.array_equal(ts, fmt.to_numpy(t.column("frame_index")) / np.float32(2.0))


def test_tasks_and_episodes_tables_as_lerobot_reads_them(smoke_dir):
    tasks = pq.read_table(smoke_dir / fmt.TASKS_PATH).to_pandas()
    assert tasks.index.name == "task"
    assert list(tasks["task_index"]) == [0, 1]
    assert tasks.index[1] == "navigate to the goal in a maze world"
    eps = pq.read_table(smoke_dir / fmt.EPISODES_PATH.format(chunk_index=0, file_index=0))
    for col in ("episode_index", "dataset_from_index", "dataset_to_index", "data/chunk_index",
                "data/file_index", "length", "tasks", "final/observation.state"):
        assert col in eps.column_names
    lo = fmt.to_numpy(eps.column("dataset_from_index"))
    hi = fmt.to_numpy(eps.column("dataset_to_index"))
    assert lo[0] == 0 and np.array_equal(lo[1:], hi[:-1])
    fam = eps.column("navdata/family").to_pylist()
    want = [[f"navigate to the goal in a {f} world"] for f in fam]
    assert eps.column("tasks").to_pylist() == want


def test_task_strings_use_the_right_article():
    from navdata.dataset.presets import get_preset

    tasks = get_preset("universal-expert-v1").tasks()
    assert "navigate to the goal in an office world" in tasks
    assert "navigate to the goal in a house world" in tasks


def test_episodes_table_has_lerobots_per_episode_stats(smoke_dir):
    """lerobot 0.4's writer stores stats/<feature>/{min,max,mean,std,count} per episode;
    its dataset tools (merge, split, delete episodes) aggregate them."""
    from navdata.dataset import load

    ds = load(smoke_dir)
    eps = ds.episodes_table
    frames = ds.read_frames()
    lo = fmt.to_numpy(eps.column("dataset_from_index"))
    hi = fmt.to_numpy(eps.column("dataset_to_index"))
    for key, feat in ds.info.features.items():
        for stat in fmt.EPISODE_STATS:
            col = f"stats/{key}/{stat}"
            assert eps.schema.field(col).type == (
                pa.list_(pa.int64()) if stat == "count" else pa.list_(pa.float64())), col
        x = fmt.to_numpy(frames.column(key)).astype(np.float64).reshape(frames.num_rows, -1)
        for e in (0, len(lo) - 1):
            seg = x[lo[e]:hi[e]]
            row = {s: np.asarray(eps.column(f"stats/{key}/{s}")[e].as_py())
                   for s in fmt.EPISODE_STATS}
            assert row["count"].tolist() == [hi[e] - lo[e]]
            assert len(row["min"]) == int(np.prod(feat.shape))
            np.testing.assert_array_equal(row["min"], seg.min(axis=0))
            np.testing.assert_array_equal(row["max"], seg.max(axis=0))
            np.testing.assert_allclose(row["mean"], seg.mean(axis=0), rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(row["std"], seg.std(axis=0), rtol=1e-9, atol=1e-12)


def test_stats_match_the_frames(smoke_dir):
    stats = json.loads((smoke_dir / fmt.STATS_PATH).read_text())
    t = load(smoke_dir).read_frames()
    for key in ("observation.state", "action", "next.reward", "next.done"):
        x = fmt.to_numpy(t.column(key)).astype(np.float64).reshape(t.num_rows, -1)
        s = stats[key]
        assert s["count"] == [t.num_rows]
        np.testing.assert_allclose(s["mean"], x.mean(0), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(s["std"], x.std(0), rtol=1e-9, atol=1e-12)
        assert s["min"] == x.min(0).tolist() and s["max"] == x.max(0).tolist()


def test_checksums_cover_every_file(smoke_dir):
    meta = json.loads((smoke_dir / fmt.NAVDATA_PATH).read_text())
    files = {p.relative_to(smoke_dir).as_posix() for p in smoke_dir.rglob("*") if p.is_file()}
    assert set(meta["files"]) == files - {fmt.NAVDATA_PATH}
    for rel, entry in meta["files"].items():
        assert entry["sha256"] == fmt.sha256_file(smoke_dir / rel)


def test_navdata_metadata_describes_the_dataset(smoke_dir):
    from navdata.sim.config import SimConfig
    from navdata.worlds import SEED_SPLITS

    meta = json.loads((smoke_dir / fmt.NAVDATA_PATH).read_text())
    assert meta["preset"]["name"] == "smoke-v1" and meta["dataset_version"] == "1.0.0"
    assert SimConfig.from_dict(meta["sim"]).max_steps == 40
    assert meta["split"] == "train"
    assert meta["seed_split"]["train"] == list(SEED_SPLITS["train"])
    assert meta["causes"] == {"0": "running", "1": "success", "2": "collision", "3": "timeout"}
    eps = pq.read_table(smoke_dir / fmt.EPISODES_PATH.format(chunk_index=0, file_index=0))
    lo, hi = SEED_SPLITS["train"]
    seeds = fmt.to_numpy(eps.column("navdata/world_seed"))
    assert ((seeds >= lo) & (seeds < hi)).all()


def test_card_has_valid_hf_yaml_and_the_facts(smoke_dir):
    text = (smoke_dir / fmt.README_PATH).read_text()
    assert text.startswith("---\n")
    header = yaml.safe_load(text.split("---\n")[1])
    assert header["license"] == "apache-2.0"
    assert {"robotics", "reinforcement-learning"} <= set(header["task_categories"])
    assert {"LeRobot", "navdata"} <= set(header["tags"])
    assert header["configs"][0]["data_files"] == "data/*/*.parquet"
    meta = json.loads((smoke_dir / fmt.NAVDATA_PATH).read_text())
    s = meta["summary"]
    assert f"| episodes | {s['episodes']} |" in text
    assert f"| frames | {s['frames']} |" in text
    assert "smoke-v1" in text and "corridor (" in text and "maze (" in text
    assert "$" not in text.split("```")[0].replace("$ ", "")  # every placeholder filled
    robot = meta["sim"]["robot"]
    assert (f"v_max = {robot['v_max']} m/s and w_max = {robot['w_max']} rad/s" in text)
    assert "**normalised** command" in text and "stats/<feature>/" in text


def test_pyarrow_round_trip_equals_reader(smoke_dir):
    ds = load(smoke_dir)
    t = pq.read_table(smoke_dir / fmt.DATA_PATH.format(chunk_index=0, file_index=0))
    for i in (0, len(ds) - 1):
        ep = ds.episode(i)
        rows = t.filter(pa.compute.equal(t.column("episode_index"), i))
        assert np.array_equal(ep.state, fmt.to_numpy(rows.column("observation.state")))
        assert np.array_equal(ep.scan, fmt.to_numpy(rows.column("observation.scan")))
        assert np.array_equal(ep.action, fmt.to_numpy(rows.column("action")))
        assert np.array_equal(ep.reward, fmt.to_numpy(rows.column("next.reward")))
        assert "state=(" in repr(ep) and f"index={i}" in repr(ep)


def test_world_specs_regenerate_the_worlds(smoke_dir):
    ds = load(smoke_dir)
    worlds = ds.meta["worlds"]
    assert sorted(i for w in worlds for i in w["episodes"]) == list(range(len(ds)))
    for w in worlds:
        i = w["episodes"][0]
        world = ds.world(i)
        assert (world.family, world.seed) == (w["family"], w["seed"])
        assert world.content_hash == w["content_hash"]
        assert world.generator_version == w["generator_version"]
