"""The reference networks: shapes, batched critics = separate critics, exact export."""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from baselines.nets import Actor, Critics, GaussianActor, mlp_config
from navdata.eval.mlp import MLPPolicy, load_weights_policy, save_mlp


def _stats(rng):
    return rng.normal(size=40) * 3, rng.uniform(0.1, 4.0, 40)


def test_actor_shape_and_export_with_folded_normalisation(tmp_path):
    rng = np.random.default_rng(0)
    torch.manual_seed(0)
    actor = Actor(40)
    actor.norm.set(*_stats(rng))
    assert actor.layer_sizes == [40, 256, 256, 256, 2]
    s = rng.normal(size=(64, 40)).astype(np.float32) * 3
    with torch.no_grad():
        want = actor(torch.from_numpy(s)).numpy()
    path = save_mlp(tmp_path / "actor.safetensors", actor.export_weights(), mlp_config(actor))
    policy, _ = load_weights_policy(path)
    np.testing.assert_allclose(policy.act({"state": s}), want, atol=1e-5)


def test_sac_export_is_the_deterministic_action():
    torch.manual_seed(1)
    actor = GaussianActor(40)
    s = torch.randn(32, 40)
    w = actor.export_weights()
    assert [x[0].shape for x in w] == [(256, 40), (256, 256), (256, 256), (2, 256)]
    policy = MLPPolicy(w, mlp_config(actor))
    with torch.no_grad():
        want = actor(s).numpy()
        a, logp = actor.sample(s)
    np.testing.assert_allclose(policy.act({"state": s.numpy()}), want, atol=1e-5)
    assert a.shape == (32, 2) and logp.shape == (32,) and a.abs().max() < 1


def test_batched_critics_equal_each_critic_computed_alone():
    torch.manual_seed(2)
    for ln in (False, True):
        c = Critics(40, n_critics=2, layer_norm=ln)
        s, a = torch.randn(16, 40), torch.rand(16, 2) * 2 - 1
        q = c(s, a)
        assert q.shape == (2, 16)
        for k in range(2):
            ws, bs, wa, ba = c.branches(k)
            h = torch.cat([F.relu(c.norm(s) @ ws + bs), F.relu(a @ wa + ba)], 1)
            if ln:
                h = F.layer_norm(h, (256,)) * c.ln1[k] + c.ln1_b[k]
            h = h @ c.w_h[k] + c.b_h[k]
            if ln:
                h = F.layer_norm(h, (256,)) * c.ln2[k] + c.ln2_b[k]
            qk = (F.relu(h) @ c.w_q[k] + c.b_q[k]).squeeze(-1)
            torch.testing.assert_close(q[k], qk, rtol=1e-5, atol=1e-5)
        torch.testing.assert_close(c(s, a, first=1)[0], q[0])
        q.sum().backward()
        off = c.w_in.grad * (1 - c.mask)  # the block-diagonal layer's unused blocks
        assert off.abs().max() == 0 and c.w_in.grad.abs().max() > 0


def test_hand_written_critic_gradients_equal_autograd():
    torch.manual_seed(3)
    rng = np.random.default_rng(3)
    c = Critics(40, n_critics=2)
    c.norm.set(*_stats(rng))
    s, a = torch.randn(64, 40) * 3, torch.rand(64, 2) * 2 - 1
    y, w = torch.randn(64), torch.rand(64) + 0.5
    td = c(s, a) - y
    want_loss = (td.square() * w).mean(1).sum()
    want_loss.backward()
    want = [p.grad.clone() for p in c.parameters()]
    c.zero_grad(set_to_none=False)  # td_backward overwrites existing .grad buffers
    loss, td_hand = c.td_backward(s, a, y, w)
    torch.testing.assert_close(loss, want_loss.detach())
    torch.testing.assert_close(td_hand, td.detach())
    for p, g in zip(c.parameters(), want, strict=True):
        torch.testing.assert_close(p.grad, g, rtol=1e-5, atol=1e-6)
    # the actor's view: Q_1 and coef * dQ_1/da
    a_req = a.clone().requires_grad_(True)
    q1 = c(s, a_req, first=1)[0]
    (-0.25 * q1.sum()).backward(inputs=[a_req])
    q_hand, g_hand = c.q1_action_grad(s, a, -0.25)
    torch.testing.assert_close(q_hand, q1.detach())
    torch.testing.assert_close(g_hand, a_req.grad, rtol=1e-5, atol=1e-6)


