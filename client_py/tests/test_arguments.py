"""The client's own argument checks: a bad argument raises ``InvalidArgument`` (a value out of
range) or ``InvalidArgumentType`` (a wrong type) naming it, before anything reaches the wire
or the server. No server is needed: the envs run on a fake connection that records requests."""

from __future__ import annotations

import contextlib
import inspect
import json
import math
import re
import warnings
from collections.abc import Iterator
from types import SimpleNamespace
from typing import Any, cast

import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from quadzen import _checks, _handle, _transport, _wire
from quadzen._handle import merged_overrides
from quadzen._transport import Connection, PendingReply
from quadzen.env import TrackEnv
from quadzen.errors import EnvClosed, InvalidArgument, InvalidArgumentType, QuadzenError, ServerUnavailable
from quadzen.vector import TrackVectorEnv

HANDLE = 7


def space(names: list[str], low: float, high: float) -> SimpleNamespace:
    n = len(names)
    return SimpleNamespace(
        shape=[n],
        dtype="float32",
        low=np.full(n, low, np.float32),
        high=np.full(n, high, np.float32),
        names=names,
    )


# What the envs read of a make reply; built here rather than decoded, so that these tests
# do not depend on the reply's bytes.
SPEC = SimpleNamespace(
    handle=HANDLE,
    num_envs=1,
    observation=space(["pos_err_x", "pos_err_y"], -np.inf, np.inf),
    action=space(["d_c_cmd", "d_w_x", "d_w_y", "d_w_z"], -1.0, 1.0),
    privileged_names=["mass"],
    control_dt=0.02,
    max_episode_steps=100,
    warmup_steps=10,
    scenario_name="circle",
    action_mode="residual",
    autoreset=0,
    viewer_status="",
    warnings=[],
)


