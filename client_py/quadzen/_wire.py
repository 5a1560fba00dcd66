"""The wire format: the only module that knows the bincode layouts of ``docs/protocol.md``.

bincode 2 with fixed-width little-endian integers: integers are ``<u1/<u4/<u8``, ``f32``/``f64``
little-endian, a string or a sequence is a ``u64`` length then its elements. Arrays in replies
are returned as read-only ``numpy.frombuffer`` views into the reply bytes, never copied.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

PROTOCOL_VERSION = 4
#: The largest request a server decodes (``MAX_REQUEST_BYTES`` in ``server/protocol``).
MAX_REQUEST_BYTES = 1 << 20

F32 = npt.NDArray[np.float32]
U8 = npt.NDArray[np.uint8]


class WireError(ValueError):
    """A payload that does not decode as the expected message."""


_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_F32 = np.dtype("<f4")
_U8 = np.dtype("u1")


def _str(s: str) -> bytes:
    b = s.encode()
    return _U64.pack(len(b)) + b


class _Reader:
    __slots__ = ("buf", "pos")

    def __init__(self, buf: bytes) -> None:
        self.buf = buf
        self.pos = 0

    def _take(self, n: int) -> int:
        start = self.pos
        if start + n > len(self.buf):
            raise WireError(f"payload ends at byte {len(self.buf)}, needed {start + n}")
        self.pos = start + n
        return start

    def u8(self) -> int:
        return self.buf[self._take(1)]

    def u16(self) -> int:
        return int(struct.unpack_from("<H", self.buf, self._take(2))[0])

    def u32(self) -> int:
        return int(_U32.unpack_from(self.buf, self._take(4))[0])

    def u64(self) -> int:
        return int(_U64.unpack_from(self.buf, self._take(8))[0])

    def u128(self) -> int:
        return int.from_bytes(self.buf[self._take(16) : self.pos], "little")

    def f64(self) -> float:
        return float(struct.unpack_from("<d", self.buf, self._take(8))[0])

    def string(self) -> str:
        n = self.u64()
        start = self._take(n)
        return self.buf[start : start + n].decode()

    def strings(self) -> list[str]:
        return [self.string() for _ in range(self.u64())]

    def array(self, dtype: np.dtype[Any], itemsize: int) -> npt.NDArray[Any]:
        n = self.u64()
        start = self._take(n * itemsize)
        return np.frombuffer(self.buf, dtype=dtype, count=n, offset=start)

    def f32s(self) -> F32:
        return self.array(_F32, 4)

    def u8s(self) -> U8:
        return self.array(_U8, 1)

    def u32s(self) -> list[int]:
        return [int(x) for x in self.array(np.dtype("<u4"), 4)]

    def u64s(self) -> list[int]:
        return [int(x) for x in self.array(np.dtype("<u8"), 8)]

    def done(self, what: str) -> None:
        if self.pos != len(self.buf):
            raise WireError(f"malformed {what}: {len(self.buf) - self.pos} trailing bytes")


# ---- requests ---------------------------------------------------------------------------


def encode_hello() -> bytes:
    return struct.pack("<I", PROTOCOL_VERSION)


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
    envs = np.asarray(view_envs or [], dtype="<u4")
    return b"".join(
        [
            struct.pack("<I", PROTOCOL_VERSION),
            _str(client_id),
            _str(scenario),
            struct.pack("<B", 1 if inline else 0),
            _str(overrides_json),
            struct.pack("<IQB", num_envs, seed, autoreset),
            _str(viewer),
            struct.pack("<Q", envs.size),
            envs.tobytes(),
            _str(view_run),
            _str(recording_id),
        ]
    )


def _head(handle: int) -> bytes:
    """The version and the 128-bit handle every request on a handle starts with."""
    return _U32.pack(PROTOCOL_VERSION) + handle.to_bytes(16, "little")


def encode_reset(handle: int, seeds: list[int] | None, mask: npt.ArrayLike | None) -> bytes:
    s = np.asarray(seeds if seeds is not None else [], dtype="<u8")
    m = np.asarray(mask if mask is not None else [], dtype=bool).astype("u1", copy=False)
    return b"".join(
        [
            _head(handle),
            _U64.pack(s.size),
            s.tobytes(),
            struct.pack("<Q", m.size),
            m.tobytes(),
        ]
    )


def encode_step(handle: int, actions: F32) -> bytes:
    """``actions`` must already be a C-contiguous little-endian float32 array."""
    return _head(handle) + _U64.pack(actions.size) + actions.tobytes()


def encode_close(handle: int) -> bytes:
    return _head(handle)


def encode_render(handle: int, env: int, width: int, height: int, camera: int) -> bytes:
    return _head(handle) + struct.pack("<IIIB", env, width, height, camera)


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
    scenario_name: str
    action_mode: str
    autoreset: int
    viewer_status: str


@dataclass(slots=True)
class BatchReply:
    """One row per env; every array is a read-only view into the reply bytes. ``command`` is
    N x 4 (c_cmd, w_des x, y, z applied in the step). ``final_obs`` and ``final_mask`` are
    empty unless the handle autoresets on the same step."""

    num_envs: int
    obs_len: int
    obs: F32
    reward: F32
    terminated: U8
    truncated: U8
    t: F32
    e_p: F32
    crash: U8
    privileged: F32
    command: F32
    final_obs: F32
    final_mask: U8
    reset_mask: U8


@dataclass(frozen=True)
class RenderReply:
    """``rgb`` is a read-only height x width x 3 uint8 view into the reply bytes."""

    width: int
    height: int
    rgb: U8


@dataclass(frozen=True)
class CloseReply:
    closed: bool


@dataclass(frozen=True)
class ErrorReply:
    code: int
    message: str


def decode_hello_reply(buf: bytes) -> HelloReply:
    r = _Reader(buf)
    out = HelloReply(r.u32(), r.string(), r.string(), r.strings(), r.strings(), r.u64(), r.u64())
    r.done("hello reply")
    return out


def _space(r: _Reader) -> SpaceSpec:
    return SpaceSpec(r.u32s(), r.string(), r.f32s(), r.f32s(), r.strings())


def decode_make_reply(buf: bytes) -> MakeReply:
    r = _Reader(buf)
    out = MakeReply(
        handle=r.u128(),
        num_envs=r.u32(),
        observation=_space(r),
        action=_space(r),
        privileged_names=r.strings(),
        control_dt=r.f64(),
        max_episode_steps=r.u64(),
        scenario_name=r.string(),
        action_mode=r.string(),
        autoreset=r.u8(),
        viewer_status=r.string(),
    )
    r.done("make reply")
    return out


def decode_batch_reply(buf: bytes) -> BatchReply:
    r = _Reader(buf)
    out = BatchReply(
        num_envs=r.u32(),
        obs_len=r.u32(),
        obs=r.f32s(),
        reward=r.f32s(),
        terminated=r.u8s(),
        truncated=r.u8s(),
        t=r.f32s(),
        e_p=r.f32s(),
        crash=r.u8s(),
        privileged=r.f32s(),
        command=r.f32s(),
        final_obs=r.f32s(),
        final_mask=r.u8s(),
        reset_mask=r.u8s(),
    )
    r.done("batch reply")
    n, d = out.num_envs, out.obs_len
    if (
        out.obs.size != n * d
        or out.reward.size != n
        or out.command.size != 4 * n
        or out.final_obs.size not in (0, n * d)
    ):
        raise WireError(f"batch reply arrays do not match {n} envs x {d} observations")
    return out


def decode_render_reply(buf: bytes) -> RenderReply:
    r = _Reader(buf)
    width, height, rgb = r.u32(), r.u32(), r.u8s()
    r.done("render reply")
    if rgb.size != width * height * 3:
        raise WireError(f"render reply of {rgb.size} bytes is not {width} x {height} x 3")
    return RenderReply(width, height, rgb.reshape(height, width, 3))


def decode_close_reply(buf: bytes) -> CloseReply:
    r = _Reader(buf)
    out = CloseReply(bool(r.u8()))
    r.done("close reply")
    return out


def decode_error_reply(buf: bytes) -> ErrorReply:
    r = _Reader(buf)
    out = ErrorReply(r.u16(), r.string())
    r.done("error reply")
    return out


def decode_request_version(buf: bytes) -> int:
    """The leading protocol version of a request (for tests and diagnostics)."""
    return _Reader(buf).u32()
