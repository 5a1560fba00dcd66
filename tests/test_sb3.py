"""stable-baselines3 accepts the env and trains on the vector env (the `train` extra)."""

from __future__ import annotations

import numpy as np

import quadzen
from quadzen.env import TrackEnv


def test_sb3_check_env_passes(conn: quadzen.Connection) -> None:
    from stable_baselines3.common.env_checker import check_env

    env = TrackEnv("circle", connection=conn)
    check_env(env, warn=True)
    env.close()


def test_ppo_trains_a_few_hundred_steps_on_the_vector_env(conn: quadzen.Connection) -> None:
    from stable_baselines3 import PPO

    from quadzen.sb3 import TrackVecEnv

    venv = TrackVecEnv.make(4, scenario="train_random", connection=conn)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=512)
    obs = venv.reset()
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (4, 4) and np.isfinite(action).all()
    assert model.num_timesteps >= 512
    venv.close()
