"""TD3 (Fujimoto et al. 2018), DDPG (Lillicrap et al. 2015) and TD3+BC (Fujimoto & Gu 2021).

One update (`TD3.update`), read top to bottom:

1. target:  y = r + gamma (1 - terminated) min_k Q'_k(s', clip(pi'(s') + eps, -1, 1)),
   eps ~ clip(N(0, policy_noise), -noise_clip, noise_clip) (TD3; DDPG: no noise, K = 1);
2. critics: minimise sum_k mean_i w_i (Q_k(s_i, a_i) - y_i)^2 (w: importance weights of
   prioritized replay, 1 otherwise); |Q - y| averaged over critics is the new priority;
3. every `policy_freq` updates, the actor: minimise -mean Q_1(s, pi(s)) (TD3, DDPG) or
   -lambda mean Q_1(s, pi(s)) + mean (pi(s) - a)^2 with lambda = alpha / mean |Q_1| (TD3+BC),
   then Polyak-average the targets: theta' <- theta' + tau (theta - theta').

Speed (see docs/bench/train.md): both critics are one stacked module (one `baddbmm` per
layer for both); without LayerNorm the critic loss gradient, the actor's dQ_1/da and the
actor's backward are written by hand (`Critics.td_backward`, `Critics.q1_action_grad`,
`Actor.backward_by_hand`: no autograd graph, no critic weight gradients in the actor step)
and the fused Adam kernel is called directly (`adam_step`); the Polyak step is one
`_foreach_lerp_`, and `update` returns tensors (no `.item()`), so the caller syncs only
when it logs. ``_manual = False`` (LayerNorm) takes the autograd path, same algorithm.
``precision="bf16"`` runs the 256 x 256 layers' matmuls in bfloat16 (`baselines.nets`:
float32 parameters, optimiser state and losses; the autograd path under `torch.autocast`).
"""

from __future__ import annotations

import contextlib
import logging
from dataclasses import dataclass
from typing import Any

import torch

from baselines.nets import Actor, Critics

VARIANTS = ("td3", "ddpg", "td3bc")
PRECISIONS = {"fp32": None, "bf16": torch.bfloat16}
"""Matmul precision of the updates: the dtype of the wide layers' matmuls (None: float32)."""

log = logging.getLogger("baselines.td3")


def matmul_dtype(precision: str) -> torch.dtype | None:
    """The low-precision matmul dtype of `precision` (None for fp32), with a warning where
    the CPU has no bfloat16 matmul units (AMX or AVX512-BF16): there it is emulated and
    slower than float32."""
    if precision not in PRECISIONS:
        raise ValueError(f"unknown precision {precision!r} (known: {', '.join(PRECISIONS)})")
    lowp = PRECISIONS[precision]
    if lowp is not None and not (torch.cpu._is_amx_tile_supported()
                                 or torch.cpu._is_avx512_bf16_supported()):
        log.warning("precision %s: this CPU has no AMX or AVX512-BF16, so bfloat16 matmuls "
                    "are emulated and likely slower than fp32", precision)
    return lowp


def autocast(lowp: torch.dtype | None) -> contextlib.AbstractContextManager:
    """`torch.autocast` to `lowp` on the CPU for the autograd paths, or nothing."""
    if lowp is None:
        return contextlib.nullcontext()
    return torch.autocast("cpu", dtype=lowp)


@dataclass(frozen=True)
class Args:
    """Hyperparameters of the TD3 family (defaults: TD3 paper; TD3+BC paper for bc_alpha)."""

    policy_noise: float = 0.2
    """Std of the target policy smoothing noise [action units, actions in [-1, 1]] (TD3)."""
    noise_clip: float = 0.5
    """Clip of the target policy smoothing noise [action units] (TD3)."""
    policy_freq: int = 2
    """Critic updates per actor and target update (TD3's delay d; DDPG uses 1)."""
    exploration_noise: float = 0.1
    """Std of the Gaussian noise added to online actions [action units]."""
    bc_alpha: float = 2.5
    """TD3+BC's alpha: lambda = alpha / mean|Q| weighs Q against the BC term (0: the actor
    is behaviour cloning, the critics still learn the data's Q)."""
    online_bc_alpha: float = -1.0
    """TD3+BC's alpha from the first online step on (negative: keep bc_alpha); e.g. 0 to
    pre-train by behaviour cloning, then a small alpha to let Q steer fine-tuning."""


