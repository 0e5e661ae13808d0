"""Metrics on hand-built episodes with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navdata.eval.metrics import (
    barn_score,
    bootstrap_interval,
    spl,
    summarize,
    wilson_interval,
)


def test_wilson_known_values():
    lo, hi = wilson_interval(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634, abs=1e-4)
    lo, hi = wilson_interval(0, 20)
    assert lo == 0.0 and hi == pytest.approx(0.1611, abs=1e-4)
    lo, hi = wilson_interval(20, 20)
    assert hi == 1.0 and lo == pytest.approx(0.8389, abs=1e-4)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def test_spl_and_barn():
    s = np.array([True, True, False, True])
    np.testing.assert_allclose(spl(s, [10.0, 5.0, 3.0, 4.0], [5.0, 5.0, 3.0, 5.0]),
                               [0.5, 1.0, 0.0, 1.0])
    t_opt = np.array([10.0, 10.0, 10.0, 10.0])
    np.testing.assert_allclose(barn_score(s, [15.0, 40.0, 40.0, 100.0], t_opt),
                               [0.5, 0.25, 0.0, 0.125])
    assert barn_score(np.array([True]), np.array([np.nan]), np.array([10.0]))[0] == 0.125


def test_bootstrap_deterministic_and_sane():
    x = np.random.default_rng(3).random(50)
    a, b = bootstrap_interval(x), bootstrap_interval(x)
    assert a == b and a[0] < x.mean() < a[1]
    assert bootstrap_interval(np.full(7, 0.3)) == (0.3, 0.3)
    assert bootstrap_interval(np.array([np.nan, 2.0])) == (2.0, 2.0)


def _episodes():
    fam = ["a"] * 4 + ["b"] * 2
    return {
        "family": np.array(fam), "success": np.array([1, 1, 0, 0, 1, 0], bool),
        "collision": np.array([0, 0, 1, 0, 0, 0], bool),
        "timeout": np.array([0, 0, 0, 1, 0, 0], bool),
        "failed": np.array([0, 0, 0, 0, 0, 1], bool),
        "spl": np.array([1.0, 0.5, 0, 0, 0.8, 0]), "barn": np.array([0.5, 0.25, 0, 0, 0.5, 0]),
        "time_to_goal": np.array([10.0, 20.0, np.nan, np.nan, 30.0, np.nan]),
        "path_length": np.ones(6), "min_clearance": np.full(6, 0.2),
        "smoothness": np.zeros(6),
    }


def test_summarize_per_family_and_overall():
    s = summarize(_episodes())
    o, a, b = s["overall"], s["families"]["a"], s["families"]["b"]
    assert o["episodes"] == 6 and a["episodes"] == 4 and b["episodes"] == 2
    assert o["success"] == pytest.approx(0.5) and a["success"] == 0.5 and b["success"] == 0.5
    assert a["collision"] == 0.25 and a["timeout"] == 0.25 and b["failed"] == 0.5
    assert a["spl"] == pytest.approx(0.375) and o["spl"] == pytest.approx(2.3 / 6)
    assert a["time_to_goal"] == 15.0 and o["time_to_goal"] == 20.0  # successes only
    assert o["success_ci"] == pytest.approx(list(wilson_interval(3, 6)))
    assert o["min_clearance_ci"] == [0.2, 0.2]
    assert summarize(_episodes()) == s


def test_one_home_for_the_statistics():
    from navdata import stats
    from navdata.eval import metrics
    from navdata.experts import rollout

    assert metrics.spl is stats.spl and metrics.wilson_interval is stats.wilson_interval
    assert metrics.bootstrap_interval is stats.bootstrap_interval
    outs = [rollout.EpisodeOutcome(c, 10, p, 0.0, 0, 0) for c, p in ((1, 5.0), (2, 1.0), (1, 2.0))]
    np.testing.assert_allclose(rollout.spl_values(outs, [4.0, 1.0, 3.0]), [0.8, 0.0, 1.0])
    # a shortest path that is unknown (inf/nan) or zero scores 0, never NaN
    np.testing.assert_array_equal(
        stats.spl(np.ones(3, bool), np.ones(3), np.array([np.inf, np.nan, 0.0])), 0.0)
