"""The wire format, built from ``protocol.json``: the message layouts and codes that the
server's protocol crate writes (``make vectors``), so this module knows no layout of its own.

bincode 2 with fixed-width little-endian integers: integers are ``<u1/<u4/<u8``, ``f32``/``f64``
little-endian, a string or a sequence is a ``u64`` length then its elements. Float and byte
columns in replies are read-only ``numpy.frombuffer`` views into the reply bytes, never copied.

Each reply type below is a dataclass whose fields must be the schema's, in its order; on import
the module checks that, and the codes of ``codes.py``, against the schema. Adding a field to a
message on the Rust side then fails here by name until the dataclass, its consumer, has it.
"""

from __future__ import annotations

import dataclasses
import json
import struct
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from typing import Any, Final

import numpy as np
import numpy.typing as npt

from quadzen import codes


class WireError(ValueError):
    """A payload that does not decode as the expected message."""


def _load_schema() -> dict[str, Any]:
    schema: dict[str, Any] = json.loads(resources.files("quadzen").joinpath("protocol.json").read_text())
    return schema


SCHEMA: Final = _load_schema()
PROTOCOL_VERSION: Final[int] = SCHEMA["protocol_version"]
#: The largest request a server decodes.
MAX_REQUEST_BYTES: Final[int] = SCHEMA["max_request_bytes"]
#: Key templates, with ``{server_id}``, ``{operation}`` and ``{client_id}`` to fill in.
KEYS: Final[dict[str, str]] = SCHEMA["keys"]


def operation_key(server_id: str, operation: str) -> str:
    return KEYS["operation"].format(server_id=server_id, operation=operation)


def client_token_key(server_id: str, client_id: str) -> str:
    return KEYS["client_token"].format(server_id=server_id, client_id=client_id)


def server_token_key(server_id: str) -> str:
    return KEYS["server_token"].format(server_id=server_id)


F32 = npt.NDArray[np.float32]
U8 = npt.NDArray[np.uint8]
BOOL = npt.NDArray[np.bool_]

_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
# The formats read as numpy views (the bulk columns) and as lists of ints (small metadata).
_VIEWS: Final[dict[str, np.dtype[Any]]] = {"F32": np.dtype("<f4"), "U8": np.dtype("u1")}
_INT_LISTS: Final[dict[str, np.dtype[Any]]] = {"U32": np.dtype("<u4"), "U64": np.dtype("<u8")}
#: Arrays up to this size are copied into a request rather than viewed (measured: a memoryview
#: costs more than copying a few kilobytes).
_SMALL_ARRAY_BYTES: Final = 4096
_SCALARS: Final = {
    "U8": struct.Struct("<B"),
    "U16": struct.Struct("<H"),
    "U32": _U32,
    "U64": _U64,
    "F32": struct.Struct("<f"),
    "F64": struct.Struct("<d"),
}


class _Reader:
    __slots__ = ("buf", "pos")

    def __init__(self, buf: bytes) -> None:
        self.buf = buf
        self.pos = 0

    def take(self, n: int) -> int:
        start = self.pos
        if start + n > len(self.buf):
            raise WireError(f"payload ends at byte {len(self.buf)}, needed {start + n}")
        self.pos = start + n
        return start

    def length(self) -> int:
        return int(_U64.unpack_from(self.buf, self.take(8))[0])

    def done(self, what: str) -> None:
        if self.pos != len(self.buf):
            raise WireError(f"malformed {what}: {len(self.buf) - self.pos} trailing bytes")


_Read = Callable[[_Reader], Any]
_Write = Callable[[list[Any], Any], None]


def _fields(name: str) -> list[tuple[str, Any]]:
    try:
        container = SCHEMA["messages"][name]
    except KeyError:
        raise WireError(f"the protocol schema has no message {name}") from None
    return [next(iter(f.items())) for f in container["STRUCT"]]


def _read_scalar(s: struct.Struct) -> _Read:
    return lambda r: s.unpack_from(r.buf, r.take(s.size))[0]


