"""step_async / step_wait on the native vector env (issue 13 §4): the same results as step,
the contract between the two calls, errors, and two handles stepping at once."""

from __future__ import annotations

import numpy as np
import pytest

import quadzen
from quadzen.vector import TrackVectorEnv

# Episodes end within the test, so autoreset is crossed.
SHORT = {"episode": {"duration": 0.2}}


def actions(k: int, n: int) -> np.ndarray:
    return (0.3 * np.sin(np.arange(4 * n, dtype=np.float32) + k)).reshape(n, 4).astype(np.float32)


def same(a: tuple, b: tuple) -> None:  # type: ignore[type-arg]
    for x, y in zip(a[:4], b[:4], strict=True):
        np.testing.assert_array_equal(x, y)
    assert a[4].keys() == b[4].keys()
    for k in a[4]:
        np.testing.assert_array_equal(a[4][k], b[4][k], err_msg=k)


def test_async_steps_equal_plain_steps_across_episode_ends(conn: quadzen.Connection) -> None:
    plain = TrackVectorEnv(3, "hover", connection=conn, overrides=SHORT)
    split = TrackVectorEnv(3, "hover", connection=conn, overrides=SHORT)
    try:
        plain.reset(seed=7)
        split.reset(seed=7)
        ended = 0
        for k in range(2 * plain.max_episode_steps + 2):
            a = actions(k, 3)
            split.step_async(a)
            a[:] = 9.0  # encoded already: overwriting it changes nothing
            want = plain.step(actions(k, 3))
            got = split.step_wait()
            same(want, got)
            ended += int((got[2] | got[3]).sum())
        assert ended > 0, "no episode ended: autoreset was not crossed"
    finally:
        plain.close()
        split.close()


def test_nothing_else_may_come_between_the_two_calls(conn: quadzen.Connection) -> None:
    envs = TrackVectorEnv(2, "hover", connection=conn)
    try:
        envs.reset(seed=0)
        with pytest.raises(quadzen.QuadzenError, match="without a step_async"):
            envs.step_wait()
        envs.step_async(actions(0, 2))
        for call in (
            lambda: envs.reset(seed=0),
            lambda: envs.step(actions(1, 2)),
            lambda: envs.step_async(actions(1, 2)),
        ):
            with pytest.raises(quadzen.QuadzenError, match="call step_wait"):
                call()
        obs, *_ = envs.step_wait()
        assert np.isfinite(obs).all()
        envs.reset(seed=0)  # free again
    finally:
        envs.close()


def test_a_server_error_comes_from_step_wait_and_the_env_goes_on(conn: quadzen.Connection) -> None:
    envs = TrackVectorEnv(2, "hover", connection=conn)
    try:
        envs.reset(seed=0)
        bad = actions(0, 2)
        bad[1, 2] = np.nan
        envs.step_async(bad)  # float32 and contiguous: the server checks it
        with pytest.raises(quadzen.BadAction, match="finite"):
            envs.step_wait()
        envs.step_async(actions(1, 2))
        assert np.isfinite(envs.step_wait()[0]).all()
        with pytest.raises(quadzen.InvalidArgument, match="shape"):
            envs.step_async(np.zeros((3, 4), np.float32))  # caught before sending
        envs.step(actions(2, 2))
    finally:
        envs.close()


def test_two_handles_step_at_once_and_close_collects_a_step_in_flight(conn: quadzen.Connection) -> None:
    a = TrackVectorEnv(2, "circle", connection=conn)
    b = TrackVectorEnv(2, "circle", connection=conn)
    ref = TrackVectorEnv(2, "circle", connection=conn)
    try:
        for e in (a, b, ref):
            e.reset(seed=3)
        for k in range(10):
            a.step_async(actions(k, 2))
            b.step_async(actions(k, 2))  # both servers' work in flight together
            want = ref.step(actions(k, 2))
            same(want, a.step_wait())
            same(want, b.step_wait())
        before = conn.server_hello().live_handles
        a.step_async(actions(10, 2))
        a.close()
        assert conn.server_hello().live_handles == before - 1
    finally:
        for e in (a, b, ref):
            e.close()
