"""Bad input gets a clear, typed error naming the problem; the server keeps serving; clients
and servers that vanish are handled."""

from __future__ import annotations

import struct
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import quadzen
from quadzen import _wire
from quadzen.codes import ErrorCode
from quadzen.env import TrackEnv

from conftest import Server


def still_serves(conn: quadzen.Connection, env: TrackEnv) -> None:
    """The server answers and an unrelated env steps normally."""
    assert conn.server_hello().protocol_version == _wire.PROTOCOL_VERSION
    _, _, term, _, info = env.step(np.zeros(4, np.float32))
    assert not term and np.isfinite(info["e_p"])


@pytest.fixture
def good_env(conn: quadzen.Connection):  # type: ignore[no-untyped-def]
    env = TrackEnv("circle", connection=conn)
    env.reset(seed=0)
    yield env
    env.close()


def test_wrong_action_shape_is_refused_by_the_client(conn: quadzen.Connection, good_env: TrackEnv) -> None:
    with pytest.raises(ValueError, match=r"action shape \(3,\)"):
        good_env.step(np.zeros(3, np.float32))
    still_serves(conn, good_env)


def test_wrong_action_shape_is_refused_by_the_server(conn: quadzen.Connection, good_env: TrackEnv) -> None:
    handle = good_env._handle.spec.handle
    with pytest.raises(quadzen.BadAction, match="expected 4 values"):
        conn.request("step", _wire.encode_step(handle, np.zeros(3, np.float32)))
    still_serves(conn, good_env)


def test_non_numeric_actions_are_refused(conn: quadzen.Connection, good_env: TrackEnv) -> None:
    with pytest.raises(TypeError, match="dtype"):
        good_env.step(np.array(["a", "b", "c", "d"]))
    still_serves(conn, good_env)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nan_or_inf_in_an_action_names_env_and_element(
    conn: quadzen.Connection, good_env: TrackEnv, bad: float
) -> None:
    with pytest.raises(quadzen.BadAction, match="env 0, element 2") as err:
        good_env.step(np.array([0, 0, bad, 0], np.float32))
    assert err.value.code == ErrorCode.BAD_ACTION and "finite" in err.value.message
    still_serves(conn, good_env)


def test_unknown_handle(conn: quadzen.Connection, good_env: TrackEnv) -> None:
    with pytest.raises(quadzen.UnknownHandle, match=f"no environment handle {987654:032x}"):
        conn.request("step", _wire.encode_step(987654, np.zeros(4, np.float32)))
    still_serves(conn, good_env)


def test_malformed_payload(conn: quadzen.Connection, good_env: TrackEnv) -> None:
    with pytest.raises(quadzen.ServerError, match="malformed") as err:
        # A well-framed client id that is not UTF-8.
        conn.request("make", struct.pack("<IQ", _wire.PROTOCOL_VERSION, 2) + b"\xff\xfe")
    assert err.value.code == ErrorCode.MALFORMED
    still_serves(conn, good_env)


def test_a_forged_length_is_refused_without_allocating(conn: quadzen.Connection, good_env: TrackEnv) -> None:
    forged = struct.pack("<I", _wire.PROTOCOL_VERSION) + bytes(16) + struct.pack("<Q", 1 << 60)
    with pytest.raises(quadzen.MalformedRequest, match="a length field claims more than was sent"):
        conn.request("step", forged)
    still_serves(conn, good_env)


def test_an_oversized_payload_is_refused_by_the_client_before_sending(
    conn: quadzen.Connection, good_env: TrackEnv
) -> None:
    huge = _wire.encode_step(1, np.zeros(300_000, np.float32))
    with pytest.raises(quadzen.InvalidArgument, match="exceeds the protocol's limit"):
        conn.request("step", huge)
    still_serves(conn, good_env)


def test_protocol_version_mismatch_names_both_versions(conn: quadzen.Connection, good_env: TrackEnv) -> None:
    payload = struct.pack("<I", 99) + bytes(16) + struct.pack("<Q", 0)
    with pytest.raises(quadzen.VersionMismatch, match=rf"version 99.*version {_wire.PROTOCOL_VERSION}\b"):
        conn.request("step", payload)
    still_serves(conn, good_env)


