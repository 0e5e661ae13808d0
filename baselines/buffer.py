"""Replay: a prioritized buffer (Schaul et al. 2016) that also holds expert transitions.

Layout: slots ``[0, n_expert)`` hold the dataset's expert transitions for good (as in
DDPGfD, Vecerik et al. 2017, demonstrations are never overwritten); online
transitions fill ``[n_expert, capacity)`` as a ring.

Proportional prioritisation: transition i has priority
``p_i = |delta_i| + eps + eps_expert * expert_i`` (the expert bonus of DDPGfD), is sampled
with probability ``P(i) = p_i^alpha / sum_k p_k^alpha`` and weighted by the importance
weight ``w_i = (n P(i))^-beta / max_k (n P(k))^-beta`` (normalised by the largest weight
in the buffer, Schaul et al. Sec. 3.4). New transitions get the largest priority seen so
far. ``alpha = 0`` is uniform replay (every weight 1). Sampling is stratified: the total
mass is cut into B equal segments and one point is drawn in each, then found in a
sum-tree by a descent vectorised over the batch (one numpy expression per tree level).

`sample_split` draws a fixed fraction of each batch uniformly from the expert slots and
the rest uniformly from the online slots (RLPD's symmetric sampling, Ball et al. 2023).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FIELDS = ("s", "a", "r", "s_next", "terminated")


@dataclass
class Batch:
    """Arrays of B sampled transitions (numpy; the trainer moves them to torch)."""

    idx: np.ndarray
    """(B,) int64 buffer slots (for `update_priorities`)."""
    s: np.ndarray
    """(B, S) float32."""
    a: np.ndarray
    """(B, A) float32 in [-1, 1]."""
    r: np.ndarray
    """(B,) float32."""
    s_next: np.ndarray
    """(B, S) float32."""
    terminated: np.ndarray
    """(B,) float32, 1 where the episode terminated (no bootstrap)."""
    weight: np.ndarray
    """(B,) float32 importance weights (1 for uniform sampling)."""


class SumTree:
    """Sums over ``capacity`` non-negative leaves; vectorised prefix-sum search."""

    def __init__(self, capacity: int) -> None:
        self.size = 1 << max(0, int(capacity - 1).bit_length())
        self.tree = np.zeros(2 * self.size)

    @property
    def total(self) -> float:
        return float(self.tree[1])

    def leaves(self, n: int) -> np.ndarray:
        return self.tree[self.size:self.size + n]

    def set(self, idx: np.ndarray, values: np.ndarray) -> None:
        """Set leaves `idx` to `values` and recompute their ancestors exactly."""
        node = np.asarray(idx, np.int64) + self.size
        self.tree[node] = values
        node = np.unique(node >> 1)
        while node[0] >= 1:
            self.tree[node] = self.tree[2 * node] + self.tree[2 * node + 1]
            if node[0] == 1:
                break
            node = np.unique(node >> 1)

    def find(self, mass: np.ndarray) -> np.ndarray:
        """For each prefix mass u in [0, total), the leaf i with cumsum[i-1] <= u < cumsum[i]."""
        u = np.array(mass, np.float64)
        node = np.ones(u.shape, np.int64)
        while node[0] < self.size:
            left = 2 * node
            lv = self.tree[left]
            right = u >= lv
            u -= np.where(right, lv, 0.0)
            node = left + right
        return node - self.size


class PrioritizedReplay:
    """Expert + online transitions with proportional prioritised sampling.

    Args:
        capacity: total slots (expert + online) [transitions].
        state_dim, action_dim: S and A.
        alpha: priority exponent (0 = uniform).
        eps: priority floor added to every |TD error|.
        eps_expert: extra priority of expert transitions (DDPGfD's eps_D).
        seed: sampling RNG seed.
    """

    def __init__(self, capacity: int, state_dim: int, action_dim: int, *, alpha: float = 0.6,
                 eps: float = 1e-3, eps_expert: float = 0.1, seed: int = 0) -> None:
        if capacity < 1:
            raise ValueError(f"buffer capacity must be >= 1, got {capacity}")
        self.capacity, self.alpha, self.eps, self.eps_expert = capacity, alpha, eps, eps_expert
        self.data = {"s": np.zeros((capacity, state_dim), np.float32),
                     "a": np.zeros((capacity, action_dim), np.float32),
                     "r": np.zeros(capacity, np.float32),
                     "s_next": np.zeros((capacity, state_dim), np.float32),
                     "terminated": np.zeros(capacity, np.float32)}
        self.expert = np.zeros(capacity, bool)
        self.tree = SumTree(capacity)
        self.n_expert = 0
        self.size = 0
        self._next = 0
        self.max_priority = 1.0
        self.rng = np.random.default_rng(seed)

    def __len__(self) -> int:
        return self.size

    @property
    def n_online(self) -> int:
        return self.size - self.n_expert

    def add_expert(self, tr: dict[str, np.ndarray]) -> None:
        """Store the dataset's transitions permanently (before any online data)."""
        if self.size:
            raise ValueError("expert transitions must be added to an empty buffer")
        n = len(tr["r"])
        if n >= self.capacity:
            raise ValueError(f"buffer capacity {self.capacity} leaves no room for online data "
                             f"after {n} expert transitions")
        self._write(np.arange(n), tr, expert=True)
        self.n_expert = self.size = self._next = n

    def add(self, tr: dict[str, np.ndarray]) -> None:
        """Append online transitions (ring over the non-expert slots)."""
        n = len(tr["r"])
        room = self.capacity - self.n_expert
        if n > room:
            raise ValueError(f"{n} transitions do not fit in {room} online slots")
        idx = self.n_expert + (self._next - self.n_expert + np.arange(n)) % room
        self._write(idx, tr, expert=False)
        self._next = int(idx[-1]) + 1
        self.size = min(self.capacity, self.size + n)

    def _write(self, idx: np.ndarray, tr: dict[str, np.ndarray], expert: bool) -> None:
        for k in FIELDS:
            self.data[k][idx] = tr[k]
        self.expert[idx] = expert
        base = self.max_priority + (self.eps_expert if expert else 0.0)
        self.tree.set(idx, np.full(len(idx), base ** self.alpha))

    def probabilities(self) -> np.ndarray:
        """(size,) sampling probability P(i) of every stored transition."""
        p = self.tree.leaves(self.size)
        return p / p.sum()

    def sample(self, batch: int, beta: float) -> Batch:
        """B transitions by stratified proportional sampling, with IS weights."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty buffer")
        total = self.tree.total
        u = (np.arange(batch) + self.rng.random(batch)) * (total / batch)
        idx = np.minimum(self.tree.find(np.minimum(u, np.nextafter(total, 0))), self.size - 1)
        leaves = self.tree.leaves(self.size)
        p = leaves[idx] / total
        p_min = leaves.min() / total
        weight = (p / p_min) ** -beta  # = (n p)^-beta / (n p_min)^-beta
        return self._batch(idx, weight)

    def sample_split(self, batch: int, expert_fraction: float) -> Batch:
        """Uniform sampling with round(B * expert_fraction) expert and the rest online."""
        n_exp = int(round(batch * expert_fraction)) if self.n_online else batch
        if self.n_expert == 0:
            n_exp = 0
        parts = []
        if n_exp:
            parts.append(self.rng.integers(0, self.n_expert, n_exp))
        if batch - n_exp:
            parts.append(self.rng.integers(self.n_expert, self.size, batch - n_exp))
        return self._batch(np.concatenate(parts), np.ones(batch))

    def _batch(self, idx: np.ndarray, weight: np.ndarray) -> Batch:
        d = self.data
        return Batch(idx, d["s"][idx], d["a"][idx], d["r"][idx], d["s_next"][idx],
                     d["terminated"][idx], weight.astype(np.float32))

    def update_priorities(self, idx: np.ndarray, td_error: np.ndarray) -> None:
        """Set p_i = |delta_i| + eps (+ eps_expert for expert slots) for sampled slots."""
        if self.alpha == 0:
            return
        p = np.abs(np.asarray(td_error, np.float64)) + self.eps
        p = p + self.eps_expert * self.expert[idx]
        if not np.isfinite(p).all():
            raise FloatingPointError("non-finite TD error in priority update")
        self.max_priority = max(self.max_priority, float(p.max()))
        self.tree.set(idx, p ** self.alpha)  # duplicate idx: the last value wins