def adam(params: list[torch.nn.Parameter], lr: float) -> torch.optim.Adam:
    """Adam over `params`, fused where this torch has it (else foreach)."""
    try:
        return torch.optim.Adam(params, lr=lr, fused=True)
    except (RuntimeError, TypeError):  # older torch without fused CPU Adam
        return torch.optim.Adam(params, lr=lr, foreach=True)


def adam_step(opt: torch.optim.Adam) -> None:
    """`opt.step()` for a one-group fused CPU Adam, without `Optimizer.step`'s Python
    (hooks, grouping, checks): the same two kernels (step += 1, `_fused_adam_`) on the
    optimiser's own state, so its `state_dict` is unchanged. Anything else (first step,
    missing gradients, amsgrad, tensor lr, ...) goes through `opt.step()`."""
    g = opt.param_groups[0]
    ps = g["params"]
    st = [opt.state.get(p) for p in ps]
    if (len(opt.param_groups) != 1 or not g.get("fused") or g["amsgrad"] or g["maximize"]
            or g.get("decoupled_weight_decay") or g.get("differentiable")
            or isinstance(g["lr"], torch.Tensor)
            or not all(st) or any(p.grad is None for p in ps)):
        opt.step()
        return
    steps = [s["step"] for s in st]
    torch._foreach_add_(steps, 1)
    torch._fused_adam_(ps, [p.grad for p in ps], [s["exp_avg"] for s in st],
                       [s["exp_avg_sq"] for s in st], [], steps, amsgrad=False, lr=g["lr"],
                       beta1=g["betas"][0], beta2=g["betas"][1],
                       weight_decay=g["weight_decay"], eps=g["eps"], maximize=False,
                       grad_scale=None, found_inf=None)


