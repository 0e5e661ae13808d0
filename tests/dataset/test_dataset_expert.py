"""Expert presets: episodes independent of batching, replay-exact, successful."""

from __future__ import annotations

import dataclasses

import numpy as np

from navdata.dataset import generate, get_preset, load, validate
from navdata.dataset.replay import replay


def test_expert_episodes_do_not_depend_on_batch_or_shard(tmp_path):
    base = dataclasses.replace(get_preset("corridor-expert-v1"), name="corridor-expert-test")
    one = generate(dataclasses.replace(base, shard_size=1, batch_envs=1), 3, tmp_path / "one",
                   progress=False)
    three = generate(dataclasses.replace(base, shard_size=3, batch_envs=3), 3, tmp_path / "three",
                     progress=False)
    a, b = load(one), load(three)
    assert validate(one) == [] and validate(three) == []
    fa, fb = a.read_frames(), b.read_frames()
    assert fa.equals(fb)  # every value of every frame, whatever the slot and batch
    assert a.episodes_table.equals(b.episodes_table)
    sim = replay(b)
    t = b.transitions()
    assert np.array_equal(sim["state"], t["s"]) and np.array_equal(sim["next_state"], t["s_next"])
    assert np.array_equal(sim["reward"], t["r"])
    assert b.meta["expert"] is not None and b.meta["driver"] == "expert"
    assert b.meta["summary"]["success_rate"] > 0.5
