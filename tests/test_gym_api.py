"""The Gymnasium API against the real server: checkers, determinism, vector env and autoreset."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import quadzen
from quadzen.env import TrackEnv
from quadzen.vector import TrackVectorEnv

# A short episode so autoreset comes quickly: 0.2 s at 55 Hz is 11 steps.
SHORT_TOML = """
name = "short"
[episode]
duration = 0.2
[trajectory]
kind = "circle"
radius = 1.8
speed = 4.0
"""

NOMINAL = ("nominal_c_cmd", "nominal_w_x", "nominal_w_y", "nominal_w_z")
# The default [env.residual] bounds: a = 1 adds these to (c_cmd, w_des x, y, z).
RESIDUAL_BOUNDS = np.array([2.0, 1.5, 1.5, 1.0])


def nominal_index(names: list[str]) -> list[int]:
    return [names.index(n) for n in NOMINAL]


def test_gymnasium_check_env_passes_on_the_single_env(conn: quadzen.Connection) -> None:
    env = gymnasium.make("quadzen/Track-v0", scenario="circle", connection=conn)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_spaces_are_float32_boxes_with_named_parts(conn: quadzen.Connection) -> None:
    env = TrackEnv("circle", connection=conn)
    assert env.observation_space.dtype == np.float32
    assert env.action_space.shape == (4,)
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
    assert len(env.observation_names) == env.observation_space.shape[0]
    assert env.observation_names[:3] == ["pos_err_x", "pos_err_y", "pos_err_z"]
    assert env.observation_names[-4:] == [
        "nominal_c_cmd",
        "nominal_w_x",
        "nominal_w_y",
        "nominal_w_z",
    ]
    obs, info = env.reset(seed=1)
    assert obs.dtype == np.float32 and obs.shape == env.observation_space.shape
    assert info["privileged"].shape == (len(env.privileged_names),)
    env.close()


def trajectory(conn: quadzen.Connection, seed: int) -> np.ndarray:
    env = TrackEnv("train_random", connection=conn)
    obs, _ = env.reset(seed=seed)
    rows = [obs.copy()]
    rng = np.random.default_rng(0)
    for _ in range(60):
        obs, *_ = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        rows.append(obs.copy())
    env.close()
    return np.stack(rows)


def test_same_seed_and_actions_give_identical_trajectories(
    conn: quadzen.Connection,
) -> None:
    a, b, c = trajectory(conn, 5), trajectory(conn, 5), trajectory(conn, 6)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_make_vec_gives_the_native_vector_env(conn: quadzen.Connection) -> None:
    envs = gymnasium.make_vec(
        "quadzen/Track-v0",
        num_envs=5,
        vectorization_mode="vector_entry_point",
        connection=conn,
    )
    assert isinstance(envs, TrackVectorEnv)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, info = envs.reset(seed=3)
    assert obs.shape == (5, envs.single_observation_space.shape[0]) and obs.dtype == np.float32
    obs, reward, term, trunc, info = envs.step(envs.action_space.sample())
    assert reward.shape == (5,) and reward.dtype == np.float32
    assert term.dtype == np.bool_ and trunc.dtype == np.bool_
    assert info["privileged"].shape == (5, len(envs.privileged_names)) and info["_e_p"].all()
    assert info["command"].shape == (5, 4) and info["command"].dtype == np.float32
    assert info["_command"].all()
    assert envs.observation_space.shape == (5, *envs.single_observation_space.shape)
    envs.close()


def test_vector_env_seeds_env_i_with_seed_plus_i(conn: quadzen.Connection) -> None:
    envs = TrackVectorEnv(3, "train_random", connection=conn)
    obs, info = envs.reset(seed=10)
    single = TrackVectorEnv(1, "train_random", connection=conn)
    obs1, info1 = single.reset(seed=12)
    np.testing.assert_array_equal(obs[2], obs1[0])
    np.testing.assert_array_equal(info["privileged"][2], info1["privileged"][0])
    envs.close()
    single.close()


def test_next_step_autoreset(conn: quadzen.Connection) -> None:
    envs = TrackVectorEnv(2, SHORT_TOML, connection=conn)
    envs.reset(seed=0)
    zeros = np.zeros((2, 4), np.float32)
    for _ in range(10):
        _, _, term, trunc, _ = envs.step(zeros)
        assert not (term | trunc).any()
    _, _, term, trunc, info = envs.step(zeros)
    assert trunc.all() and not term.any()
    assert np.all(info["command"][:, 0] > 0), "the ending step applied a command"
    _, reward, term, trunc, info = envs.step(zeros)
    assert not (term | trunc).any() and np.all(reward == 0) and np.all(info["t"] == 0)
    np.testing.assert_array_equal(info["command"], 0, err_msg="a resetting step applies none")
    envs.close()


def test_same_step_autoreset_puts_the_last_observation_in_info(
    conn: quadzen.Connection,
) -> None:
    envs = TrackVectorEnv(2, SHORT_TOML, connection=conn, autoreset_mode=AutoresetMode.SAME_STEP)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    obs, _ = envs.reset(seed=0)
    zeros = np.zeros((2, 4), np.float32)
    for _ in range(10):
        obs, _, _, _, info = envs.step(zeros)
        assert not info["_final_obs"].any() and not info["_final_info"].any()
    nominal = obs[:, nominal_index(envs.observation_names)].copy()
    obs, _, _, trunc, info = envs.step(zeros)
    assert trunc.all() and info["_final_obs"].all() and info["_final_info"].all()
    assert np.all(info["t"] == 0), "obs and info already belong to the new episode"
    np.testing.assert_array_equal(info["command"], 0, err_msg="the new episode has applied none yet")
    assert not np.array_equal(info["final_obs"], obs)
    final = info["final_info"]
    np.testing.assert_allclose(final["t"], 11 / 55, rtol=1e-5)
    # The ending step's command is the ended episode's: a zero residual on the last nominal.
    np.testing.assert_array_equal(final["command"], nominal)
    envs.close()


# The hover in ctbr mode: a collective of -1 is zero thrust, so the vehicle falls and hits the
# ground (Crash.GROUND) after about 0.73 s; -0.5 is near the hover thrust, and flies on for
# seconds before it drifts 2 m away.
FALL = np.array([-1.0, 0.0, 0.0, 0.0], np.float32)
HOVER = np.array([-0.5, 0.0, 0.0, 0.0], np.float32)


def crashing_actions(n: int) -> np.ndarray:
    """Env 0 falls, the others fly on."""
    actions = np.tile(HOVER, (n, 1))
    actions[0] = FALL
    return actions


@pytest.mark.parametrize("mode", list(AutoresetMode), ids=lambda m: m.name)
def test_a_crash_is_reported_where_each_autoreset_mode_puts_it(
    conn: quadzen.Connection, mode: AutoresetMode
) -> None:
    envs = TrackVectorEnv(2, "hover", action_mode="ctbr", connection=conn, autoreset_mode=mode)
    envs.reset(seed=3)
    actions = crashing_actions(2)
    for steps in range(1, 201):
        obs, _, term, trunc, info = envs.step(actions)
        if term[0] or steps == 200:
            break
    assert term[0], "env 0 crashed"
    assert not term[1] and not trunc[1], "env 1 flies on"
    if mode == AutoresetMode.SAME_STEP:
        # gymnasium's SAME_STEP: the ended episode is in final_info, the new one in info.
        assert info["_final_info"].tolist() == [True, False] and info["_final_obs"].tolist() == [True, False]
        final = info["final_info"]
        ended_here = final
        assert final["_crash"].tolist() == [True, False] and final["_t"].tolist() == [
            True,
            False,
        ]
        assert info["crash"][0] == quadzen.Crash.NONE and info["t"][0] == 0 and info["e_p"][0] == 0
        assert not np.array_equal(info["final_obs"][0], obs[0])
    else:
        assert "final_info" not in info
        ended_here = info
    assert ended_here["crash"][0] == quadzen.Crash.GROUND
    np.testing.assert_allclose(ended_here["t"][0], steps * envs.control_dt, rtol=1e-5)
    assert 0.5 < ended_here["t"][0] < 1.0 and ended_here["e_p"][0] > 1.0
    envs.close()


def test_same_step_gives_what_gymnasiums_sync_vector_env_gives(
    conn: quadzen.Connection,
) -> None:
    """Step for step, through a crash: observations, rewards, flags, final_obs and final_info
    with their masks, against SyncVectorEnv over the single env."""
    n, mode = 2, AutoresetMode.SAME_STEP
    ours = TrackVectorEnv(n, "hover", action_mode="ctbr", connection=conn, autoreset_mode=mode)
    theirs = gymnasium.vector.SyncVectorEnv(
        [lambda: TrackEnv("hover", action_mode="ctbr", connection=conn)] * n,
        autoreset_mode=mode,
    )
    obs, _ = ours.reset(seed=5)
    ref, _ = theirs.reset(seed=5)
    np.testing.assert_array_equal(obs, ref)
    actions = crashing_actions(n)
    crashes = 0
    for _ in range(120):
        a = ours.step(actions)
        b = theirs.step(actions)
        for x, y in zip(a[:4], b[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        info, ref_info = a[4], b[4]
        for key in ("t", "e_p", "ref_speed", "crash", "privileged"):
            np.testing.assert_array_equal(info[key], ref_info[key], err_msg=key)
        if "final_info" not in ref_info:
            assert not info["_final_info"].any() and not info["_final_obs"].any()
            continue
        crashes += 1
        ended = ref_info["_final_info"]
        np.testing.assert_array_equal(info["_final_info"], ended)
        np.testing.assert_array_equal(info["_final_obs"], ref_info["_final_obs"])
        for i in np.flatnonzero(ended):
            np.testing.assert_array_equal(info["final_obs"][i], ref_info["final_obs"][i])
        final, ref_final = info["final_info"], ref_info["final_info"]
        assert set(final) == set(ref_final)
        for key in ref_final:
            np.testing.assert_array_equal(final[key][ended], ref_final[key][ended], err_msg=key)
        assert ref_final["crash"][0] == quadzen.Crash.GROUND
    assert crashes >= 1, "the crash happened and was compared"
    ours.close()
    theirs.close()


def test_disabled_autoreset_needs_a_masked_reset(conn: quadzen.Connection) -> None:
    envs = TrackVectorEnv(2, SHORT_TOML, connection=conn, autoreset_mode=AutoresetMode.DISABLED)
    envs.reset(seed=0)
    zeros = np.zeros((2, 4), np.float32)
    for _ in range(11):
        envs.step(zeros)
    with pytest.raises(quadzen.NeedsReset, match="reset it"):
        envs.step(zeros)
    _, info = envs.reset(options={"reset_mask": np.array([True, True])})
    assert np.all(info["t"] == 0)
    envs.step(zeros)
    envs.close()


def test_zero_residual_flies_the_baseline_and_reports_its_command(
    conn: quadzen.Connection,
) -> None:
    # The none mode has no nominal in its observation: its reported command is checked against
    # a zero residual on the same seed, which applies exactly the baseline's command.
    residual = TrackEnv("circle", connection=conn)
    baseline = TrackEnv("circle", connection=conn, action_mode="none")
    residual.reset(seed=0)
    baseline.reset(seed=0)
    for _ in range(100):
        _, _, _, _, ir = residual.step(np.zeros(4, np.float32))
        _, _, _, _, ib = baseline.step(np.ones(4, np.float32))
        assert ir["e_p"] == ib["e_p"]
        np.testing.assert_array_equal(ib["command"], ir["command"])
    assert ib["command"][0] > 0
    residual.close()
    baseline.close()


def test_info_command_is_the_observed_nominal_plus_the_scaled_residual(
    conn: quadzen.Connection,
) -> None:
    env = TrackEnv("circle", connection=conn)
    index = nominal_index(env.observation_names)
    obs, info = env.reset(seed=0)
    assert info["command"].shape == (4,) and info["command"].dtype == np.float32
    np.testing.assert_array_equal(info["command"], 0, err_msg="no step taken after a reset")
    rng = np.random.default_rng(1)
    for _ in range(60):
        nominal = obs[index]
        action = rng.uniform(-1, 1, 4).astype(np.float32)
        obs, _, term, trunc, info = env.step(action)
        expected = nominal.astype(np.float64) + action.astype(np.float64) * RESIDUAL_BOUNDS
        # float32 precision: the nominal was rounded in the observation, the command after
        # the sum (half an ulp each; one ulp each allowed).
        tol = np.spacing(np.abs(nominal)) + np.spacing(np.abs(expected).astype(np.float32))
        assert np.all(np.abs(info["command"] - expected) <= tol), (
            info["command"],
            expected,
        )
        if term or trunc:
            break
    env.close()


def test_close_frees_the_server_side_and_twice_is_harmless(
    conn: quadzen.Connection,
) -> None:
    before = conn.server_hello().live_envs
    envs = TrackVectorEnv(7, connection=conn)
    assert conn.server_hello().live_envs == before + 7
    envs.close()
    envs.close()
    assert conn.server_hello().live_envs == before


def test_recover_draws_a_new_start_and_mass_per_reset_seed(
    conn: quadzen.Connection,
) -> None:
    """`recover`: each reset seed draws its own start off the hover point and its own mass,
    the same seed the same ones, across the vector env's sub-envs too."""
    envs = TrackVectorEnv(4, "recover", connection=conn)
    mass = envs.privileged_names.index("mass")
    _, info = envs.reset(seed=10)
    again = envs.reset(seed=10)[1]
    np.testing.assert_array_equal(info["e_p"], again["e_p"])
    assert len(set(info["e_p"].tolist())) == 4 and np.all(info["e_p"] > 0.0)
    masses = info["privileged"][:, mass]
    assert len(set(masses.tolist())) == 4
    assert np.all((masses > 0.8 * 0.61 - 1e-6) & (masses < 1.2 * 0.61 + 1e-6)), masses
    assert not np.array_equal(envs.reset(seed=11)[1]["e_p"], info["e_p"])
    envs.close()
