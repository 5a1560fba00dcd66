"""What array-aware RL libraries expect of a Gymnasium env beyond the checkers: the
``autoreset_mode`` attribute, a known ``max_episode_steps``, numpy values in ``info``, writable
single-env observations, copies that are refused rather than silently shared, frames for
``rgb_array``, and envs freed when dropped."""

from __future__ import annotations

import copy
import gc
import pickle
import time

import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import quadzen
from quadzen.env import TrackEnv
from quadzen.vector import TrackVectorEnv

# A short episode: 0.2 s at 55 Hz after the scenario's warm-up.
SHORT = {"episode": {"duration": 0.2}}


def test_the_vector_env_sets_the_autoreset_mode_attribute(conn: quadzen.Connection) -> None:
    for mode in AutoresetMode:
        envs = TrackVectorEnv(2, "hover", connection=conn, autoreset_mode=mode)
        assert envs.autoreset_mode is mode
        assert envs.metadata["autoreset_mode"] is mode
        envs.close()


def test_made_envs_know_their_episode_length_and_truncate_there(conn: quadzen.Connection) -> None:
    env = gymnasium.make("quadzen/Track-v0", scenario="hover", overrides=SHORT, connection=conn)
    assert env.spec is not None
    steps = env.spec.max_episode_steps
    assert steps is not None and steps == env.unwrapped.max_episode_steps  # type: ignore[attr-defined]
    env.reset(seed=0)
    truncated_at = next(k for k in range(1, 100) if env.step(np.zeros(4, np.float32))[3])
    assert truncated_at == steps
    env.close()
    # Re-made from its spec, with the TimeLimit that the known length brings: same end.
    again = gymnasium.make(env.spec, connection=conn)
    again.reset(seed=0)
    assert next(k for k in range(1, 100) if again.step(np.zeros(4, np.float32))[3]) == steps
    again.close()
    envs = gymnasium.make_vec(
        "quadzen/Track-v0", num_envs=2, vectorization_mode="vector_entry_point", connection=conn
    )
    assert envs.spec is not None and envs.spec.max_episode_steps == envs.unwrapped.max_episode_steps  # type: ignore[attr-defined]
    envs.close()


def test_info_holds_numpy_values(conn: quadzen.Connection) -> None:
    env = TrackEnv("hover", connection=conn)
    for info in (env.reset(seed=0)[1], env.step(np.zeros(4, np.float32))[4]):
        for key, value in info.items():
            assert isinstance(value, (np.generic, np.ndarray)), f"info[{key!r}] is {type(value).__name__}"
            assert hasattr(value, "shape") and hasattr(value, "dtype"), key
    env.close()


def test_single_env_observations_are_writable_and_the_envs_own(conn: quadzen.Connection) -> None:
    env = TrackEnv("hover", connection=conn)
    obs, info = env.reset(seed=0)
    first = obs.copy()
    obs /= 2  # raised "assignment destination is read-only" before
    info["privileged"][:] = 0
    nxt, *_ = env.step(np.zeros(4, np.float32))
    assert nxt.flags.writeable and nxt.dtype == np.float32
    assert not np.shares_memory(obs, nxt)
    env.reset(seed=0)
    np.testing.assert_array_equal(env.reset(seed=0)[0], first)
    env.close()


def test_vector_observations_stay_zero_copy_views(conn: quadzen.Connection) -> None:
    envs = TrackVectorEnv(4, "hover", connection=conn)
    obs, _ = envs.reset(seed=0)
    assert not obs.flags.writeable and obs.base is not None
    envs.close()


@pytest.mark.parametrize("kind", ["single", "wrapped", "vector"])
def test_copies_and_pickles_are_refused_with_a_type_error(conn: quadzen.Connection, kind: str) -> None:
    if kind == "single":
        env: object = TrackEnv("hover", connection=conn)
    elif kind == "wrapped":
        env = gymnasium.make("quadzen/Track-v0", scenario="hover", connection=conn)
    else:
        env = TrackVectorEnv(2, "hover", connection=conn)
    # A shallow copy of a gymnasium wrapper shares its inner env by design; everything that
    # reaches the env itself is refused.
    attempts = (
        (copy.deepcopy, pickle.dumps) if kind == "wrapped" else (copy.deepcopy, copy.copy, pickle.dumps)
    )
    for attempt in attempts:
        with pytest.raises(TypeError, match="cannot be copied or pickled"):
            attempt(env)
    env.close()  # type: ignore[attr-defined]
    with pytest.raises(TypeError, match="cannot be pickled"):
        pickle.dumps(conn)
    assert copy.deepcopy(conn) is conn, "make(spec) deep-copies kwargs: the connection is shared"


def test_rgb_array_frames_show_the_flight(conn: quadzen.Connection) -> None:
    env = TrackEnv("circle", connection=conn, render_mode="rgb_array", width=160, height=120)
    assert "rgb_array" in env.metadata["render_modes"] and env.metadata["render_fps"] == 55
    env.reset(seed=0)
    first = env.render()
    assert first is not None and first.shape == (120, 160, 3) and first.dtype == np.uint8
    assert first.flags.writeable
    for _ in range(30):
        env.step(np.zeros(4, np.float32))
    later = env.render()
    assert later is not None
    assert (later != first).any(axis=2).mean() > 0.01, "the vehicle moved and its trail grew"
    fixed = TrackEnv(
        "circle", connection=conn, render_mode="rgb_array", camera="fixed", width=160, height=120
    )
    fixed.reset(seed=0)
    view = fixed.render()
    assert view is not None and (view != first).any()
    fixed.close()
    env.close()


def test_frame_options_are_checked_before_anything_is_made(conn: quadzen.Connection) -> None:
    live = conn.server_hello().live_handles
    for kwargs in ({"width": 8}, {"height": 4096}, {"camera": "drone"}, {"width": 1.5}):
        with pytest.raises(quadzen.QuadzenError):
            TrackEnv("hover", connection=conn, render_mode="rgb_array", **kwargs)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="render_mode"):
        TrackEnv("hover", connection=conn, render_mode="ansi")
    assert conn.server_hello().live_handles == live


def test_vector_rgb_array_renders_each_render_env(conn: quadzen.Connection) -> None:
    envs = TrackVectorEnv(
        3, "circle", connection=conn, render_mode="rgb_array", render_envs=(0, 2), width=64, height=48
    )
    envs.reset(seed=[0, 1, 2])
    frames = envs.render()
    assert frames is not None and len(frames) == 2
    assert all(f.shape == (48, 64, 3) for f in frames)
    envs.close()


def test_a_dropped_env_is_freed_without_close(conn: quadzen.Connection) -> None:
    before = conn.server_hello().live_handles
    env = TrackEnv("hover", connection=conn)
    env.reset(seed=0)
    assert conn.server_hello().live_handles == before + 1
    del env
    gc.collect()
    deadline = time.monotonic() + 5
    while conn.server_hello().live_handles != before and time.monotonic() < deadline:
        time.sleep(0.05)
    assert conn.server_hello().live_handles == before, "the finalizer closes the handle"