@pytest.fixture(autouse=True)
def make_reply(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(_wire, "decode_make_reply", lambda buf: SPEC)


class Sent(Exception):
    """Raised by the fake connection once a reset or step request has been recorded."""


class FakeConnection:
    """Records every request; answers ``make`` (decoded as ``SPEC``) and ``close``, and raises
    ``Sent`` for the rest, so that a test sees exactly what would have gone out."""

    def __init__(self, server_id: str = "local") -> None:
        self.server_id = server_id
        self.client_id = "fake-client"
        self.recordings_dir = None
        self.requests: list[tuple[str, bytes]] = []
        self.linked: list[str | None] = []
        #: Replies to give, in order, per operation (then ``Sent`` again).
        self.replies: dict[str, list[bytes]] = {}

    def link(self, server_id: str | None = None) -> FakeConnection:
        """The fake is its own link to whichever server is asked for."""
        self.linked.append(server_id)
        return self

    def forget(self, server_id: str) -> None:
        pass

    def request(self, op: str, payload: bytes) -> bytes:
        self.requests.append((op, payload))
        if op == "make":
            return b"make reply"
        if op == "close":
            return b"\x01"
        if self.replies.get(op):
            return self.replies[op].pop(0)
        raise Sent(op)

    def send(self, op: str, payload: bytes) -> PendingReply:
        try:
            return PendingReply.done(self.request(op, payload))
        except Sent as e:
            return PendingReply.failed(e)

    def ops(self) -> list[str]:
        return [op for op, _ in self.requests]

    def last(self, op: str) -> bytes:
        return next(p for o, p in reversed(self.requests) if o == op)


@pytest.fixture
def conn() -> FakeConnection:
    return FakeConnection()


@contextlib.contextmanager
def no_warnings() -> Iterator[None]:
    """Any warning inside becomes an error: an overflowing cast must not warn before it raises."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


def as_connection(fake: FakeConnection) -> Connection:
    return cast("Connection", fake)


def track_env(fake: FakeConnection, **kwargs: Any) -> TrackEnv:
    return TrackEnv("circle", connection=as_connection(fake), **kwargs)


def vector_env(fake: FakeConnection, num_envs: int = 3, **kwargs: Any) -> TrackVectorEnv:
    return TrackVectorEnv(num_envs, "circle", connection=as_connection(fake), **kwargs)


def batch_reply(num_envs: int, **columns: Any) -> bytes:
    """A reply of ``num_envs`` envs of SPEC's observation: zeros, but for ``columns``."""
    d = len(SPEC.observation.names)
    values: dict[str, Any] = {
        "obs": [0.0] * (num_envs * d),
        "reward": [0.0] * num_envs,
        "terminated": [0] * num_envs,
        "truncated": [0] * num_envs,
        "t": [0.0] * num_envs,
        "e_p": [0.0] * num_envs,
        "ref_speed": [0.0] * num_envs,
        "crash": [0] * num_envs,
        "privileged": [0.0] * num_envs,
        "command": [0.0] * (4 * num_envs),
        "final_obs": [],
        "final_mask": [],
        "reset_mask": [0] * num_envs,
    }
    values.update(columns)
    return _wire.encode("BatchReply", num_envs=num_envs, obs_len=d, **values)


def reset_vector_env(fake: FakeConnection, num_envs: int = 3, **kwargs: Any) -> TrackVectorEnv:
    """A vector env past its first reset, the fake's reply to which is all zeros."""
    envs = vector_env(fake, num_envs, **kwargs)
    fake.replies["reset"] = [batch_reply(num_envs, reset_mask=[1] * num_envs)]
    envs.reset()
    return envs


# ---- overrides ------------------------------------------------------------------------------


def test_numpy_scalars_and_arrays_in_overrides_become_python_values() -> None:
    over = {
        "plant": {"latency": np.float32(0.25), "kh": np.float64(0.009), "rotors": np.int64(4)},
        "env": {"randomize": {"drag_scale": np.array([0.8, 1.2]), "on": np.bool_(True)}},
        "episode": {
            "loops": np.array(3, dtype=np.uint8),
            "name": np.str_("x"),
            "flags": np.array([True, False]),
        },
    }
    out = json.loads(merged_overrides(over, None))
    assert out == {
        "plant": {"latency": 0.25, "kh": 0.009, "rotors": 4},
        "env": {"randomize": {"drag_scale": [0.8, 1.2], "on": True}},
        "episode": {"loops": 3, "name": "x", "flags": [True, False]},
    }
    # Bools stay bools and ints stay ints: TOML tells them apart from 1 and 4.0.
    assert out["env"]["randomize"]["on"] is True and out["episode"]["flags"][1] is False
    assert type(out["plant"]["rotors"]) is int and type(out["episode"]["loops"]) is int


@pytest.mark.parametrize("bad", [["plant"], "plant", 3, b"{}"])
def test_overrides_that_are_not_a_mapping_name_the_argument(bad: object) -> None:
    with pytest.raises(InvalidArgumentType, match="overrides must be a mapping of scenario tables"):
        merged_overrides(bad, None)  # type: ignore[arg-type]


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, np.float32("nan"), np.float64("inf")])
def test_non_finite_overrides_are_refused_with_their_key_path(bad: object) -> None:
    with pytest.raises(InvalidArgument, match=r"^overrides\['plant'\]\['latency'\] must be finite, got "):
        merged_overrides({"plant": {"latency": bad}}, None)


def test_a_non_finite_element_of_a_list_or_array_is_named_by_index() -> None:
    with pytest.raises(InvalidArgument, match=r"overrides\['env'\]\['randomize'\]\['drag_scale'\]\[1\]"):
        merged_overrides({"env": {"randomize": {"drag_scale": [0.8, math.nan]}}}, None)
    with pytest.raises(InvalidArgument, match=r"overrides\['wind'\]\[0\]\[2\] must be finite"):
        merged_overrides({"wind": np.array([[0.0, 1.0, np.inf]])}, None)