def test_td3_update_hand_written_equals_autograd_path():
    from baselines.td3 import TD3, Args

    batch = {"s": torch.randn(32, 40), "a": torch.rand(32, 2) * 2 - 1, "r": torch.randn(32),
             "s_next": torch.randn(32, 40), "terminated": (torch.rand(32) < 0.2).float(),
             "weight": torch.rand(32) + 0.5}
    for variant in ("td3", "td3bc", "ddpg"):
        agents = []
        for manual in (True, False):
            torch.manual_seed(4)
            agent = TD3(variant, Args(), 40, actor_lr=1e-3, critic_lr=1e-3, gamma=0.99,
                        tau=0.005)
            agent._manual = manual
            outs = [agent.update(batch) for _ in range(3)]
            agents.append((agent, outs))
        (m, mo), (r, ro) = agents
        for x, y in zip(mo, ro, strict=True):
            for k in x:
                torch.testing.assert_close(x[k], y[k], rtol=1e-4, atol=1e-5)
        for p, q in zip(m.actor.parameters(), r.actor.parameters(), strict=True):
            torch.testing.assert_close(p, q, rtol=1e-4, atol=2e-5)
        for p, q in zip(m.critics.parameters(), r.critics.parameters(), strict=True):
            torch.testing.assert_close(p, q, rtol=1e-4, atol=2e-5)
        # the updates ran in inference mode; grads and optimiser state stay normal tensors
        m.critics.td_backward(batch["s"], batch["a"], batch["r"], batch["weight"])
        m.critic_opt.zero_grad(set_to_none=False)
        m.critic_opt.step()


def test_hand_written_actor_gradients_equal_autograd():
    torch.manual_seed(5)
    actor = Actor(40)
    actor.norm.set(*_stats(np.random.default_rng(5)))
    s, d = torch.randn(64, 40) * 3, torch.randn(64, 2)
    pi = actor(s)
    (pi * d).sum().backward()
    want = [p.grad.clone() for p in actor.parameters()]
    xs = actor.forward_saved(s)
    torch.testing.assert_close(xs[-1], pi.detach())
    actor.backward_by_hand(xs, d)
    for p, g in zip(actor.parameters(), want, strict=True):
        torch.testing.assert_close(p.grad, g, rtol=1e-5, atol=1e-6)


def test_adam_step_is_bitwise_the_optimizer_step():
    from baselines.td3 import adam, adam_step

    torch.manual_seed(6)
    nets = [Actor(40), Actor(40)]
    nets[1].load_state_dict(nets[0].state_dict())
    opts = [adam(list(n.parameters()), 1e-3) for n in nets]
    for i in range(4):
        grads = [torch.randn_like(p) for p in nets[0].parameters()]
        for net, opt, fast in zip(nets, opts, (True, False), strict=True):
            for p, g in zip(net.parameters(), grads, strict=True):
                p.grad = g.clone()
            adam_step(opt) if fast else opt.step()
        for p, q in zip(nets[0].parameters(), nets[1].parameters(), strict=True):
            assert torch.equal(p, q), i
    sd = [o.state_dict()["state"] for o in opts]
    for k in sd[1]:
        assert all(torch.equal(sd[0][k][n], sd[1][k][n]) for n in sd[1][k])


def _rel_err(got: torch.Tensor, want: torch.Tensor) -> float:
    got, want = got.detach().float(), want.detach()
    return float((got - want).norm() / want.norm().clamp_min(1e-12))


