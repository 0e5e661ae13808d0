"""The reference networks (paper, "Network architecture") and their export.

- `Actor`: state (B, 40) -> 256 -> 256 -> 256 -> action (B, 2), ReLU, tanh output.
  The state is normalised inside (``(s - mean) / std``, fixed buffers) and the
  normalisation is folded into the first layer on export, so the exported MLP reads the
  raw state like any weights-only submission (`navdata.eval.mlp`).
- `GaussianActor`: the same trunk with a 256 -> 4 head (mean, log std) for SAC; its
  deterministic action tanh(mean) exports as the same 40-256-256-256-2 MLP.
- `Critics`: K critics (K = 2 twin critics for TD3/SAC, 1 for DDPG) whose state and
  action each pass through a 128 layer, are concatenated to 256, then 256 -> 256 -> 1.
  All K critics are evaluated together: their weights are stacked (K, in, out) and every
  layer is one `torch.baddbmm` (the state and action branches are one block-diagonal
  layer), so twin critics cost the kernels of one. Optional
  LayerNorm after the concatenation and the hidden layer (the RLPD regime).

Low precision (``--precision bf16``): the hand-written passes (`Actor.forward_saved`,
`Actor.backward_by_hand`, `Critics.td_backward`, `Critics.q1_action_grad`, and `forward`
given `matmul_weights`) take the weights in the dtype each layer's matmul runs in
(`matmul_weights`): the wide layers (both sides >= `LOWP_MIN_WIDTH`: the 256 x 256 ones)
in bfloat16, everything else in float32. Parameters, optimiser state, biases' gradients,
losses and TD errors stay float32; a wide layer's input, output and weight gradient are
rounded to bfloat16 (its products accumulate in float32), as under `torch.autocast`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

STATE_HIDDEN = 128
"""Width of the critic's state and action branches (half the hidden width)."""
HIDDEN = 256
"""Hidden width of actor and critic (paper: 256)."""
ACTOR_LAYERS = (256, 256, 256)
ACTION_DIM = 2
LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