def _read_view(dtype: np.dtype[Any]) -> _Read:
    def read(r: _Reader) -> npt.NDArray[Any]:
        n = r.length()
        return np.frombuffer(r.buf, dtype=dtype, count=n, offset=r.take(n * dtype.itemsize))

    return read


def _read_string(r: _Reader) -> str:
    n = r.length()
    start = r.take(n)
    return r.buf[start : start + n].decode()


def _reader(fmt: Any) -> _Read:
    if isinstance(fmt, str) and fmt in _SCALARS:
        return _read_scalar(_SCALARS[fmt])
    if fmt == "U128":
        return lambda r: int.from_bytes(r.buf[r.take(16) : r.pos], "little")
    if fmt == "STR":
        return _read_string
    if (column := _column_dtype(fmt)) is not None:
        return _read_view(column)
    if isinstance(fmt, dict) and "SEQ" in fmt:
        item = fmt["SEQ"]
        if isinstance(item, str) and item in _INT_LISTS:
            view = _read_view(_INT_LISTS[item])
            return lambda r: [int(x) for x in view(r)]
        read_item = _reader(item)
        return lambda r: [read_item(r) for _ in range(r.length())]
    if isinstance(fmt, dict) and "TYPENAME" in fmt:
        return _struct_reader(_CLASSES[fmt["TYPENAME"]])
    raise WireError(f"the protocol schema uses a format this client cannot read: {fmt!r}")


def _struct_reader(cls: type[Any]) -> _Read:
    name = cls.__name__
    schema_names = [n for n, _ in _fields(name)]
    declared = [f.name for f in dataclasses.fields(cls)]
    if schema_names != declared:
        raise WireError(f"_wire.{name} has fields {declared}; the protocol's {name} has {schema_names}")
    # Columns (the bulk of a batch reply) are read inline; other fields through their reader.
    plan = [
        (_column_dtype(fmt), None if _column_dtype(fmt) is not None else _reader(fmt))
        for _, fmt in _fields(name)
    ]
    length = _U64.unpack_from
    frombuffer = np.frombuffer

    def read(r: _Reader) -> Any:
        buf, values = r.buf, []
        for dtype, other in plan:
            if dtype is None:
                values.append(other(r))  # type: ignore[misc]
                continue
            pos = r.take(8)
            n = length(buf, pos)[0]
            values.append(frombuffer(buf, dtype=dtype, count=n, offset=r.take(n * dtype.itemsize)))
        return cls(*values)

    return read


def _column_dtype(fmt: Any) -> np.dtype[Any] | None:
    if fmt == "BYTES":
        return _VIEWS["U8"]
    item = fmt.get("SEQ") if isinstance(fmt, dict) else None
    if isinstance(item, str) and item in _VIEWS:
        return _VIEWS[item]
    return None


def _writer(fmt: Any) -> _Write:
    """A function appending the encoding of one field to a list of parts. Arrays go in as
    memoryviews, so that the final join is the only copy of their data."""
    if isinstance(fmt, str) and fmt in _SCALARS:
        pack = _SCALARS[fmt].pack
        return lambda parts, x: parts.append(pack(x))
    if fmt == "U128":
        return lambda parts, x: parts.append(int(x).to_bytes(16, "little"))
    if fmt == "STR":

        def write_str(parts: list[Any], s: str) -> None:
            b = s.encode()
            parts += (_U64.pack(len(b)), b)

        return write_str
    arrays = {**_VIEWS, **_INT_LISTS}
    if isinstance(fmt, dict) and isinstance(fmt.get("SEQ"), str) and fmt["SEQ"] in arrays:
        dtype = arrays[fmt["SEQ"]]

        def write_array(parts: list[Any], xs: Any) -> None:
            # No conversion copy for an array already of the right dtype and layout. A small one
            # is copied with tobytes (cheaper than a memoryview); a large one goes in as a view,
            # so that the final join is the only copy of its data.
            a = np.ascontiguousarray(xs, dtype=dtype)
            parts.append(_U64.pack(a.size))
            parts.append(a.tobytes() if a.nbytes <= _SMALL_ARRAY_BYTES else a.data.cast("B"))

        return write_array
    raise WireError(f"the protocol schema uses a format this client cannot write: {fmt!r}")