@pytest.mark.parametrize(
    ("over", "path", "what"),
    [
        ({"plant": {"latency": None}}, r"overrides\['plant'\]\['latency'\]", "no null"),
        ({"plant": {"latency": object()}}, r"overrides\['plant'\]\['latency'\]", "must be a bool, int"),
        ({"plant": {"latency": 1 + 2j}}, r"overrides\['plant'\]\['latency'\]", "must be a bool, int"),
        ({"plant": {"latency": np.complex64(1)}}, r"overrides\['plant'\]\['latency'\]", "complex64"),
        ({"plant": {"latency": np.datetime64(1, "ns")}}, r"overrides\['plant'\]\['latency'\]", "datetime64"),
        ({"plant": {"x": np.array([1j])}}, r"overrides\['plant'\]\['x'\]", "complex128"),
        ({"plant": {1: 0.5}}, r"overrides\['plant'\]", "keys must be str"),
        ({"plant": {"gains": {(1, 2): 0.5}}}, r"overrides\['plant'\]\['gains'\]", "keys must be str"),
    ],
)
def test_values_toml_cannot_hold_are_refused_with_their_key_path(over: Any, path: str, what: str) -> None:
    with pytest.raises(InvalidArgumentType, match=f"^{path}.*{what}"):
        merged_overrides(over, None)


@pytest.mark.parametrize("big", [2**63, -(2**63) - 1, np.uint64(2**64 - 1)])
def test_integers_outside_tomls_64_bits_are_refused(big: object) -> None:
    with pytest.raises(InvalidArgument, match=r"overrides\['episode'\]\['loops'\] = .* 64-bit integer range"):
        merged_overrides({"episode": {"loops": big}}, None)


def test_action_mode_needs_env_to_be_a_mapping_and_itself_a_str() -> None:
    with pytest.raises(
        InvalidArgumentType, match=r"overrides\['env'\] must be a mapping to take action_mode"
    ):
        merged_overrides({"env": 3}, "ctbr")
    with pytest.raises(InvalidArgumentType, match="action_mode must be a str"):
        merged_overrides(None, 3)  # type: ignore[arg-type]
    assert json.loads(merged_overrides({"env": {"x": np.int32(1)}}, "ctbr")) == {
        "env": {"x": 1, "action_mode": "ctbr"}
    }


def test_a_bad_override_sends_nothing(conn: FakeConnection) -> None:
    with pytest.raises(InvalidArgument, match=r"overrides\['plant'\]\['latency'\]"):
        track_env(conn, overrides={"plant": {"latency": math.nan}})
    assert conn.requests == []
    env = track_env(conn, overrides={"plant": {"latency": np.float32(0.5)}})
    assert b'{"plant": {"latency": 0.5}}' in conn.last("make")
    env.close()


# ---- seeds ----------------------------------------------------------------------------------


@pytest.mark.parametrize("bad", [-1, 2**64, -(2**70)])
def test_make_seed_outside_u64_is_refused(conn: FakeConnection, bad: int) -> None:
    with pytest.raises(InvalidArgument, match=r"^seed must be in \[0, 2\*\*64 - 1\], got "):
        track_env(conn, seed=bad)
    with pytest.raises(InvalidArgument, match=r"^seed must be in \[0, 2\*\*64 - 1\]"):
        vector_env(conn, seed=bad)
    assert conn.requests == []


@pytest.mark.parametrize("bad", [-1, 2**64])
def test_reset_seed_outside_u64_is_refused(conn: FakeConnection, bad: int) -> None:
    env = track_env(conn)
    with pytest.raises(InvalidArgument, match=r"^seed must be in \[0, 2\*\*64 - 1\], got "):
        env.reset(seed=bad)
    assert conn.ops() == ["make"]
    env.close()


@pytest.mark.parametrize("bad", [1.5, 2.0, "3", True])
def test_a_seed_that_is_not_an_integer_is_a_type_error(conn: FakeConnection, bad: object) -> None:
    env = track_env(conn)
    with pytest.raises(InvalidArgumentType, match=r"^seed must be an integer, got "):
        env.reset(seed=bad)  # type: ignore[arg-type]
    envs = vector_env(conn)
    with pytest.raises(InvalidArgumentType, match=r"^seed must be an integer, got "):
        envs.reset(seed=bad)  # type: ignore[arg-type]
    assert conn.ops() == ["make", "make"]


