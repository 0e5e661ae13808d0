"""SAC (Haarnoja et al. 2018) with twin critics and a learned temperature.

One update (`SAC.update`):

1. target:  y = r + gamma (1 - terminated) (min_k Q'_k(s', a') - alpha log pi(a'|s')),
   a' ~ pi(.|s') (the current policy; the paper's eq. 5 writes a target actor, standard
   SAC and this file use the current one);
2. critics: minimise sum_k mean_i w_i (Q_k(s_i, a_i) - y_i)^2;
3. actor:   minimise mean (alpha log pi(a|s) - min_k Q_k(s, a)), a ~ pi(.|s) reparameterised;
4. temperature: minimise -log alpha · mean (log pi(a|s) + target_entropy) (if autotuned);
5. Polyak-average the critic targets every update.

The deterministic action tanh(mean) is what is exported and evaluated.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch

from baselines.nets import ACTION_DIM, Critics, GaussianActor
from baselines.td3 import adam, autocast, matmul_dtype


@dataclass(frozen=True)
class Args:
    """Hyperparameters of SAC (defaults: Haarnoja et al. 2018, v2 with autotuning)."""

    init_alpha: float = 0.1
    """Initial entropy temperature alpha [reward units per nat]."""
    autotune: bool = True
    """Learn alpha so that the policy entropy tracks `target_entropy`."""
    target_entropy: float = -float(ACTION_DIM)
    """Target entropy [nats] (default -|A| = -2)."""


class SAC:
    """SAC's networks, optimisers and update."""

    variant = "sac"
    policy_freq = 1

    def __init__(self, args: Args, state_dim: int, *, actor_lr: float, critic_lr: float,
                 gamma: float, tau: float, layer_norm: bool = False,
                 precision: str = "fp32") -> None:
        self.args, self.gamma, self.tau = args, gamma, tau
        self.lowp = matmul_dtype(precision)  # through torch.autocast (autograd)
        self.actor = GaussianActor(state_dim)
        self.critics = Critics(state_dim, n_critics=2, layer_norm=layer_norm)
        self.critics_target = Critics(state_dim, n_critics=2, layer_norm=layer_norm)
        self.critics_target.load_state_dict(self.critics.state_dict())
        for p in self.critics_target.parameters():
            p.requires_grad_(False)
        self.log_alpha = torch.nn.Parameter(torch.tensor(float(args.init_alpha)).log())
        self.actor_opt = adam(list(self.actor.parameters()), actor_lr)
        self.critic_opt = adam(list(self.critics.parameters()), critic_lr)
        self.alpha_opt = adam([self.log_alpha], actor_lr)
        self._online = list(self.critics.parameters())
        self._target = list(self.critics_target.parameters())
        self._actor_params = list(self.actor.parameters())
        self.n_updates = 0

    def start_online(self) -> None:
        """The switch to the online phase (nothing changes for SAC)."""

    def set_normalizer(self, mean: Any, std: Any) -> None:
        for net in (self.actor, self.critics, self.critics_target):
            net.norm.set(mean, std)

    def update(self, b: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """One gradient step; returns detached tensors as `TD3.update` does."""
        if self.lowp is None:
            return self._update(b)
        with autocast(self.lowp):  # bf16: report float32 all the same
            return {k: v.float() for k, v in self._update(b).items()}

    def _update(self, b: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        alpha = self.log_alpha.detach().exp()
        with torch.no_grad():
            a_next, logp_next = self.actor.sample(b["s_next"])
            q_next = self.critics_target(b["s_next"], a_next).amin(0) - alpha * logp_next
            y = b["r"] + self.gamma * (1.0 - b["terminated"]) * q_next
        q = self.critics(b["s"], b["a"])
        td = q - y
        critic_loss = (td.square() * b["weight"]).mean(1).sum()
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()

        a_pi, logp = self.actor.sample(b["s"])
        actor_loss = (alpha * logp - self.critics(b["s"], a_pi).amin(0)).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward(inputs=self._actor_params)
        self.actor_opt.step()
        if self.args.autotune:
            alpha_loss = -(self.log_alpha * (logp.detach() + self.args.target_entropy)).mean()
            self.alpha_opt.zero_grad(set_to_none=True)
            alpha_loss.backward()
            self.alpha_opt.step()
        with torch.no_grad():
            torch._foreach_lerp_(self._target, self._online, self.tau)
        self.n_updates += 1
        return {"critic_loss": critic_loss.detach(), "actor_loss": actor_loss.detach(),
                "q": q[0].detach().mean(), "td": td.detach().abs().mean(0)}

    @torch.no_grad()
    def act(self, s: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """Exploration actions (N, 2) sampled from the policy."""
        return self.actor.sample(s)[0]

    def modules(self) -> dict[str, Any]:
        return {"actor": self.actor, "critics": self.critics,
                "critics_target": self.critics_target, "actor_opt": self.actor_opt,
                "critic_opt": self.critic_opt, "alpha_opt": self.alpha_opt,
                "log_alpha": self.log_alpha}