def _message_encoder(name: str, head: bytes = b"") -> Callable[..., bytes]:
    """An encoder of message ``name`` taking its fields by keyword (after ``head``)."""
    writers = [(n, _writer(fmt)) for n, fmt in _fields(name)[(1 if head else 0) :]]
    names = [n for n, _ in writers]

    def encode(**values: Any) -> bytes:
        parts: list[Any] = [head]
        try:
            for n, write in writers:
                write(parts, values[n])
        except KeyError:
            raise WireError(f"{name} needs the fields {names}, got {sorted(values)}") from None
        if len(values) != len(names):
            raise WireError(f"{name} needs the fields {names}, got {sorted(values)}")
        return b"".join(parts)

    return encode


def _encoder(name: str) -> Callable[..., bytes]:
    """An encoder of request ``name`` taking every field but ``version`` by keyword."""
    fields = _fields(name)
    if not fields or fields[0][0] != "version":
        raise WireError(f"the protocol schema's {name} does not start with its version")
    return _message_encoder(name, _U32.pack(PROTOCOL_VERSION))


def encode(name: str, **values: Any) -> bytes:
    """Any message of the schema from its fields, e.g. a reply (for tests and fuzzers; the
    client itself only encodes requests, with the ``encode_*`` functions below)."""
    return _message_encoder(name)(**values)


def _check_codes() -> None:
    for name, enum in codes.ALL.items():
        schema = {c["name"]: c["value"] for c in SCHEMA["codes"][name]}
        ours = {m.name.lower(): m.value for m in enum}
        if schema != ours:
            raise WireError(f"quadzen.codes.{name} is {ours}; the protocol schema has {schema}")


# ---- replies ----------------------------------------------------------------------------


@dataclass(frozen=True)
class HelloReply:
    protocol_version: int
    server_version: str
    build_id: str
    capabilities: list[str]
    scenarios: list[str]
    live_handles: int
    live_envs: int


@dataclass(frozen=True)
class SpaceSpec:
    shape: list[int]
    dtype: str
    low: F32
    high: F32
    names: list[str]


@dataclass(frozen=True)
class MakeReply:
    handle: int
    num_envs: int
    observation: SpaceSpec
    action: SpaceSpec
    privileged_names: list[str]
    control_dt: float
    max_episode_steps: int
    warmup_steps: int
    scenario_name: str
    action_mode: str
    autoreset: int
    viewer_status: str
    warnings: list[str]


@dataclass(slots=True)
class BatchReply:
    """One row per env; every array is a read-only view into the reply bytes. ``obs`` is N x D,
    ``privileged`` N x P, ``command`` N x 4 (c_cmd, w_des x, y, z applied in the step).
    ``final_obs`` (N x D) and ``final_mask`` are empty unless the handle autoresets on the same
    step. The episode flags are bool (0 or 1 on the wire)."""

    num_envs: int
    obs_len: int
    obs: F32
    reward: F32
    terminated: BOOL
    truncated: BOOL
    t: F32
    e_p: F32
    ref_speed: F32
    crash: U8
    privileged: F32
    command: F32
    final_obs: F32
    final_mask: BOOL
    reset_mask: U8


@dataclass(frozen=True)
class RenderReply:
    """``rgb`` is a read-only height x width x 3 uint8 view into the reply bytes."""

    width: int
    height: int
    rgb: U8


@dataclass(frozen=True)
class CloseReply:
    closed: int


@dataclass(frozen=True)
class ErrorReply:
    code: int
    message: str


_CLASSES: Final[dict[str, type[Any]]] = {
    cls.__name__: cls
    for cls in (HelloReply, SpaceSpec, MakeReply, BatchReply, RenderReply, CloseReply, ErrorReply)
}