def test_numpy_integer_seeds_are_accepted(conn: FakeConnection) -> None:
    env = track_env(conn)
    with pytest.raises(Sent):
        env.reset(seed=np.int64(5))  # type: ignore[arg-type]
    assert conn.last("reset") == _wire.encode_reset(HANDLE, [5], None)
    envs = vector_env(conn)
    with pytest.raises(Sent):
        envs.reset(seed=np.uint64(7))  # type: ignore[arg-type]
    assert conn.last("reset") == _wire.encode_reset(HANDLE, [7, 8, 9], None)


def test_vector_seeds_name_the_bad_element(conn: FakeConnection) -> None:
    envs = vector_env(conn)
    with pytest.raises(InvalidArgument, match=r"^seed\[1\] must be in \[0, 2\*\*64 - 1\], got -1"):
        envs.reset(seed=[0, -1, 2])
    with pytest.raises(InvalidArgument, match=r"^seed\[2\] must be in .* got 18446744073709551616"):
        envs.reset(seed=np.array([0, 1, 2**64], dtype=object))  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentType, match=r"^seed\[0\] must be an integer, got float"):
        envs.reset(seed=[0.5, 1, 2])  # type: ignore[list-item]
    assert conn.ops() == ["make"]


def test_vector_seed_plus_env_index_must_fit_u64(conn: FakeConnection) -> None:
    envs = vector_env(conn, num_envs=3)
    with pytest.raises(InvalidArgument, match=r"seed must be at most 2\*\*64 - 3 for 3 envs"):
        envs.reset(seed=2**64 - 2)
    assert conn.ops() == ["make"]
    with pytest.raises(Sent):
        envs.reset(seed=2**64 - 3)
    assert conn.last("reset") == _wire.encode_reset(HANDLE, [2**64 - 3, 2**64 - 2, 2**64 - 1], None)


def test_handle_reset_checks_its_seeds(conn: FakeConnection) -> None:
    envs = vector_env(conn, num_envs=2)
    with pytest.raises(InvalidArgument, match=r"^seeds\[1\] must be in \[0, 2\*\*64 - 1\]"):
        envs._handle.reset([0, 2**64])
    with pytest.raises(InvalidArgumentType, match=r"^seeds must be a sequence of integers"):
        envs._handle.reset("01")  # type: ignore[arg-type]
    assert conn.ops() == ["make"]


# ---- num_envs, timeout, render_envs ---------------------------------------------------------


@pytest.mark.parametrize("bad", [0, -3, 2**32, 2**40])
def test_num_envs_outside_u32_is_refused(conn: FakeConnection, bad: int) -> None:
    with pytest.raises(InvalidArgument, match=rf"^num_envs must be in \[1, 2\*\*32 - 1\], got {bad}$"):
        vector_env(conn, num_envs=bad)
    assert conn.requests == []


@pytest.mark.parametrize("bad", [2.0, "4", None, True])
def test_num_envs_must_be_an_integer(conn: FakeConnection, bad: object) -> None:
    with pytest.raises(InvalidArgumentType, match=r"^num_envs must be an integer"):
        vector_env(conn, num_envs=bad)  # type: ignore[arg-type]
    assert conn.requests == []


@pytest.mark.parametrize("bad", [0, 0.0, -1.0, math.nan, math.inf, -math.inf, 1e10])
def test_timeout_must_be_positive_finite_seconds(conn: FakeConnection, bad: float) -> None:
    with pytest.raises(InvalidArgument, match=r"^timeout must be a number of seconds in \(0, 1e\+09\], got "):
        _checks.timeout(bad)
    with pytest.raises(InvalidArgument, match=r"^timeout must be"):
        track_env(conn, timeout=bad)
    with pytest.raises(InvalidArgument, match=r"^timeout must be"):
        vector_env(conn, timeout=bad)
    assert conn.requests == []


def test_timeout_types_and_the_name_given(conn: FakeConnection) -> None:
    with pytest.raises(InvalidArgumentType, match=r"^timeout must be a number of seconds, got str '1'"):
        track_env(conn, timeout="1")
    with pytest.raises(InvalidArgumentType, match=r"^timeout must be a number of seconds, got bool True"):
        vector_env(conn, timeout=True)
    assert conn.requests == []
    assert _checks.timeout(5) == 5.0 and type(_checks.timeout(np.float32(0.5))) is float
    with pytest.raises(InvalidArgument, match=r"^connect_timeout must be .* got nan"):
        _checks.timeout(math.nan, "connect_timeout")