class Normalizer(nn.Module):
    """Fixed per-dimension state normalisation ``(s - mean) / std`` (buffers, saved)."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("std", torch.ones(dim))

    def set(self, mean: np.ndarray, std: np.ndarray) -> None:
        self.mean.copy_(torch.as_tensor(mean, dtype=torch.float32))
        self.std.copy_(torch.as_tensor(np.maximum(std, 1e-3), dtype=torch.float32))

    def forward(self, s: torch.Tensor) -> torch.Tensor:
        return (s - self.mean) / self.std


LOWP_MIN_WIDTH = 128
"""A layer whose input and output widths are both at least this runs its matmuls in the
low-precision dtype when one is asked for: the 256 x 256 layers (94 % of an update's
matmul FLOPs by `benchmarks/train_throughput.py`'s `update_matmuls`). Narrow layers
(40 or 42 inputs, 1 or 2 outputs) stay float32: bfloat16 is no faster there on this CPU
(docs/bench/train.md)."""


def _cast_pair(w: torch.Tensor, b: torch.Tensor, lowp: torch.dtype | None
               ) -> tuple[torch.Tensor, torch.Tensor]:
    """A layer's (weight, bias) in the dtype its matmul runs in: `lowp` if given and the
    layer is wide (both of the weight's last two sides >= `LOWP_MIN_WIDTH`), else as is."""
    if lowp is None or min(w.shape[-2:]) < LOWP_MIN_WIDTH:
        return w, b
    return w.to(lowp), b.to(lowp)


def _mm_into(out: torch.Tensor, fn: Any, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """``out = fn(x, y)`` (a matmul) written into `out`: in place when the dtypes agree,
    else computed in x's dtype and cast into `out` (a low-precision weight gradient)."""
    if x.dtype == out.dtype:
        return fn(x, y, out=out)
    return out.copy_(fn(x, y))


def _mlp(sizes: list[int]) -> nn.ModuleList:
    return nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes[:-1], sizes[1:], strict=True))


class Actor(nn.Module):
    """Deterministic actor: tanh(MLP(normalise(s))) in [-1, 1]² (TD3, DDPG, TD3+BC)."""

    def __init__(self, state_dim: int, hidden: tuple[int, ...] = ACTOR_LAYERS,
                 out_dim: int = ACTION_DIM) -> None:
        super().__init__()
        self.state_dim = state_dim
        self.norm = Normalizer(state_dim)
        self.layers = _mlp([state_dim, *hidden, out_dim])

    def trunk(self, s: torch.Tensor) -> torch.Tensor:
        x = self.norm(s)
        for layer in self.layers[:-1]:
            x = F.relu(layer(x))
        return self.layers[-1](x)

    def forward(self, s: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.trunk(s))

    def export_weights(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """(weight (out, in), bias) per layer with the normalisation folded into layer 0."""
        return fold_normalizer(self.layers, self.norm, ACTION_DIM)

    def matmul_weights(self, lowp: torch.dtype | None = None
                       ) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """(weight (out, in), bias) of every layer in the dtype its matmul runs in (`_cast_pair`):
        the parameters themselves without `lowp`, copies in it of the wide layers with."""
        return [_cast_pair(m.weight, m.bias, lowp) for m in self.layers]

    @torch.no_grad()
    def forward_saved(self, s: torch.Tensor,
                      ws: list[tuple[torch.Tensor, torch.Tensor]] | None = None
                      ) -> list[torch.Tensor]:
        """[normalised s (B, S), hidden ReLU outputs (B, 256)..., action (B, 2)]: `forward`
        keeping what `backward_by_hand` needs, each layer's input in its matmul's dtype
        (`ws`, from `matmul_weights`; default: float32 throughout)."""
        ws = ws or self.matmul_weights()
        xs = [self.norm(s)]
        for i, (w, b) in enumerate(ws):
            x = xs[i] = xs[i].to(w.dtype)
            y = torch.addmm(b, x, w.t())
            xs.append(y.relu_() if i < len(ws) - 1 else y.tanh_().float())
        return xs

    @torch.no_grad()
    def backward_by_hand(self, xs: list[torch.Tensor], d_action: torch.Tensor,
                         ws: list[tuple[torch.Tensor, torch.Tensor]] | None = None) -> None:
        """Write d(loss)/d(parameters) into ``.grad`` given d(loss)/d(action) (B, 2) and
        `forward_saved`'s activations made with the same `ws` (the same gradient as
        autograd; tests/baselines)."""
        ws = ws or self.matmul_weights()
        d = d_action * (1.0 - xs[-1].square())  # through tanh
        for i in range(len(self.layers) - 1, -1, -1):
            layer, w = self.layers[i], ws[i][0]
            for p in (layer.weight, layer.bias):
                if p.grad is None:
                    p.grad = torch.empty_like(p)
            torch.sum(d, 0, dtype=layer.bias.grad.dtype, out=layer.bias.grad)
            d = d.to(w.dtype)
            _mm_into(layer.weight.grad, torch.mm, d.t(), xs[i])
            if i:
                d = torch.ops.aten.threshold_backward(d @ w, xs[i], 0)

    @property
    def layer_sizes(self) -> list[int]:
        return [self.state_dim] + [m.out_features for m in self.layers[:-1]] + [ACTION_DIM]


class GaussianActor(Actor):
    """SAC actor: tanh-squashed Gaussian; head outputs (mean (2), log std (2))."""

    def __init__(self, state_dim: int, hidden: tuple[int, ...] = ACTOR_LAYERS) -> None:
        super().__init__(state_dim, hidden, 2 * ACTION_DIM)

    def forward(self, s: torch.Tensor) -> torch.Tensor:
        """The deterministic (evaluation) action tanh(mean)."""
        return torch.tanh(self.trunk(s)[..., :ACTION_DIM])

    def sample(self, s: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Reparameterised action (B, 2) and its log-probability (B,) under the squash."""
        out = self.trunk(s)
        mean, log_std = out[..., :ACTION_DIM], out[..., ACTION_DIM:]
        log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (torch.tanh(log_std) + 1)
        std = log_std.exp()
        u = mean + std * torch.randn_like(mean)
        a = torch.tanh(u)
        logp = (-0.5 * ((u - mean) / std) ** 2 - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
        logp = logp - (2 * (math.log(2) - u - F.softplus(-2 * u))).sum(-1)
        return a, logp


def fold_normalizer(layers: nn.ModuleList, norm: Normalizer, out_rows: int
                    ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Export `layers` as numpy (W, b) with ``W0 (s - m) / sd + b0 = (W0 / sd) s + b0'``;
    the last layer keeps its first `out_rows` outputs (the mean, for SAC)."""
    out = []
    with torch.no_grad():
        for i, layer in enumerate(layers):
            w = layer.weight.detach().double()
            b = layer.bias.detach().double()
            if i == 0:
                sd, m = norm.std.double(), norm.mean.double()
                w = w / sd
                b = b - w @ m
            if i == len(layers) - 1:
                w, b = w[:out_rows], b[:out_rows]
            out.append((w.float().numpy().copy(), b.float().numpy().copy()))
    return out


class Critics(nn.Module):
    """K Q-networks evaluated as one batched matmul per layer.

    Shapes: ``forward(s (B, S), a (B, A)) -> q (K, B)``.
    Per critic: hs = relu(s Ws + bs) (128), ha = relu(a Wa + ba) (128),
    h = [hs, ha] (256, LayerNorm optional), h2 = relu(h W2 + b2) (256), q = h2 W3 + b3.
    """

    def __init__(self, state_dim: int, action_dim: int = ACTION_DIM, n_critics: int = 2,
                 layer_norm: bool = False) -> None:
        super().__init__()
        self.k, self.state_dim, self.action_dim = n_critics, state_dim, action_dim
        self.layer_norm = layer_norm
        self.norm = Normalizer(state_dim)
        # The state and action branches are one block-diagonal layer: input [s, a] (S + A),
        # weight (K, S + A, 256) masked to [[Ws, 0], [0, Wa]], so both branches and the
        # concatenation are one baddbmm (the mask also zeroes the off-block gradients).
        mask = torch.zeros(1, state_dim + action_dim, HIDDEN)
        mask[:, :state_dim, :STATE_HIDDEN] = 1.0
        mask[:, state_dim:, STATE_HIDDEN:] = 1.0
        self.register_buffer("mask", mask)
        fan_in = torch.cat([torch.full((state_dim, 1), float(state_dim)),
                            torch.full((action_dim, 1), float(action_dim))])
        w_in = (torch.rand(n_critics, state_dim + action_dim, HIDDEN) * 2 - 1) / fan_in.sqrt()
        b_fan = torch.cat([torch.full((STATE_HIDDEN,), float(state_dim)),
                           torch.full((HIDDEN - STATE_HIDDEN,), float(action_dim))])
        b_in = (torch.rand(n_critics, 1, HIDDEN) * 2 - 1) / b_fan.sqrt()
        self.w_in = nn.Parameter(w_in * mask)
        self.b_in = nn.Parameter(b_in)
        for name, (fan_in_, fan_out) in {"h": (HIDDEN, HIDDEN), "q": (HIDDEN, 1)}.items():
            bound = 1.0 / math.sqrt(fan_in_)  # nn.Linear's default init, per critic
            w = torch.empty(n_critics, fan_in_, fan_out).uniform_(-bound, bound)
            b = torch.empty(n_critics, 1, fan_out).uniform_(-bound, bound)
            self.register_parameter(f"w_{name}", nn.Parameter(w))
            self.register_parameter(f"b_{name}", nn.Parameter(b))
        if layer_norm:
            self.ln1 = nn.Parameter(torch.ones(n_critics, 1, HIDDEN))
            self.ln1_b = nn.Parameter(torch.zeros(n_critics, 1, HIDDEN))
            self.ln2 = nn.Parameter(torch.ones(n_critics, 1, HIDDEN))
            self.ln2_b = nn.Parameter(torch.zeros(n_critics, 1, HIDDEN))

    def forward(self, s: torch.Tensor, a: torch.Tensor, first: int | None = None,
                ws: list[torch.Tensor] | None = None) -> torch.Tensor:
        """Q (K, B) of every critic, or of the first `first` critics only (the actor's Q_1).
        With `ws` (`matmul_weights(lowp, first)`, no LayerNorm): the hand-written pass in
        those weights' dtypes (no autograd)."""
        if ws is not None:
            return self._trunk(self._input(s, a, ws), ws)[-1].squeeze(-1)
        k = self.k if first is None else first
        p = [t if first is None else t[:first] for t in self._stacked()]
        b = s.shape[0]
        x = torch.cat([self.norm(s), a], dim=-1).unsqueeze(0).expand(k, b, -1)
        h = torch.baddbmm(p[1], x, p[0] * self.mask).relu_()
        if self.layer_norm:
            h = F.layer_norm(h, (HIDDEN,)) * p[6] + p[7]
        h = torch.baddbmm(p[3], h, p[2])
        if self.layer_norm:
            h = F.layer_norm(h, (HIDDEN,)) * p[8] + p[9]
        return torch.baddbmm(p[5], h.relu_(), p[4]).squeeze(-1)

    def _stacked(self) -> list[torch.Tensor]:
        ps = [self.w_in, self.b_in, self.w_h, self.b_h, self.w_q, self.b_q]
        return ps + ([self.ln1, self.ln1_b, self.ln2, self.ln2_b] if self.layer_norm else [])

    @torch.no_grad()
    def matmul_weights(self, lowp: torch.dtype | None = None, first: int | None = None
                       ) -> list[torch.Tensor]:
        """[w_in (masked), b_in, w_h, b_h, w_q, b_q] stacked (K, ...) for the first `first`
        critics (default all), each in the dtype its matmul runs in (`_cast_pair`: the hidden
        256 x 256 layer in `lowp` if given; the rest float32). Without LayerNorm."""
        if self.layer_norm:
            raise ValueError("the hand-written critic passes have no LayerNorm")
        p = [t if first is None else t[:first] for t in self._stacked()]
        p[0] = p[0] * self.mask
        return [p[0], p[1], *_cast_pair(p[2], p[3], lowp), p[4], p[5]]

    def _input(self, s: torch.Tensor, a: torch.Tensor, p: list[torch.Tensor]) -> torch.Tensor:
        """[normalised s, a] (K, B, S + A) for the K critics of `p`."""
        return torch.cat([self.norm(s), a], dim=-1).unsqueeze(0).expand(p[0].shape[0],
                                                                         s.shape[0], -1)

    @staticmethod
    def _trunk(x: torch.Tensor, p: list[torch.Tensor]) -> list[torch.Tensor]:
        """[h1, h2, q (K, B, 1)] of the hand-written pass; h1 and h2 in the dtype of the
        matmul that reads them (a ReLU's sign survives the rounding, so they are also the
        backward's masks)."""
        h1 = torch.baddbmm(p[1], x, p[0]).relu_().to(p[2].dtype)
        h2 = torch.baddbmm(p[3], h1, p[2]).relu_().to(p[4].dtype)
        return [h1, h2, torch.baddbmm(p[5], h2, p[4])]

    @torch.no_grad()
    def td_backward(self, s: torch.Tensor, a: torch.Tensor, y: torch.Tensor,
                    weight: torch.Tensor, lowp: torch.dtype | None = None
                    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The critic loss ``sum_k mean_i w_i (Q_k(s_i, a_i) - y_i)^2`` and its gradient,
        written into every parameter's ``.grad`` by hand (no autograd graph).

        Shapes: s (B, S), a (B, A), y (B,), weight (B,) -> (loss (), td = Q - y (K, B)).
        The same gradient as ``loss.backward()`` through `forward` (tests/baselines), at
        fewer kernels: ReLU masks via ``threshold_backward``, the gradients written in
        place with ``out=``; the wide layer in `lowp` if given (`matmul_weights`).
        Without LayerNorm only (`TD3` uses autograd otherwise).
        """
        p = self.matmul_weights(lowp)
        b = s.shape[0]
        x = self._input(s, a, p)
        h1, h2, q = self._trunk(x, p)
        td = q.squeeze(-1).sub_(y)  # (K, B)
        wtd = td * weight
        loss = (wtd * td).mean(1).sum()
        dq = wtd.mul_(2.0 / b).unsqueeze(-1)  # (K, B, 1)
        g = [p.grad if p.grad is not None else torch.empty_like(p) for p in self._stacked()]
        torch.bmm(h2.transpose(1, 2), dq, out=g[4])
        torch.sum(dq, 1, keepdim=True, out=g[5])
        dh = torch.ops.aten.threshold_backward(dq * p[4].transpose(1, 2), h2, 0)  # outer
        torch.sum(dh, 1, keepdim=True, out=g[3])
        dh = dh.to(p[2].dtype)
        _mm_into(g[2], torch.bmm, h1.transpose(1, 2), dh)
        dh = torch.ops.aten.threshold_backward(torch.bmm(dh, p[2].transpose(1, 2)), h1, 0)
        dh = dh.to(x.dtype)
        torch.bmm(x.transpose(1, 2), dh, out=g[0]).mul_(self.mask)
        torch.sum(dh, 1, keepdim=True, out=g[1])
        for p_, gp in zip(self._stacked(), g, strict=True):
            p_.grad = gp
        return loss, td

    @torch.no_grad()
    def q1_action_grad(self, s: torch.Tensor, a: torch.Tensor, coef: float | torch.Tensor,
                       lowp: torch.dtype | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Q_1(s, a) (B,) and ``coef * dQ_1/da`` (B, A), by hand (no weight gradients).

        What the actor step needs: ``d(coef * sum_i Q_1(s_i, a_i))/da``. Without LayerNorm;
        the wide layer in `lowp` if given.
        """
        w_in, b_in, w_h, b_h, w_q, b_q = (t[0] for t in self.matmul_weights(lowp, first=1))
        x = torch.cat([self.norm(s), a], dim=-1)
        h1 = torch.addmm(b_in, x, w_in).relu_().to(w_h.dtype)
        h2 = torch.addmm(b_h, h1, w_h).relu_().to(w_q.dtype)
        q = torch.addmm(b_q, h2, w_q).squeeze(-1)
        dh = torch.ops.aten.threshold_backward(
            (w_q.t() * coef).expand(h2.shape[0], -1), h2, 0).to(w_h.dtype)
        dh = torch.ops.aten.threshold_backward(dh @ w_h.t(), h1, 0).to(w_in.dtype)
        return q, dh @ w_in[self.state_dim:].t()

    def branches(self, k: int) -> tuple[torch.Tensor, ...]:
        """Critic k's (Ws (S, 128), bs, Wa (A, 128), ba) as separate layers."""
        s, h = self.state_dim, STATE_HIDDEN
        w, b = self.w_in[k], self.b_in[k, 0]
        return w[:s, :h], b[:h], w[s:, h:], b[h:]


def architecture(actor: nn.Module, critics: Critics) -> dict[str, Any]:
    """What must match for a checkpoint to load into these networks."""
    return {"actor": type(actor).__name__, "actor_layers": actor.layer_sizes,
            "critics": critics.k, "critic_layer_norm": critics.layer_norm,
            "state_dim": critics.state_dim, "action_dim": critics.action_dim}


def mlp_config(actor: Actor) -> dict[str, Any]:
    """The weights-only submission config (`navdata.eval.mlp`) of an exported actor."""
    return {"architecture": "mlp", "layers": actor.layer_sizes, "activation": "relu",
            "output": "tanh", "inputs": "state"}