def _decoder(cls: type[Any], what: str) -> Callable[[bytes], Any]:
    read = _struct_reader(cls)

    def decode(buf: bytes) -> Any:
        r = _Reader(buf)
        out = read(r)
        r.done(what)
        return out

    return decode


_check_codes()
_hello = _decoder(HelloReply, "hello reply")
_make = _decoder(MakeReply, "make reply")
_batch = _decoder(BatchReply, "batch reply")
_render = _decoder(RenderReply, "render reply")
_close = _decoder(CloseReply, "close reply")
_error = _decoder(ErrorReply, "error reply")


def decode_hello_reply(buf: bytes) -> HelloReply:
    out: HelloReply = _hello(buf)
    return out


def decode_make_reply(buf: bytes) -> MakeReply:
    out: MakeReply = _make(buf)
    return out


class _BatchLayout:
    """Where every column of one batch reply layout sits, learnt from a reply decoded the long
    way: a handle's replies all share one (its N, D and P do not change). A reply of that
    length whose header and column lengths all match it decodes as that reply did, so the fast
    path checks them in one ``struct`` call and makes each column with one ``ndarray`` call, in
    its final shape and dtype. It runs right after a wait on the network, when every Python and
    numpy call costs several times what it does in a tight loop, so it makes no call it can
    avoid: empty columns are kept, not remade."""

    __slots__ = ("check", "columns", "expected", "length", "num_envs", "obs_len")

    def __init__(self, out: BatchReply) -> None:
        self.num_envs, self.obs_len = out.num_envs, out.obs_len
        parts, expected = ["<II"], [out.num_envs, out.obs_len]
        pos = 8
        #: Per column, in wire order: the kept empty array, or (shape, dtype, byte offset).
        self.columns: list[tuple[Any, ...] | npt.NDArray[Any]] = []
        for name in _COLUMN_NAMES:
            column: npt.NDArray[Any] = getattr(out, name)
            parts.append("Q")  # the column's length, right where the previous column ends
            expected.append(column.size)
            self.columns.append(column if column.size == 0 else (column.shape, column.dtype, pos + 8))
            pos += 8 + column.nbytes
            parts.append(f"{column.nbytes}x")
        self.check = struct.Struct("".join(parts[:-1]))
        self.expected = tuple(expected)
        self.length = pos

    def decode(self, buf: bytes) -> BatchReply | None:
        """The reply, or None when ``buf`` is not of this layout."""
        if len(buf) != self.length or self.check.unpack_from(buf) != self.expected:
            return None
        nd = np.ndarray
        cut: list[Any] = [c if type(c) is not tuple else nd(c[0], c[1], buf, c[2]) for c in self.columns]
        return BatchReply(self.num_envs, self.obs_len, *cut)


#: The batch reply columns, in wire order.
_COLUMN_NAMES: Final = tuple(f.name for f in dataclasses.fields(BatchReply))[2:]
#: The columns with one entry per env.
_PER_ENV: Final = ("reward", "terminated", "truncated", "t", "e_p", "ref_speed", "crash", "reset_mask")


def _shaped(out: BatchReply) -> BatchReply:
    """``out`` with its columns checked against its N and D, and in the shapes and dtypes the
    envs hand out: one row per env (obs, final_obs, privileged and command are N x k) and the
    episode flags as bool."""
    n, d = out.num_envs, out.obs_len
    if (
        n == 0
        or any(getattr(out, name).size != n for name in _PER_ENV)
        or out.obs.size != n * d
        or out.command.size != 4 * n
        or out.privileged.size % n
        or out.final_obs.size not in (0, n * d)
        or out.final_mask.size not in (0, n)
    ):
        raise WireError(f"batch reply arrays do not match {n} envs x {d} observations")
    out.obs = out.obs.reshape(n, d)
    out.final_obs = out.final_obs.reshape(n if out.final_obs.size else 0, d)
    out.privileged = out.privileged.reshape(n, -1)
    out.command = out.command.reshape(n, 4)
    out.terminated = out.terminated.view(np.bool_)
    out.truncated = out.truncated.view(np.bool_)
    out.final_mask = out.final_mask.view(np.bool_)
    return out