def _grads(net: torch.nn.Module) -> list[torch.Tensor]:
    out = [p.grad.clone() for p in net.parameters()]
    net.zero_grad(set_to_none=True)
    return out


def _no_worse_than_autocast(ours: list[torch.Tensor], autocast: list[torch.Tensor],
                            want: list[torch.Tensor]) -> None:
    """Each of our bfloat16 gradients is float32 and at most 1.25x (+0.005) as far from the
    float32 gradient as `torch.autocast`'s (the relative errors are a few percent: the
    gradients sum rounded products over the batch)."""
    for i, (g, ga, w) in enumerate(zip(ours, autocast, want, strict=True)):
        assert g.dtype == torch.float32, i
        assert _rel_err(g, w) <= 1.25 * _rel_err(ga, w) + 5e-3, (i, _rel_err(g, w),
                                                                 _rel_err(ga, w))


def test_bf16_matmuls_only_in_the_wide_layers_and_no_worse_than_autocast():
    """``precision="bf16"``: the 256 x 256 layers run in bfloat16, everything the optimiser
    sees stays float32, and the hand-written gradients are as close to float32 autograd as
    autograd under `torch.autocast` (bfloat16) is."""
    lowp = torch.bfloat16
    torch.manual_seed(7)
    rng = np.random.default_rng(7)
    c = Critics(40, n_critics=2)
    c.norm.set(*_stats(rng))
    p = c.matmul_weights(lowp)
    assert [t.dtype for t in p] == [torch.float32] * 2 + [lowp] * 2 + [torch.float32] * 2
    assert all(t.dtype == torch.float32 for t in c.matmul_weights())
    s, a = torch.randn(256, 40) * 3, torch.rand(256, 2) * 2 - 1
    y, w = torch.randn(256) * 5, torch.rand(256) + 0.5
    td = c(s, a) - y
    want_loss = (td.square() * w).mean(1).sum()
    want_loss.backward()
    want = _grads(c)
    with torch.autocast("cpu", dtype=lowp):
        td_ac = c(s, a).float() - y
    (td_ac.square() * w).mean(1).sum().backward()
    autocast = _grads(c)
    for q in c.parameters():
        q.grad = torch.zeros_like(q)
    loss, td_hand = c.td_backward(s, a, y, w, lowp)
    assert loss.dtype == td_hand.dtype == torch.float32
    assert abs(float(loss / want_loss.detach()) - 1) < 2e-2
    assert _rel_err(td_hand, td.detach()) <= 1.25 * _rel_err(td_ac.detach(), td.detach())
    _no_worse_than_autocast(_grads(c), autocast, want)
    # the actor's dQ_1/da, and the target critics' forward with the same weights
    a_req = a.clone().requires_grad_(True)
    q1 = c(s, a_req, first=1)[0]
    (-0.25 * q1.sum()).backward(inputs=[a_req])
    a_ac = a.clone().requires_grad_(True)
    with torch.autocast("cpu", dtype=lowp):
        q1_ac = c(s, a_ac, first=1)[0].float()
    (-0.25 * q1_ac.sum()).backward(inputs=[a_ac])
    q_hand, g_hand = c.q1_action_grad(s, a, -0.25, lowp)
    assert q_hand.dtype == g_hand.dtype == torch.float32
    _no_worse_than_autocast([q_hand, g_hand], [q1_ac.detach(), a_ac.grad],
                            [q1.detach(), a_req.grad])
    with torch.no_grad(), torch.autocast("cpu", dtype=lowp):
        q_ac = c(s, a).float()
    _no_worse_than_autocast([c(s, a, ws=p)], [q_ac], [td.detach() + y])

    actor = Actor(40)
    actor.norm.set(*_stats(rng))
    ws = actor.matmul_weights(lowp)
    assert [x[0].dtype for x in ws] == [torch.float32, lowp, lowp, torch.float32]
    d = torch.randn(256, 2)
    pi = actor(s)
    (pi * d).sum().backward()
    want = _grads(actor)
    with torch.autocast("cpu", dtype=lowp):
        pi_ac = actor(s).float()
    (pi_ac * d).sum().backward()
    autocast = _grads(actor)
    xs = actor.forward_saved(s, ws)
    _no_worse_than_autocast([xs[-1]], [pi_ac.detach()], [pi.detach()])
    actor.backward_by_hand(xs, d, ws)
    _no_worse_than_autocast(_grads(actor), autocast, want)


