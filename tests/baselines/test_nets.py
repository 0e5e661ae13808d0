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