def decode_batch_reply(buf: bytes) -> BatchReply:
    """A batch reply decoded field by field (``BatchDecoder`` learns its layout)."""
    return _shaped(_batch(buf))


class BatchDecoder:
    """Decodes the batch replies of one handle: the first the long way, then every reply of
    the same layout through it (``_BatchLayout``); another layout is decoded the long way and
    learnt in its place."""

    __slots__ = ("_layout",)

    def __init__(self) -> None:
        self._layout: _BatchLayout | None = None

    def decode(self, buf: bytes) -> BatchReply:
        layout = self._layout
        if layout is not None:
            fast = layout.decode(buf)
            if fast is not None:
                return fast
        out = decode_batch_reply(buf)
        self._layout = _BatchLayout(out)
        return out


def decode_render_reply(buf: bytes) -> RenderReply:
    out: RenderReply = _render(buf)
    if out.rgb.size != out.width * out.height * 3:
        raise WireError(f"render reply of {out.rgb.size} bytes is not {out.width} x {out.height} x 3")
    return dataclasses.replace(out, rgb=out.rgb.reshape(out.height, out.width, 3))


def decode_close_reply(buf: bytes) -> CloseReply:
    out: CloseReply = _close(buf)
    return out


def decode_error_reply(buf: bytes) -> ErrorReply:
    out: ErrorReply = _error(buf)
    return out


def decode_request_version(buf: bytes) -> int:
    """The leading protocol version of a request (for tests and diagnostics)."""
    return int(_U32.unpack_from(buf, _Reader(buf).take(4))[0])


# ---- requests ---------------------------------------------------------------------------

_hello_request = _encoder("Hello")
_make_request = _encoder("MakeRequest")
_reset_request = _encoder("ResetRequest")
_step_request = _encoder("StepRequest")
_close_request = _encoder("CloseRequest")
_render_request = _encoder("RenderRequest")


def encode_hello() -> bytes:
    return _hello_request()


def encode_make(
    *,
    client_id: str,
    scenario: str,
    inline: bool,
    overrides_json: str,
    num_envs: int,
    seed: int,
    autoreset: int,
    viewer: str = "",
    view_envs: list[int] | None = None,
    view_run: str = "",
    recording_id: str = "",
) -> bytes:
    return _make_request(
        client_id=client_id,
        scenario=scenario,
        inline=1 if inline else 0,
        overrides_json=overrides_json,
        num_envs=num_envs,
        seed=seed,
        autoreset=autoreset,
        viewer=viewer,
        view_envs=view_envs or [],
        view_run=view_run,
        recording_id=recording_id,
    )


def encode_reset(handle: int, seeds: list[int] | None, mask: npt.ArrayLike | None) -> bytes:
    m = np.asarray(mask if mask is not None else [], dtype=bool).astype("u1", copy=False)
    return _reset_request(handle=handle, seeds=seeds if seeds is not None else [], mask=m)


def encode_step(handle: int, actions: F32) -> bytes:
    """``actions`` should already be a C-contiguous little-endian float32 array (then it is
    copied once, into the payload)."""
    return _step_request(handle=handle, actions=actions)


def step_head(handle: int, num_envs: int) -> bytes:
    """The bytes of every step request of ``handle`` before its actions: with the N x 4
    actions' little-endian float32 bytes after them, the same request as ``encode_step``."""
    return _step_request(handle=handle, actions=np.zeros(0, np.float32))[:-8] + _U64.pack(4 * num_envs)


def encode_close(handle: int) -> bytes:
    return _close_request(handle=handle)


def encode_render(handle: int, env: int, width: int, height: int, camera: int) -> bytes:
    return _render_request(handle=handle, env=env, width=width, height=height, camera=camera)