def test_td3_in_bf16_keeps_float32_state_and_tracks_the_float32_agent():
    from baselines.td3 import TD3, Args

    torch.manual_seed(8)
    batch = {"s": torch.randn(256, 40), "a": torch.rand(256, 2) * 2 - 1,
             "r": torch.randn(256), "s_next": torch.randn(256, 40),
             "terminated": (torch.rand(256) < 0.2).float(), "weight": torch.rand(256) + 0.5}
    agents = []
    for precision in ("fp32", "bf16"):
        torch.manual_seed(9)
        agent = TD3("td3bc", Args(), 40, actor_lr=1e-3, critic_lr=1e-3, gamma=0.99, tau=0.005,
                    precision=precision)
        outs = [agent.update(batch) for _ in range(4)]
        agents.append((agent, outs))
    (f, fo), (h, ho) = agents
    assert h.lowp == torch.bfloat16 and f.lowp is None
    for x, y in zip(fo, ho, strict=True):
        assert abs(float(y["critic_loss"] / x["critic_loss"]) - 1) < 3e-2
    for net in ("actor", "critics", "actor_target", "critics_target"):
        for p, q in zip(getattr(f, net).parameters(), getattr(h, net).parameters(),
                        strict=True):
            assert q.dtype == torch.float32
            assert _rel_err(q, p.detach()) < 1e-2, net
    for st in h.critic_opt.state.values():
        assert all(v.dtype == torch.float32 for v in st.values())
    try:
        TD3("td3", Args(), 40, actor_lr=1e-3, critic_lr=1e-3, gamma=0.99, tau=0.005,
            precision="fp16")
    except ValueError as e:
        assert "unknown precision 'fp16'" in str(e)
    else:
        raise AssertionError("fp16 accepted")


def test_bf16_autograd_paths_run_under_autocast_and_keep_float32_state():
    """SAC and the LayerNorm critics (rlpd) take autograd: `precision="bf16"` runs them
    under `torch.autocast`; their parameters and losses stay float32."""
    from baselines.sac import SAC
    from baselines.sac import Args as SACArgs
    from baselines.td3 import TD3, Args

    batch = {"s": torch.randn(64, 40), "a": torch.rand(64, 2) * 2 - 1, "r": torch.randn(64),
             "s_next": torch.randn(64, 40), "terminated": torch.zeros(64),
             "weight": torch.ones(64)}
    kw = dict(actor_lr=1e-3, critic_lr=1e-3, gamma=0.99, tau=0.005, precision="bf16")
    for agent in (SAC(SACArgs(), 40, **kw), TD3("td3", Args(), 40, layer_norm=True, **kw)):
        before = [p.clone() for p in agent.critics.parameters()]
        for _ in range(3):
            out = agent.update(batch)
        assert all(torch.isfinite(v).all() and v.dtype == torch.float32 for v in out.values())
        after = list(agent.critics.parameters())
        assert all(p.dtype == torch.float32 for p in after)
        assert any(not torch.equal(p, q) for p, q in zip(before, after, strict=True))


def test_bf16_without_bf16_hardware_warns(monkeypatch, caplog):
    from baselines.td3 import matmul_dtype

    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: False)
    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: False)
    with caplog.at_level("WARNING", logger="baselines.td3"):
        assert matmul_dtype("bf16") == torch.bfloat16
        assert matmul_dtype("fp32") is None
    assert len(caplog.records) == 1 and "emulated" in caplog.records[0].getMessage()
