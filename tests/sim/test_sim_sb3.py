"""The envs with the RL tools people use: Stable-Baselines3's `make_vec_env` (which asks
for render_mode="rgb_array") trains, and gymnasium's `RecordVideo` writes a real video."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import navdata  # noqa: F401  (registers the envs)
from navdata.sim.config import SimConfig

sb3 = pytest.importorskip("stable_baselines3", reason="the dev extra installs it")
pytest.importorskip("moviepy", reason="the dev extra installs it (RecordVideo needs it)")

SHORT = SimConfig(max_steps=25)


@pytest.fixture()
def one_torch_thread():
    """Tiny networks: threads only add overhead. Restores the setting afterwards."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.mark.filterwarnings("ignore::DeprecationWarning", "ignore::UserWarning")
def test_sb3_make_vec_env_trains_and_record_video_writes_frames(tmp_path, one_torch_thread):
    import imageio_ffmpeg
    import torch
    from gymnasium.wrappers import RecordVideo
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_checker import check_env as sb3_check_env
    from stable_baselines3.common.env_util import make_vec_env

    venv = make_vec_env("navdata/Corridor-v0", n_envs=4, seed=0, env_kwargs={"config": SHORT})
    assert venv.render_mode == "rgb_array"  # what make_vec_env asks for by default
    venv.reset()
    frames = venv.get_images()
    assert len(frames) == 4 and all(f.shape == (512, 512, 3) for f in frames)
    sb3_check_env(gymnasium.make("navdata/Corridor-v0", config=SHORT).unwrapped, warn=False)

    model = PPO("MultiInputPolicy", venv, n_steps=64, batch_size=64, n_epochs=2, seed=0,
                device="cpu", policy_kwargs={"net_arch": [32]})
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(total_timesteps=300)
    assert model.num_timesteps >= 300
    assert any(not torch.equal(a, b) for a, b in zip(before, model.policy.parameters(),
                                                     strict=True))  # it did update
    venv.close()

    env = RecordVideo(gymnasium.make("navdata/Corridor-v0", config=SHORT, render_mode="rgb_array"),
                      str(tmp_path), episode_trigger=lambda ep: ep == 0, disable_logger=True)
    obs, _ = env.reset(seed=1)
    steps, done = 0, False
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, _, term, trunc, _ = env.step(np.asarray(action, np.float32))
        steps, done = steps + 1, term or trunc
    env.close()
    videos = sorted(tmp_path.glob("*.mp4"))
    assert [v.name for v in videos] == ["rl-video-episode-0.mp4"]
    n_frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(videos[0]))
    assert n_frames == steps + 1  # the reset frame and one per step
    assert seconds == pytest.approx((steps + 1) / 10, abs=0.15)  # render_fps 10
