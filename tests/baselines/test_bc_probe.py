"""The behaviour-cloning probe's clean-action recovery and its command line."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest

pytest.importorskip("torch")

from baselines import bc_probe  # noqa: E402
from navdata.dataset import generate  # noqa: E402
from navdata.dataset.presets import episode_key, get_preset, perturb_actions  # noqa: E402


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("probe") / "smoke"
    generate("smoke-v1", episodes=6, out=out)
    return out


def test_clean_actions_perturbed_again_give_the_recorded_ones(smoke):
    states, clean = bc_probe.clean_actions(str(smoke), "smoke-v1")
    t = pq.read_table(sorted(str(p) for p in smoke.glob("data/**/*.parquet")))
    all_states = np.stack(t.column("observation.state").to_numpy(zero_copy_only=False))
    recorded = np.stack(t.column("action").to_numpy(zero_copy_only=False))
    rows = [int(np.flatnonzero((all_states == s).all(1))[0]) for s in states]
    ep = t.column("episode_index").to_numpy()[rows].astype(np.uint64)
    fr = t.column("frame_index").to_numpy()[rows].astype(np.uint64)
    preset = get_preset("smoke-v1")
    again = perturb_actions(preset, clean, episode_key(preset, ep), fr)
    assert 0 < len(clean) < len(recorded)  # random and clipped frames are left out
    np.testing.assert_allclose(again, recorded[rows], atol=1e-5)


def test_probe_trains_and_evaluates(smoke, capsys):
    assert bc_probe.main(["--dataset", str(smoke), "--updates", "4", "--eval-every", "4",
                          "--batch", "16", "--ema", "0.9"]) == 0
    out = capsys.readouterr().out
    assert "u 4 loss" in out and " ema (" in out
