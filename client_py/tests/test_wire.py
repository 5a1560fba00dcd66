"""The Python codec against the Rust side's golden vectors (``tests/vectors``): every message
decodes field by field to the values the Rust test wrote, and requests encode to the same bytes."""

from __future__ import annotations

import contextlib
import json
import math
import re
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from quadzen import _wire

VECTORS = Path(__file__).resolve().parents[2] / "tests" / "vectors"


def load(name: str) -> tuple[bytes, dict[str, Any]]:
    return (VECTORS / f"{name}.bin").read_bytes(), json.loads((VECTORS / f"{name}.json").read_text())


def same(decoded: Any, expected: Any, path: str = "") -> None:
    """Field-by-field equality; JSON null stands for a non-finite float."""
    if isinstance(expected, dict):
        for k, v in expected.items():
            same(getattr(decoded, k), v, f"{path}.{k}")
    elif isinstance(expected, list):
        # The vectors hold arrays flat; the decoder gives them one row per env.
        values = list(np.ravel(decoded) if isinstance(decoded, np.ndarray) else decoded)
        assert len(values) == len(expected), path
        for i, (d, e) in enumerate(zip(values, expected, strict=True)):
            same(d, e, f"{path}[{i}]")
    elif expected is None:
        assert not math.isfinite(float(decoded)), path
    elif isinstance(expected, float):
        assert float(decoded) == pytest.approx(expected, rel=1e-7), path
    else:
        assert decoded == expected, path


@pytest.mark.parametrize(
    ("name", "decode"),
    [
        ("hello_reply", _wire.decode_hello_reply),
        ("make_reply", _wire.decode_make_reply),
        ("batch_reply", _wire.decode_batch_reply),
        ("close_reply", _wire.decode_close_reply),
        ("error_reply", _wire.decode_error_reply),
        ("render_reply", _wire.decode_render_reply),
    ],
)
def test_replies_decode_to_the_rust_values(name: str, decode: Any) -> None:
    raw, expected = load(name)
    decoded = decode(raw)
    if name == "close_reply":
        expected = {"closed": bool(expected["closed"])}
    if name == "render_reply":
        # Row-major RGB: pixel (row 1, column 2) is bytes 15..18.
        np.testing.assert_array_equal(decoded.rgb[1, 2], expected["rgb"][15:18])
        expected = {**expected, "rgb": expected["rgb"]}
        decoded = _wire.RenderReply(decoded.width, decoded.height, decoded.rgb.reshape(-1))
    same(decoded, expected)


