"""stable-baselines3 accepts the env and trains on the vector env (the `train` extra)."""

from __future__ import annotations

import numpy as np

import quadzen
from quadzen.env import TrackEnv

#: ctbr's zero collective: env 0 falls to the ground (Crash.GROUND) in about 0.7 s.
FALL = np.array([-1.0, 0.0, 0.0, 0.0], np.float32)


def test_sb3_check_env_passes(conn: quadzen.Connection) -> None:
    from stable_baselines3.common.env_checker import check_env

    env = TrackEnv("circle", connection=conn)
    check_env(env, warn=True)
    env.close()


def test_ppo_trains_a_few_hundred_steps_on_the_vector_env(
    conn: quadzen.Connection,
) -> None:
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


def test_a_crash_reaches_sb3_at_done_as_dummy_vec_env_reports_it(
    conn: quadzen.Connection,
) -> None:
    """SB3's contract, as its DummyVecEnv over the single env gives it: at done, infos[i] is
    the ended episode's last info, with terminal_observation; the step's observation is the
    new episode's, whose info is in reset_infos."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    from quadzen.sb3 import TrackVecEnv

    n = 2
    ours = TrackVecEnv.make(n, scenario="hover", action_mode="ctbr", connection=conn)
    theirs = DummyVecEnv([lambda: TrackEnv("hover", action_mode="ctbr", connection=conn)] * n)
    for venv in (ours, theirs):
        venv.seed(11)
    np.testing.assert_array_equal(ours.reset(), theirs.reset())
    actions = np.tile(np.array([-0.5, 0.0, 0.0, 0.0], np.float32), (n, 1))  # near hover thrust
    actions[0] = FALL
    for _ in range(120):
        obs, reward, dones, infos = ours.step(actions)
        ref_obs, ref_reward, ref_dones, ref_infos = theirs.step(actions)
        np.testing.assert_array_equal(obs, ref_obs)
        np.testing.assert_array_equal(reward, ref_reward)
        np.testing.assert_array_equal(dones, ref_dones)
        for i in range(n):
            for key in ("t", "e_p", "ref_speed", "crash"):
                assert infos[i][key] == ref_infos[i][key], (i, key)
        if dones[0]:
            break
    else:
        raise AssertionError("env 0 never crashed")
    assert not dones[1]
    crashed = infos[0]
    assert crashed["crash"] == quadzen.Crash.GROUND and 0.5 < crashed["t"] < 1.0 and crashed["e_p"] > 1.0
    assert crashed["TimeLimit.truncated"] is False
    np.testing.assert_array_equal(crashed["terminal_observation"], ref_infos[0]["terminal_observation"])
    assert not np.array_equal(crashed["terminal_observation"], obs[0]), "obs is the new episode's"
    assert ours.reset_infos[0]["t"] == 0 and ours.reset_infos[0]["crash"] == quadzen.Crash.NONE
    ours.close()
    theirs.close()
