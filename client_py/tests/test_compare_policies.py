"""Loading SB3 policies for a comparison: what comes from the files beside the model."""

from __future__ import annotations

import json
import pickle
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from quadzen.compare import PolicyError, from_sb3


class Flat(gym.Env[np.ndarray, np.ndarray]):
    """An env with quadzen's spaces, enough for SB3 to build and save a policy."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (35,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (4,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        return np.zeros(35, np.float32), {}

    def step(self, action: np.ndarray) -> Any:
        return np.zeros(35, np.float32), 0.0, False, False, {}


@pytest.fixture(scope="module")
def model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    out = tmp_path_factory.mktemp("run")
    env = VecNormalize(DummyVecEnv([Flat]))
    env.obs_rms.mean[:] = 3.0
    PPO("MlpPolicy", env, n_steps=8, batch_size=8, device="cpu").save(out / "model.zip")
    env.save(str(out / "vecnormalize.pkl"))
    return out / "model.zip"


def test_the_policy_keeps_its_controller_and_env_but_not_the_training_distribution(model: Path) -> None:
    overrides = {
        "controller": {"gains": {"kp_xy": 35.0}},
        "env": {"horizons": [0.1, 0.3, 0.6], "randomize": {"mass_scale": [0.9, 1.1]}},
        "plant": {"latency": 0.04},
    }
    model.with_name("config.json").write_text(json.dumps({"algorithm": "PPO", "overrides": overrides}))
    try:
        p = from_sb3(model, name="tuned")
    finally:
        model.with_name("config.json").unlink()
    assert p.name == "tuned" and p.action_mode == "residual" and p.observation_dim == 35
    assert p.overrides == {"controller": {"gains": {"kp_xy": 35.0}}, "env": {"horizons": [0.1, 0.3, 0.6]}}


def test_the_saved_normalisation_is_applied(model: Path) -> None:
    with model.with_name("vecnormalize.pkl").open("rb") as f:
        vn = pickle.load(f)
    obs = np.full((2, 35), 3.0, np.float32)
    policy = from_sb3(model)
    from stable_baselines3 import PPO

    raw = PPO.load(model, device="cpu")
    expected, _ = raw.predict(vn.normalize_obs(obs), deterministic=True)
    np.testing.assert_array_equal(policy.actions(obs), expected)
    assert policy.overrides == {} and policy.name == model.parent.name


def test_a_foreign_config_is_named(model: Path) -> None:
    model.with_name("config.json").write_text(json.dumps({"algorithm": "NotAnAlgorithm"}))
    try:
        with pytest.raises(PolicyError, match="unknown stable-baselines3 algorithm 'NotAnAlgorithm'"):
            from_sb3(model)
        model.with_name("config.json").write_text("[1, 2]")
        with pytest.raises(PolicyError, match="not a training config"):
            from_sb3(model)
    finally:
        model.with_name("config.json").unlink()
