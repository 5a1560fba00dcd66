"""Connections in a forked child. Zenoh's runtime does not survive ``fork()``: a child of a
process that had opened a session blocks forever in ``zenoh.open``. Such a child (gymnasium's
``AsyncVectorEnv`` with its default context, tianshou's ``SubprocVectorEnv``) gets its
connection through a relay instead: a fresh interpreter (running ``quadzen._relay.main``) that
holds a real ``Connection`` and forwards each request over a pipe. It exits when the pipe
closes, so it never outlives the child, and its session's end frees the child's envs.

Frames on the pipe are a little-endian ``u32`` length, then the bytes: the options as JSON
first, then requests (one byte: the operation's index, then the payload) and replies (one
byte: 0 and the reply, or 1 and the error as JSON)."""

from __future__ import annotations

import contextlib
import json
import os
import struct
import subprocess
import sys
import threading
from typing import IO, Any

from quadzen import errors

_LEN = struct.Struct("<I")
#: The pid of the process that first opened a Zenoh session; a child of it must relay.
_zenoh_pid: int | None = None


def mark_zenoh_used() -> None:
    """Called before opening a session: from then on, this process's forks relay."""
    global _zenoh_pid
    if _zenoh_pid is None:
        _zenoh_pid = os.getpid()


def forked_after_zenoh() -> bool:
    """Whether this process was forked from one that had started Zenoh's runtime."""
    return _zenoh_pid is not None and _zenoh_pid != os.getpid()


def write_frame(f: IO[bytes], data: bytes) -> None:
    f.write(_LEN.pack(len(data)) + data)
    f.flush()


def read_frame(f: IO[bytes]) -> bytes | None:
    """The next frame, or ``None`` at a clean end of the stream."""
    head = f.read(_LEN.size)
    if not head:
        return None
    if len(head) != _LEN.size:
        raise EOFError("relay pipe closed mid-frame")
    (n,) = _LEN.unpack(head)
    data = f.read(n)
    if len(data) != n:
        raise EOFError("relay pipe closed mid-frame")
    return data


def _error(raw: bytes) -> Exception:
    e = json.loads(raw)
    cls = getattr(errors, str(e.get("type")), None)
    if not (isinstance(cls, type) and issubclass(cls, errors.QuadzenError)):
        cls = errors.QuadzenError
    return cls(str(e.get("message")))


class Relay:
    """The forked child's side: a relay process and the pipe to it."""

    def __init__(self, options: dict[str, Any], operations: tuple[str, ...]) -> None:
        self._ops = {op: i for i, op in enumerate(operations)}
        self._lock = threading.Lock()
        # The relay imports this very package, wherever it was imported from here.
        package_root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
        path = os.pathsep.join(p for p in (package_root, os.environ.get("PYTHONPATH")) if p)
        self._process = subprocess.Popen(
            # Not `-m quadzen._relay`: the package imports this module first, and runpy warns.
            [sys.executable, "-c", "from quadzen._relay import main; main()"],
            env={**os.environ, "PYTHONPATH": path},
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            # Its warnings and errors go where the child's own would.
            stderr=None,
        )
        assert self._process.stdin is not None and self._process.stdout is not None
        self._in, self._out = self._process.stdin, self._process.stdout
        reply = self._exchange(json.dumps(options).encode())
        if reply[:1] != b"\x00":
            self.close()
            raise _error(reply[1:])
        #: What the relay's connection learnt: client_id, hello (hex), recordings_dir, ...
        self.info: dict[str, Any] = json.loads(reply[1:])

    def _exchange(self, data: bytes) -> bytes:
        with self._lock:
            try:
                write_frame(self._in, data)
                reply = read_frame(self._out)
            except (OSError, EOFError, ValueError):
                reply = None
        if reply is None:
            code = self._process.poll()
            raise errors.ServerUnavailable(
                f"the relay process that holds this forked process's Zenoh session exited ({code}); "
                "its output above says why"
            )
        return reply

    def request(self, op: str, payload: bytes) -> bytes:
        reply = self._exchange(bytes([self._ops[op]]) + payload)
        if reply[:1] == b"\x00":
            return reply[1:]
        raise _error(reply[1:])

    def close(self) -> None:
        """Closes the pipe; the relay closes its session and exits."""
        with self._lock:
            for f in (self._in, self._out):
                with contextlib.suppress(OSError):
                    f.close()
        try:
            self._process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self._process.kill()


def _serve(inp: IO[bytes], out: IO[bytes]) -> None:
    from quadzen._transport import OPERATIONS, Connection

    raw = read_frame(inp)
    if raw is None:
        return
    try:
        conn = Connection(**json.loads(raw))
    except errors.QuadzenError as e:
        write_frame(out, b"\x01" + json.dumps({"type": type(e).__name__, "message": str(e)}).encode())
        return
    info = {
        "client_id": conn.client_id,
        "server_id": conn.server_id,
        "hello": conn.hello_bytes.hex(),
        "server_zid": conn.server_zid,
        "recordings_dir": None if conn.recordings_dir is None else str(conn.recordings_dir),
        "server_log": None if conn.server_log is None else str(conn.server_log),
        "started_server": conn.embedded,
    }
    write_frame(out, b"\x00" + json.dumps(info).encode())
    try:
        while (frame := read_frame(inp)) is not None:
            try:
                reply = b"\x00" + conn.request(OPERATIONS[frame[0]], frame[1:])
            except errors.QuadzenError as e:
                reply = b"\x01" + json.dumps({"type": type(e).__name__, "message": str(e)}).encode()
            write_frame(out, reply)
    except (EOFError, OSError, BrokenPipeError):
        pass
    finally:
        conn.close()


def main() -> None:
    """The relay process: serves the pipe on stdin and stdout."""
    frames_out = sys.stdout.buffer
    # The pipe carries frames only: anything printed goes to stderr.
    sys.stdout = sys.stderr
    _serve(sys.stdin.buffer, frames_out)
