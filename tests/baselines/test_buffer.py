"""Prioritized replay against direct computations of P(i) and the importance weights."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.buffer import PrioritizedReplay, SumTree


def _tr(n: int, start: int = 0) -> dict[str, np.ndarray]:
    x = np.arange(start, start + n, dtype=np.float32)
    return {"s": np.repeat(x[:, None], 3, 1), "a": np.repeat(x[:, None], 2, 1), "r": x,
            "s_next": np.repeat(x[:, None] + 1, 3, 1), "terminated": np.zeros(n, np.float32)}


def test_sumtree_find_matches_searchsorted():
    rng = np.random.default_rng(0)
    for n in (1, 2, 5, 17, 64, 100):
        p = rng.random(n) + 0.01
        tree = SumTree(n)
        tree.set(np.arange(n), p)
        assert tree.total == pytest.approx(p.sum())
        u = rng.random(500) * p.sum()
        want = np.searchsorted(np.cumsum(p), u, side="right")
        np.testing.assert_array_equal(tree.find(u), want)


def test_sumtree_partial_updates_keep_exact_sums():
    rng = np.random.default_rng(1)
    tree = SumTree(37)
    p = np.zeros(37)
    for _ in range(50):
        idx = rng.integers(0, 37, 8)
        val = rng.random(8)
        tree.set(idx, val)
        p[idx] = val  # numpy fancy assignment: the last duplicate wins, as in the tree
        assert tree.total == pytest.approx(p.sum(), rel=1e-12)
        np.testing.assert_allclose(tree.leaves(37), p)


def _buffer(alpha: float, bonus: float = 0.5) -> PrioritizedReplay:
    buf = PrioritizedReplay(40, 3, 2, alpha=alpha, eps=0.01, eps_expert=bonus, seed=0)
    buf.add_expert(_tr(10))
    buf.add(_tr(20, start=100))
    td = np.linspace(0.0, 3.0, 30)
    buf.update_priorities(np.arange(30), td)
    return buf


def _direct(alpha: float, bonus: float = 0.5) -> np.ndarray:
    td = np.linspace(0.0, 3.0, 30)
    p = np.abs(td) + 0.01 + bonus * (np.arange(30) < 10)
    return p**alpha / (p**alpha).sum()


@pytest.mark.parametrize("alpha", [0.0, 0.6, 1.0])
def test_probabilities_and_weights_match_direct_formula(alpha):
    buf = _buffer(alpha)
    want = _direct(alpha) if alpha else np.full(30, 1 / 30)
    np.testing.assert_allclose(buf.probabilities(), want, rtol=1e-12)
    beta = 0.4
    b = buf.sample(256, beta)
    w_all = (30 * want) ** -beta
    np.testing.assert_allclose(b.weight, w_all[b.idx] / w_all.max(), rtol=1e-5)
    assert b.weight.max() <= 1.0 + 1e-6
    np.testing.assert_array_equal(b.r, buf.data["r"][b.idx])


def test_sampling_frequencies_follow_probabilities():
    buf = _buffer(0.6)
    counts = np.zeros(30)
    for _ in range(200):
        counts += np.bincount(buf.sample(256, 0.4).idx, minlength=30)
    p = _direct(0.6)
    n = counts.sum()
    chi2 = ((counts - n * p) ** 2 / (n * p)).sum()
    assert chi2 < 70  # 29 dof: P(chi2 > 70) < 1e-4 when sampling is right


def test_expert_slots_survive_the_ring_and_new_data_gets_max_priority():
    buf = PrioritizedReplay(15, 3, 2, alpha=0.6, eps=0.01, eps_expert=0.5, seed=0)
    buf.add_expert(_tr(5))
    for k in range(7):
        buf.add(_tr(4, start=100 + 4 * k))
    assert len(buf) == 15 and buf.n_expert == 5
    np.testing.assert_array_equal(buf.data["r"][:5], np.arange(5))
    assert buf.expert[:5].all() and not buf.expert[5:].any()
    # the online ring holds the 10 most recent online transitions
    assert sorted(buf.data["r"][5:].tolist()) == list(range(118, 128))
    buf.update_priorities(np.array([6]), np.array([9.0]))
    buf.add(_tr(1, start=500))
    slot = int(np.flatnonzero(buf.data["r"] == 500)[0])
    assert buf.tree.leaves(15)[slot] == pytest.approx((9.0 + 0.01) ** 0.6)


def test_split_sampling_draws_the_requested_share_of_expert_data():
    buf = _buffer(0.0)
    b = buf.sample_split(256, 0.5)
    assert (b.idx < 10).sum() == 128 and (b.weight == 1).all()


def test_bad_use_is_a_clear_error():
    buf = PrioritizedReplay(10, 3, 2)
    with pytest.raises(ValueError, match="empty"):
        buf.sample(4, 0.4)
    with pytest.raises(ValueError, match="no room"):
        buf.add_expert(_tr(10))
    buf.add_expert(_tr(3))
    with pytest.raises(FloatingPointError):
        buf.update_priorities(np.array([0]), np.array([np.nan]))
