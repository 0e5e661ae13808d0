"""Gymnasium environments: check_env, make_vec, autoreset, determinism, batch independence."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import navdata  # noqa: F401  (registers the envs)
from navdata.envs import ENV_IDS
from navdata.sim.config import SimConfig
from navdata.sim.env import NavEnv, NavVectorEnv

SHORT = SimConfig(max_steps=8)


# The goal-distance bound is honestly unbounded (inf); check_env warns about that.
@pytest.mark.filterwarnings("ignore:.*maximum value is infinity")
@pytest.mark.parametrize("env_id", sorted(ENV_IDS.values()))
def test_check_env_every_registered_id(env_id):
    env = gymnasium.make(env_id, config=SHORT)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=1)
    assert obs["state"].shape == (40,) and obs["scan"].shape == (360,)
    assert set(info) >= {"pose", "goal", "cause", "world_seed", "world_hash", "r_distance",
                         "r_collision", "r_velocity", "r_arrive"}
    assert info["cause"] == "running"
    env.close()


def test_make_vec_gives_the_batched_env():
    venv = gymnasium.make_vec("navdata/House-v0", num_envs=8,
                              vectorization_mode="vector_entry_point", config=SHORT)
    assert isinstance(venv.unwrapped, NavVectorEnv)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, info = venv.reset(seed=0)
    assert obs["state"].shape == (8, 40) and obs["scan"].shape == (8, 360)
    assert venv.observation_space.contains(obs)
    obs, rew, term, trunc, info = venv.step(venv.action_space.sample())
    assert rew.shape == (8,) and term.dtype == bool and info["pose"].shape == (8, 3)
    assert info["_pose"].all()
    venv.close()


def _rollout_vec(env, seed, steps, rng_seed=0):
    rng = np.random.default_rng(rng_seed)
    obs, info = env.reset(seed=seed)
    frames = [(obs["state"].copy(), obs["scan"].copy(), np.zeros(env.num_envs), info["cause"])]
    for _ in range(steps):
        a = rng.uniform(-1, 1, (env.num_envs, 2)).astype(np.float32)
        obs, rew, term, trunc, info = env.step(a)
        frames.append((obs["state"].copy(), obs["scan"].copy(), rew.copy(), info["cause"].copy(),
                       term.copy(), trunc.copy()))
    return frames


def test_vector_autoreset_next_step():
    env = NavVectorEnv(4, family="maze", config=SimConfig(max_steps=3))
    obs, info = env.reset(seed=5)
    a = np.zeros((4, 2), np.float32)
    first_hash = info["world_hash"].copy()
    for _ in range(3):
        obs, rew, term, trunc, info = env.step(a)
    ended = term | trunc
    assert ended.all()  # every episode ends by step 3 (collision or timeout)
    assert (info["cause"][trunc] == "timeout").all()
    final_pose = info["pose"].copy()
    obs2, rew2, term2, trunc2, info2 = env.step(np.ones((4, 2), np.float32))
    # the step after the end is the reset step: action ignored, reward 0, fresh episode
    assert not term2.any() and not trunc2.any() and (rew2 == 0).all()
    assert (info2["steps"] == 0).all() and (info2["cause"] == "running").all()
    assert not np.array_equal(info2["pose"], final_pose)
    assert not np.array_equal(info2["world_hash"], first_hash)  # new worlds drawn
    np.testing.assert_array_equal(obs2["state"][:, 38:], 0.0)  # previous action reset
    obs3, rew3, *_ = env.step(np.ones((4, 2), np.float32))
    assert (info2["steps"] + 1 == env.sim.steps).all()


def test_vector_determinism_same_seed_same_bytes():
    a = _rollout_vec(NavVectorEnv(3, family="corridor", config=SimConfig(max_steps=6)), 7, 15)
    b = _rollout_vec(NavVectorEnv(3, family="corridor", config=SimConfig(max_steps=6)), 7, 15)
    for fa, fb in zip(a, b, strict=True):
        for xa, xb in zip(fa, fb, strict=True):
            np.testing.assert_array_equal(xa, xb)
    c = _rollout_vec(NavVectorEnv(3, family="corridor", config=SimConfig(max_steps=6)), 8, 15)
    assert not np.array_equal(a[0][1], c[0][1])


def test_env_i_of_batch_equals_single_env_with_seed_plus_i():
    n, seed, steps = 4, 11, 12
    cfg = SimConfig(max_steps=5)
    rng = np.random.default_rng(3)
    acts = rng.uniform(-1, 1, (steps, n, 2)).astype(np.float32)
    venv = NavVectorEnv(n, family="office", config=cfg)
    vobs, _ = venv.reset(seed=seed)
    vtraj = [vobs["scan"].copy()]
    vdone = []
    for t in range(steps):
        o, r, te, tr, _ = venv.step(acts[t])
        vtraj.append(o["scan"].copy())
        vdone.append(te | tr)
    for i in (0, 2, 3):
        env = NavEnv(family="office", config=cfg)
        obs, _ = env.reset(seed=seed + i)
        np.testing.assert_array_equal(obs["scan"], vtraj[0][i])
        done = False
        for t in range(steps):
            if done:  # vector env resets at this step (action ignored)
                obs, _ = env.reset()
                done = False
            else:
                obs, r, te, tr, _ = env.step(acts[t, i])
                done = te or tr
                assert done == vdone[t][i]
            np.testing.assert_array_equal(obs["scan"], vtraj[t + 1][i])


def test_fixed_world_and_seed_range():
    from navdata.worlds import generate

    world = generate("house", 42)
    env = NavEnv(family="house", world=world)
    _, info = env.reset(seed=0)
    assert info["world_hash"] == world.content_hash and info["world_seed"] == -1
    env = NavEnv(family="house", world_seeds=(5, 6))
    _, info = env.reset(seed=0)
    assert info["world_seed"] == 5


def test_bad_env_arguments():
    with pytest.raises(ValueError, match="unknown family"):
        NavEnv(family="castle")
    with pytest.raises(ValueError, match="world_seeds"):
        NavEnv(family="maze", world_seeds=(5, 2))
    with pytest.raises(ValueError, match="world_seeds"):
        NavEnv(family="maze", world_seeds="ab")
    with pytest.raises(ValueError, match="World"):
        NavEnv(family="maze", world="w.json")
    env = NavEnv(family="maze")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="outside"):
        env.step(np.array([2.0, 0.0]))


def test_vector_reset_mask_and_seed_list():
    env = NavVectorEnv(3, family="maze", config=SHORT)
    obs, info = env.reset(seed=[4, 5, 6])
    single = NavEnv(family="maze", config=SHORT)
    o1, _ = single.reset(seed=5)
    np.testing.assert_array_equal(obs["scan"][1], o1["scan"])
    hashes = info["world_hash"].copy()
    obs2, info2 = env.reset(options={"reset_mask": np.array([False, True, False])})
    assert info2["world_hash"][0] == hashes[0] and info2["world_hash"][2] == hashes[2]
    np.testing.assert_array_equal(obs2["scan"][0], obs["scan"][0])
    with pytest.raises(ValueError, match="seeds"):
        env.reset(seed=[1, 2])


def test_vector_env_mixes_families_by_env_index():
    from navdata.worlds import generate

    env = NavVectorEnv(4, family="house,maze")
    _, info = env.reset(seed=3)
    for i, fam in enumerate(["house", "maze", "house", "maze"]):
        assert generate(fam, int(info["world_seed"][i])).content_hash == info["world_hash"][i]
    _, everyone = NavVectorEnv(4, family="all").reset(seed=3)
    assert len(set(everyone["world_hash"])) == 4
    # one family alone draws exactly as before (the env index plays no part)
    _, a = NavVectorEnv(2, family="office").reset(seed=5)
    _, b = NavVectorEnv(2, family="office,office").reset(seed=5)
    assert list(a["world_hash"]) == list(b["world_hash"])
    assert np.array_equal(a["pose"], b["pose"])
    with pytest.raises(ValueError, match="unknown family 'house,castle'"):
        NavVectorEnv(2, family="house,castle")
    with pytest.raises(ValueError, match="NavEnv takes one family"):
        NavEnv(family="all")  # one env would only ever see the first family