def test_unknown_scenario_key_names_the_key_and_the_allowed_ones(
    conn: quadzen.Connection, good_env: TrackEnv
) -> None:
    with pytest.raises(quadzen.BadScenario, match="latncy") as err:
        TrackEnv("circle", connection=conn, overrides={"plant": {"latncy": 0.01}})
    assert "latency" in err.value.message
    still_serves(conn, good_env)


def test_bad_scenario_value_names_the_key(conn: quadzen.Connection, good_env: TrackEnv) -> None:
    with pytest.raises(quadzen.BadScenario, match=r"plant\.latency.*-1"):
        TrackEnv("circle", connection=conn, overrides={"plant": {"latency": -1.0}})
    with pytest.raises(quadzen.BadScenario, match="unknown scenario `circel`"):
        TrackEnv("circel", connection=conn)
    still_serves(conn, good_env)


def test_two_clients_have_isolated_envs(server: Server) -> None:
    a, b = server.connect(), server.connect()
    ea, eb = TrackEnv("train_random", connection=a), TrackEnv("train_random", connection=b)
    oa, _ = ea.reset(seed=1)
    ob, _ = eb.reset(seed=1)
    np.testing.assert_array_equal(oa, ob)
    for _ in range(20):
        oa, *_ = ea.step(np.full(4, 0.5, np.float32))
        ob, *_ = eb.step(np.zeros(4, np.float32))
    assert not np.array_equal(oa, ob)
    ea.close()
    eb.close()
    a.close()
    b.close()


CLIENT = textwrap.dedent(
    """
    import sys, time, numpy as np, quadzen
    from quadzen.vector import TrackVectorEnv
    conn = quadzen.connect(sys.argv[1], server_id=sys.argv[2])
    envs = TrackVectorEnv(4, "circle", connection=conn)
    envs.reset(seed=0)
    envs.step(np.zeros((4, 4), np.float32))
    print("ready", flush=True)
    time.sleep(120)
    """
)


def test_a_killed_client_leaves_nothing_behind_and_does_not_disturb_others(server: Server) -> None:
    conn = server.connect()
    mine = TrackEnv("circle", connection=conn)
    mine.reset(seed=0)
    before = conn.server_hello().live_envs
    child = subprocess.Popen(
        [sys.executable, "-c", CLIENT, server.endpoint, server.server_id], stdout=subprocess.PIPE
    )
    try:
        assert child.stdout is not None and child.stdout.readline().strip() == b"ready"
        assert conn.server_hello().live_envs == before + 4
        mine.step(np.zeros(4, np.float32))
        child.kill()
        child.wait(timeout=10)
        deadline = time.monotonic() + 20
        while conn.server_hello().live_envs != before:
            assert time.monotonic() < deadline, "the killed client's envs were not freed"
            time.sleep(0.1)
        _, _, term, _, _ = mine.step(np.zeros(4, np.float32))
        assert not term
    finally:
        child.kill()
        mine.close()
        conn.close()


def test_killing_the_server_mid_episode_raises_within_the_timeout(own_server: Server) -> None:
    conn = own_server.connect(timeout=2.0)
    env = TrackEnv("circle", connection=conn)
    env.reset(seed=0)
    env.step(np.zeros(4, np.float32))
    own_server.kill()
    start = time.monotonic()
    # Zenoh usually learns at once that the link is gone, and then says so; otherwise the
    # query times out.
    with pytest.raises(
        quadzen.ServerUnavailable, match=r"is gone: the query found no server|no reply .* within 2 s"
    ):
        for _ in range(3):
            env.step(np.zeros(4, np.float32))
    assert time.monotonic() - start < 2.0 + 1.0
    env.close()
    conn.close()


def test_an_unreachable_server_is_a_clear_error() -> None:
    start = time.monotonic()
    with pytest.raises(quadzen.ServerUnavailable, match="no quadzen server reachable"):
        quadzen.connect("tcp/127.0.0.1:9", timeout=1.0)
    assert time.monotonic() - start < 5