@pytest.mark.parametrize(
    ("bad", "cls"), [([-1], InvalidArgument), ([0, 2**32], InvalidArgument), (["0"], InvalidArgumentType)]
)
def test_render_envs_must_be_env_indices(conn: FakeConnection, bad: list[Any], cls: type[Exception]) -> None:
    with pytest.raises(cls, match=r"^render_envs\[\d\] must be"):
        vector_env(conn, num_envs=2, render_envs=bad)
    assert conn.requests == []


# ---- server_id ------------------------------------------------------------------------------


def test_server_id_defaults_to_none() -> None:
    for init in (TrackEnv.__init__, TrackVectorEnv.__init__):
        assert inspect.signature(init).parameters["server_id"].default is None


def test_a_server_id_with_a_connection_picks_that_server_of_the_connection() -> None:
    fake = FakeConnection(server_id="lab")
    with pytest.raises(InvalidArgumentType, match=r"^server_id must be a str or None"):
        track_env(fake, server_id=3)
    with pytest.raises(InvalidArgument, match=r"^server_id must not be empty"):
        vector_env(fake, server_id="")
    assert fake.requests == [] and fake.linked == []
    track_env(fake, server_id="other").close()
    vector_env(fake).close()
    assert fake.linked == ["other", None]
    assert fake.ops() == ["make", "close", "make", "close"]


def test_without_a_connection_server_id_none_means_local(monkeypatch: pytest.MonkeyPatch) -> None:
    asked: list[str] = []

    def acquire(endpoint: str, server_id: str, timeout: float, spawn: bool) -> Connection:
        asked.append(server_id)
        return as_connection(FakeConnection(server_id))

    monkeypatch.setattr(_handle, "acquire_shared", acquire)
    monkeypatch.setattr(_handle, "release_shared", lambda conn: None)
    TrackEnv("circle").close()
    TrackEnv("circle", server_id="lab").close()
    with pytest.raises(InvalidArgument, match=r"^server_id must not be empty"):
        TrackEnv("circle", server_id="")
    assert asked == ["local", "lab"]


# ---- actions --------------------------------------------------------------------------------


def test_a_finite_action_outside_float32_is_named_not_sent_as_inf(
    conn: FakeConnection, monkeypatch: pytest.MonkeyPatch
) -> None:
    env = track_env(conn)
    with (
        no_warnings(),
        pytest.raises(
            InvalidArgument, match=r"^action: env 0, element 2 = 1e\+39 is outside float32's range"
        ),
    ):
        env.step(np.array([0.0, 0.0, 1e39, 0.0]))
    envs = reset_vector_env(conn, num_envs=3)
    bad = np.zeros((3, 4))
    bad[1, 3] = -1e39
    with (
        no_warnings(),
        pytest.raises(InvalidArgument, match=r"^action: env 1, element 3 = -1e\+39 is outside"),
    ):
        envs.step(bad)
    with pytest.raises(InvalidArgument, match=r"env 2, element 0 = 1e\+300"):
        envs.step(np.array([0.0] * 8 + [1e300, 0.0, 0.0, 0.0], dtype=np.longdouble))
    assert conn.ops() == ["make", "make", "reset"]
    # In range, a float64 action is cast and sent; NaN and inf are the server's to name.
    with pytest.raises(Sent):
        envs.step(np.full((3, 4), 3e38))
    assert conn.last("step") == _wire.encode_step(HANDLE, np.full((3, 4), 3e38, np.float32))
    with pytest.raises(Sent):
        envs.step(np.array([[np.nan, 0, 0, 0], [0, np.inf, 0, 0], [0, 0, 0, 0]]))

    # The fast path (C-contiguous float32) is left alone: float32 cannot be out of its range.
    def never(*args: object) -> None:
        raise AssertionError("the fast path must not check the float32 range")

    monkeypatch.setattr(_checks, "float32_actions", never)
    a = np.arange(12, dtype=np.float32).reshape(3, 4)
    with pytest.raises(Sent):
        envs.step(a)
    assert conn.last("step") == _wire.encode_step(HANDLE, a)