class TD3:
    """The TD3 family's networks, optimisers and update."""

    def __init__(self, variant: str, args: Args, state_dim: int, *, actor_lr: float,
                 critic_lr: float, gamma: float, tau: float, layer_norm: bool = False,
                 precision: str = "fp32") -> None:
        if variant not in VARIANTS:
            raise ValueError(f"unknown TD3-family variant {variant!r} (known: {VARIANTS})")
        self.variant, self.args, self.gamma, self.tau = variant, args, gamma, tau
        self.policy_freq = 1 if variant == "ddpg" else args.policy_freq
        self.actor = Actor(state_dim)
        self.critics = Critics(state_dim, n_critics=1 if variant == "ddpg" else 2,
                               layer_norm=layer_norm)
        self.actor_target = Actor(state_dim)
        self.critics_target = Critics(state_dim, n_critics=self.critics.k, layer_norm=layer_norm)
        self.actor_target.load_state_dict(self.actor.state_dict())
        self.critics_target.load_state_dict(self.critics.state_dict())
        for p in (*self.actor_target.parameters(), *self.critics_target.parameters()):
            p.requires_grad_(False)
        self.actor_opt = adam(list(self.actor.parameters()), actor_lr)
        self.critic_opt = adam(list(self.critics.parameters()), critic_lr)
        self._online = [*self.actor.parameters(), *self.critics.parameters()]
        self._target = [*self.actor_target.parameters(), *self.critics_target.parameters()]
        self._actor_params = list(self.actor.parameters())
        self.n_updates = 0
        self._manual = not layer_norm  # hand-written critic gradients (Critics.td_backward)
        for p in self._online:  # the buffers the hand-written gradients are written into
            p.grad = torch.zeros_like(p)
        self._actor_loss = torch.zeros(())
        self.bc_alpha = args.bc_alpha
        self.lowp = matmul_dtype(precision)

    def start_online(self) -> None:
        """Called at the switch to the online phase: TD3+BC's online alpha takes over."""
        if self.args.online_bc_alpha >= 0:
            self.bc_alpha = self.args.online_bc_alpha

    def set_normalizer(self, mean: Any, std: Any) -> None:
        for net in (self.actor, self.actor_target, self.critics, self.critics_target):
            net.norm.set(mean, std)

    def update(self, b: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """One gradient step on batch `b` (s, a, r, s_next, terminated, weight).

        Returns detached tensors: critic_loss, actor_loss (the last actor step's), q (mean
        Q_1), td (B,) mean |Q_k - y| over critics (the new priorities)."""
        # No autograd in the hand-written update: inference mode skips its bookkeeping. The
        # first update runs under no_grad, so that the optimiser state it creates consists
        # of normal tensors (inference tensors could not be updated outside this mode).
        if self._manual and self.critic_opt.state and self.actor_opt.state:
            with torch.inference_mode():
                return self._update(b)
        if self._manual or self.lowp is None:
            return self._update(b)
        with autocast(self.lowp):  # the autograd path in bf16: report float32 all the same
            return {k: v.float() for k, v in self._update(b).items()}

    def _update(self, b: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        a_args = self.args
        with torch.no_grad():
            if self._manual:
                a_next = self.actor_target.forward_saved(
                    b["s_next"], self.actor_target.matmul_weights(self.lowp))[-1]
            else:
                a_next = self.actor_target(b["s_next"])
            if self.variant != "ddpg":
                noise = (torch.randn_like(a_next) * a_args.policy_noise).clamp_(
                    -a_args.noise_clip, a_args.noise_clip)
                a_next = (a_next + noise).clamp_(-1.0, 1.0)
            ws = self.critics_target.matmul_weights(self.lowp) if self._manual else None
            q_next = self.critics_target(b["s_next"], a_next, ws=ws).amin(0)
            y = b["r"] + self.gamma * (1.0 - b["terminated"]) * q_next
        if self._manual:
            critic_loss, td = self.critics.td_backward(b["s"], b["a"], y, b["weight"],
                                                       self.lowp)
            q0 = td[0] + y
            adam_step(self.critic_opt)
        else:
            q = self.critics(b["s"], b["a"])  # (K, B)
            td = q - y
            critic_loss = (td.square() * b["weight"]).mean(1).sum()
            self.critic_opt.zero_grad(set_to_none=True)
            critic_loss.backward()
            q0 = q[0]
            self.critic_opt.step()
        if self.n_updates % self.policy_freq == 0:  # the first update includes the actor
            self._actor_loss = self._actor_step(b).detach()
            with torch.no_grad():
                torch._foreach_lerp_(self._target, self._online, self.tau)
        self.n_updates += 1
        return {"critic_loss": critic_loss.detach(), "actor_loss": self._actor_loss,
                "q": q0.detach().mean(), "td": td.detach().abs().mean(0)}

    def _actor_step(self, b: dict[str, torch.Tensor]) -> torch.Tensor:
        if self._manual:  # dLoss/dpi through Q_1, then through the actor, by hand
            return self._actor_step_manual(b)
        pi = self.actor(b["s"])
        q_pi = self.critics(b["s"], pi, first=1)[0]  # Q_1 only
        if self.variant == "td3bc":
            lmbda = self.bc_alpha / q_pi.abs().mean().detach()
            loss = -lmbda * q_pi.mean() + (pi - b["a"]).square().mean()
        else:
            loss = -q_pi.mean()
        self.actor_opt.zero_grad(set_to_none=True)
        loss.backward(inputs=self._actor_params)  # no gradients for the critics' weights
        self.actor_opt.step()
        return loss

    @torch.no_grad()
    def _actor_step_manual(self, b: dict[str, torch.Tensor]) -> torch.Tensor:
        ws = self.actor.matmul_weights(self.lowp)
        xs = self.actor.forward_saved(b["s"], ws)
        pi = xs[-1]
        n = pi.shape[0]
        if self.variant == "td3bc":
            q_pi, g = self.critics.q1_action_grad(b["s"], pi, 1.0, self.lowp)
            lmbda = self.bc_alpha / q_pi.abs().mean()
            g.mul_(-lmbda / n)
            bc = pi - b["a"]
            loss = -lmbda * q_pi.mean() + bc.square().mean()
            g.add_(bc, alpha=2.0 / bc.numel())
        else:
            q_pi, g = self.critics.q1_action_grad(b["s"], pi, -1.0 / n, self.lowp)
            loss = -q_pi.mean()
        self.actor.backward_by_hand(xs, g, ws)
        adam_step(self.actor_opt)
        return loss

    @torch.no_grad()
    def act(self, s: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """Exploration actions (N, 2): pi(s) + N(0, exploration_noise), clipped."""
        a = self.actor(s)
        noise = torch.randn(a.shape, generator=generator) * self.args.exploration_noise
        return (a + noise).clamp_(-1.0, 1.0)

    def modules(self) -> dict[str, Any]:
        """Everything a resume needs, by name (networks and optimisers)."""
        return {"actor": self.actor, "critics": self.critics, "actor_target": self.actor_target,
                "critics_target": self.critics_target, "actor_opt": self.actor_opt,
                "critic_opt": self.critic_opt}