def test_requests_encode_to_the_rust_bytes() -> None:
    raw, _ = load("hello")
    assert _wire.encode_hello() == raw

    raw, e = load("make_request")
    assert (
        _wire.encode_make(
            client_id=e["client_id"],
            scenario=e["scenario"],
            inline=bool(e["inline"]),
            overrides_json=e["overrides_json"],
            num_envs=e["num_envs"],
            seed=e["seed"],
            autoreset=e["autoreset"],
            viewer=e["viewer"],
            view_envs=e["view_envs"],
            view_run=e["view_run"],
            recording_id=e["recording_id"],
        )
        == raw
    )

    raw, e = load("reset_request")
    assert _wire.encode_reset(e["handle"], e["seeds"], np.array(e["mask"], dtype=bool)) == raw

    raw, e = load("step_request")
    actions = np.array(e["actions"], dtype=np.float32)
    assert _wire.encode_step(e["handle"], actions) == raw
    # The handle's cached head, as the step's fast path sends it.
    assert _wire.step_head(e["handle"], actions.size // 4) + actions.tobytes() == raw

    raw, e = load("close_request")
    assert _wire.encode_close(e["handle"]) == raw

    raw, e = load("render_request")
    assert _wire.encode_render(e["handle"], e["env"], e["width"], e["height"], e["camera"]) == raw


def test_batch_reply_arrays_are_views_not_copies() -> None:
    raw, _ = load("batch_reply")
    r = _wire.decode_batch_reply(raw)
    assert r.obs.base is not None and not r.obs.flags.writeable
    assert r.obs.dtype == np.dtype("<f4")


def batch(n: int, d: int, p: int, final: bool, rng: np.random.Generator) -> bytes:
    f = lambda k: rng.standard_normal(k).astype(np.float32)  # noqa: E731
    u = lambda k: rng.integers(0, 256, k).astype(np.uint8)  # noqa: E731
    return _wire.encode(
        "BatchReply",
        num_envs=n,
        obs_len=d,
        obs=f(n * d),
        reward=f(n),
        terminated=u(n),
        truncated=u(n),
        t=f(n),
        e_p=f(n),
        ref_speed=f(n),
        crash=u(n),
        privileged=f(n * p),
        command=f(4 * n),
        final_obs=f(n * d if final else 0),
        final_mask=u(n if final else 0),
        reset_mask=u(n),
    )


def columns(r: _wire.BatchReply) -> list[Any]:
    return [getattr(r, name) for name in _wire._COLUMN_NAMES]


@pytest.mark.parametrize(("n", "d", "p", "final"), [(1, 31, 11, False), (3, 5, 2, True), (64, 31, 11, False)])
def test_the_cached_layout_decodes_as_the_field_by_field_decoder(n: int, d: int, p: int, final: bool) -> None:
    rng = np.random.default_rng(n)
    first, second = batch(n, d, p, final, rng), batch(n, d, p, final, rng)
    _wire.decode_batch_reply(first)  # learns the layout
    fast, slow = _wire.decode_batch_reply(second), _wire._shaped(_wire._batch(second))
    assert (fast.num_envs, fast.obs_len) == (slow.num_envs, slow.obs_len)
    for a, b in zip(columns(fast), columns(slow), strict=True):
        assert (a.dtype, a.shape) == (b.dtype, b.shape) and not a.flags.writeable
        # Bytes, not values: the random flag bytes are not canonical bools.
        assert a.tobytes() == b.tobytes()
    assert fast.obs.shape == (n, d) and fast.privileged.shape == (n, p) and fast.command.shape == (n, 4)
    assert fast.terminated.dtype == np.bool_ and fast.final_obs.shape == ((n, d) if final else (0, d))


def test_a_reply_of_the_same_length_but_other_columns_is_not_cut_by_the_cached_layout() -> None:
    rng = np.random.default_rng(0)
    first = batch(1, 8, 11, False, rng)
    _wire.decode_batch_reply(first)  # learns the layout
    # One float moved from `privileged` to `t`: same length and header, other column lengths.
    fields = {
        name: getattr(_wire._batch(first), name) for name in ("num_envs", "obs_len", *_wire._COLUMN_NAMES)
    }
    other = _wire.encode(
        "BatchReply", **{**fields, "t": np.zeros(2, np.float32), "privileged": fields["privileged"][1:]}
    )
    assert len(other) == len(first) and other[:8] == first[:8]
    # Cut by the cached layout, it would decode without a word; the long way finds t too long.
    with pytest.raises(_wire.WireError, match="do not match 1 envs x 8"):
        _wire.decode_batch_reply(other)
    with pytest.raises(_wire.WireError):
        _wire.decode_batch_reply(other[:-1])


@given(
    handle=st.integers(0, 2**128 - 1),
    actions=st.lists(st.floats(width=32, allow_nan=False), max_size=64),
)
def test_step_requests_put_a_128_bit_handle_then_actions_at_byte_28(
    handle: int, actions: list[float]
) -> None:
    a = np.array(actions, dtype=np.float32)
    raw = _wire.encode_step(handle, a)
    assert struct.unpack_from("<I", raw) == (_wire.PROTOCOL_VERSION,)
    assert int.from_bytes(raw[4:20], "little") == handle
    assert struct.unpack_from("<Q", raw, 20) == (len(actions),)
    np.testing.assert_array_equal(np.frombuffer(raw, "<f4", offset=28), a)


@given(st.binary(max_size=200))
def test_arbitrary_bytes_never_crash_the_decoder(raw: bytes) -> None:
    for decode in (_wire.decode_batch_reply, _wire.decode_make_reply, _wire.decode_hello_reply):
        with contextlib.suppress(_wire.WireError, UnicodeDecodeError, ValueError):
            decode(raw)


def test_truncated_reply_names_the_position() -> None:
    raw, _ = load("batch_reply")
    with pytest.raises(_wire.WireError, match="payload ends"):
        _wire.decode_batch_reply(raw[:-3])


DOCS = Path(__file__).resolve().parents[2] / "docs" / "protocol.md"


def test_the_protocol_page_lists_every_message_as_the_schema_does() -> None:
    """docs/protocol.md spells each message `Name { field: type, ... }`; the fields, in order,
    must be the schema's, so the page cannot drift from the wire."""
    text = " ".join(DOCS.read_text().split())
    messages = _wire.SCHEMA["messages"]
    for name, container in messages.items():
        if name == "SpaceSpec" or "STRUCT" not in container:
            continue
        found = re.search(rf"`{name} \{{([^}}]*)\}}", text)
        assert found, f"docs/protocol.md does not spell out {name}"
        documented = [f.split(":")[0].strip() for f in found.group(1).split(",") if ":" in f]
        assert documented == [next(iter(f)) for f in container["STRUCT"]], name


def test_the_protocol_page_lists_every_error_code() -> None:
    from quadzen.codes import ErrorCode

    table = re.finditer(r"^\| (\d+) \| (\w+) \|", DOCS.read_text(), re.M)
    rows = {m.group(2): int(m.group(1)) for m in table}
    assert rows == {c.name.lower(): int(c) for c in ErrorCode}