def test_wrong_action_shapes_and_dtypes_are_typed(conn: FakeConnection) -> None:
    env = track_env(conn)
    for shape in [(3,), (1, 4), (2, 2), ()]:
        with pytest.raises(
            InvalidArgument, match=rf"^action shape {re.escape(str(shape))}: this env takes one"
        ):
            env.step(np.zeros(shape, np.float32))
    with pytest.raises(InvalidArgumentType, match=r"^action must hold real numbers, got dtype <U1"):
        env.step(np.array(["a", "b", "c", "d"]))
    # A string is no action of the wrong shape: the type is named, not the shape.
    for bad in ["0 0 0 0", "a", b"\x00\x00\x00\x00", None, {"a": 1}]:
        with pytest.raises(InvalidArgumentType, match=r"^action must hold real numbers"):
            env.step(bad)  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentType, match="dtype complex128"):
        env.step(np.zeros(4, complex))
    envs = reset_vector_env(conn, num_envs=2)
    with pytest.raises(InvalidArgumentType, match=r"^action must hold real numbers, got dtype <U"):
        envs.step("0 0 0 0")
    with pytest.raises(InvalidArgument, match=r"^action shape \(1, 4\) does not fit 2 envs x 4"):
        envs.step(np.zeros((1, 4), np.float32))
    assert conn.ops() == ["make", "make", "reset"]


def test_the_vector_env_needs_a_reset_before_its_first_step(conn: FakeConnection) -> None:
    envs = vector_env(conn, num_envs=2)
    zeros = np.zeros((2, 4), np.float32)
    for call in (lambda: envs.step(zeros), lambda: envs.step_async(zeros)):
        with pytest.raises(gymnasium.error.ResetNeeded, match=r"^step(_async)?\(\) before reset\(\)"):
            call()
    assert conn.ops() == ["make"], "nothing was sent"
    conn.replies["reset"] = [batch_reply(2, reset_mask=[1, 1])]
    envs.reset()
    with pytest.raises(Sent):
        envs.step(zeros)


def test_calls_after_close_say_the_env_is_closed(conn: FakeConnection) -> None:
    env = track_env(conn)
    envs = reset_vector_env(conn, num_envs=2)
    never_reset = vector_env(conn, num_envs=2)
    for e in (env, envs, never_reset):
        e.close()
    for call in (
        lambda: env.step(np.zeros(4, np.float32)),
        lambda: env.reset(),
        lambda: envs.step(np.zeros((2, 4), np.float32)),
        lambda: envs.step_async(np.zeros((2, 4), np.float32)),
        lambda: envs.reset(),
        lambda: never_reset.step(np.zeros((2, 4), np.float32)),
    ):
        with pytest.raises(
            EnvClosed, match=r"^(step|reset|step_async): this env is closed \(close\(\) was called\)"
        ):
            call()
    assert issubclass(EnvClosed, gymnasium.error.ClosedEnvironmentError)
    assert issubclass(EnvClosed, QuadzenError)


@pytest.mark.parametrize(
    ("given", "mode"),
    [
        ("same_step", AutoresetMode.SAME_STEP),
        ("SAME_STEP", AutoresetMode.SAME_STEP),
        ("SameStep", AutoresetMode.SAME_STEP),
        ("next-step", AutoresetMode.NEXT_STEP),
        ("Disabled", AutoresetMode.DISABLED),
        (AutoresetMode.DISABLED, AutoresetMode.DISABLED),
    ],
)
def test_autoreset_mode_takes_the_enum_or_its_name(
    conn: FakeConnection, given: Any, mode: AutoresetMode
) -> None:
    envs = vector_env(conn, num_envs=2, autoreset_mode=given)
    assert envs.autoreset_mode is mode and envs.metadata["autoreset_mode"] is mode


@pytest.mark.parametrize("bad", ["sometimes", "", 1, None])
def test_a_bad_autoreset_mode_lists_the_modes(conn: FakeConnection, bad: Any) -> None:
    with pytest.raises(
        InvalidArgument,
        match=r"autoreset_mode=.*: expected one of AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP, "
        r"AutoresetMode.DISABLED, or its name as a string",
    ):
        vector_env(conn, num_envs=2, autoreset_mode=bad)
    assert conn.ops() == []


@pytest.mark.parametrize(
    "bad", ["localhost:7447", "127.0.0.1:7447", "tcp:127.0.0.1:7447", "tcp://host:7447", "", "TCP/x"]
)
def test_an_endpoint_without_its_protocol_is_refused_before_a_session_opens(
    bad: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    def never(*args: object) -> None:
        raise AssertionError("no session may open for a malformed endpoint")

    monkeypatch.setattr(_transport.zenoh, "open", never)
    with pytest.raises(
        InvalidArgument, match=r"is not of the form <protocol>/<address>, e\.g\. 'tcp/127\.0\.0\.1:7447'"
    ):
        Connection(bad)
    if bad:  # an empty endpoint= means the default one, as None does
        with pytest.raises(InvalidArgument, match=r"is not of the form <protocol>/<address>"):
            TrackEnv("circle", endpoint=bad)
    with pytest.raises(InvalidArgumentType, match="endpoint must be a string"):
        Connection(7447)  # type: ignore[arg-type]


def test_a_bare_host_and_port_gets_the_tcp_spelling_to_use() -> None:
    with pytest.raises(InvalidArgument, match=r"did you mean 'tcp/localhost:7447'\?"):
        _transport.check_endpoint("localhost:7447")
    for good in [
        "tcp/127.0.0.1:7447",
        "tls/host:7447",
        "udp/[::1]:7447",
        "unixsock-stream//tmp/q.sock",
        "quic/h:1#iface=lo",
    ]:
        assert _transport.check_endpoint(good) == good


@pytest.mark.parametrize("kind", ["missing", "directory", "not executable"])
def test_a_quadzen_server_that_is_no_program_names_the_variable(
    kind: str, tmp_path: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    target = tmp_path / "quadzen"
    if kind == "directory":
        target.mkdir()
    elif kind == "not executable":
        target.write_text("")
    monkeypatch.setenv("QUADZEN_SERVER", str(target))
    why = {"missing": "does not exist", "directory": "is a directory", "not executable": "is not executable"}[
        kind
    ]
    with pytest.raises(
        ServerUnavailable,
        match=rf"^\$QUADZEN_SERVER='.*quadzen' {why}: point it at the quadzen server binary",
    ):
        _transport.check_server_variable()


# ---- the error classes ----------------------------------------------------------------------


def test_argument_errors_are_quadzen_errors_and_builtin_ones(conn: FakeConnection) -> None:
    with pytest.raises(InvalidArgument) as value_err:
        track_env(conn, seed=-1)
    with pytest.raises(InvalidArgumentType) as type_err:
        track_env(conn, seed="0")
    assert isinstance(value_err.value, QuadzenError) and isinstance(value_err.value, ValueError)
    assert isinstance(type_err.value, QuadzenError) and isinstance(type_err.value, TypeError)


@pytest.mark.parametrize(
    ("rerun", "sink"),
    [
        ("save=out/f.rrd", "save="),
        ("connect=rerun+http://10.0.0.2:9876/proxy", "connect=rerun+http://10.0.0.2"),
    ],
)
def test_viewer_sinks_take_the_cli_grammar(rerun: str, sink: str) -> None:
    from quadzen import _viewer

    assert _viewer.viewer_sink(None, rerun).startswith(sink)


@pytest.mark.parametrize("rerun", ["save:f.rrd", "connect:rerun+http://127.0.0.1:9876/proxy"])
def test_the_old_colon_grammar_is_refused_with_the_spelling_to_use(rerun: str) -> None:
    from quadzen import _viewer

    kind = rerun.split(":")[0]
    with pytest.raises(ValueError, match=f"write {kind}="):
        _viewer.viewer_sink(None, rerun)
