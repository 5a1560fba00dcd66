"""The only module that knows Zenoh: sessions, queries with timeouts, the client's liveliness
token, and the embedded server that is started when none answers."""

from __future__ import annotations

import atexit
import contextlib
import json
import os
import shutil
import subprocess
import threading
import time
import uuid
import weakref
from pathlib import Path
from typing import Any

import zenoh

from quadzen import _wire
from quadzen.errors import QuadzenError, ServerUnavailable, from_code

#: Where envs look for a server; ``$QUADZEN_ENDPOINT`` changes it.
DEFAULT_ENDPOINT = os.environ.get("QUADZEN_ENDPOINT", "tcp/127.0.0.1:7447")
DEFAULT_SERVER_ID = "local"
OPERATIONS = ("hello", "make", "reset", "step", "close")


def find_server_binary() -> str | None:
    """``$QUADZEN_SERVER``, then ``quadzen`` on PATH, then this repository's build."""
    env = os.environ.get("QUADZEN_SERVER")
    if env:
        return env
    on_path = shutil.which("quadzen")
    if on_path:
        return on_path
    repo = Path(__file__).resolve().parents[2]
    targets = [
        os.environ.get("CARGO_TARGET_DIR"),
        str(Path.home() / ".cache/quadzen/target"),
        str(repo / "target"),
    ]
    for t in targets:
        if t:
            candidate = Path(t) / "release" / "quadzen"
            if candidate.is_file() and os.access(candidate, os.X_OK):
                return str(candidate)
    return None


def _client_config(endpoint: str) -> zenoh.Config:
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("client"))
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return conf


class Connection:
    """A Zenoh session to one quadzen server, shared by every env made through it.

    Args:
        endpoint: where the server listens, e.g. ``tcp/10.0.0.5:7447``.
        server_id: the server's ``--id``.
        timeout: seconds to wait for any reply before raising ``ServerUnavailable``.
        spawn: start a local server when none answers (only for loopback endpoints).
    """

    def __init__(
        self,
        endpoint: str = DEFAULT_ENDPOINT,
        *,
        server_id: str = DEFAULT_SERVER_ID,
        timeout: float = 10.0,
        spawn: bool = True,
    ) -> None:
        self.endpoint = endpoint
        self.server_id = server_id
        self.timeout = float(timeout)
        self.client_id = uuid.uuid4().hex
        self._process: subprocess.Popen[bytes] | None = None
        self._lock = threading.Lock()
        self._closed = False
        self._session = self._open(spawn)
        self._token = self._session.liveliness().declare_token(
            f"quadzen/v1/{server_id}/clients/{self.client_id}"
        )
        self._queriers = {
            op: self._session.declare_querier(
                f"quadzen/v1/{server_id}/{op}",
                timeout=self.timeout,
                consolidation=zenoh.ConsolidationMode.NONE,
                express=True,
            )
            for op in OPERATIONS
        }
        self.hello = self.server_hello()
        weakref.finalize(self, Connection._finalize, self._session, self._process)

    # -- session and embedded server ------------------------------------------------------

    def _open(self, spawn: bool) -> Any:
        try:
            return zenoh.open(_client_config(self.endpoint))
        except Exception as first:
            if not (spawn and _is_loopback(self.endpoint)):
                raise ServerUnavailable(
                    f"no quadzen server reachable at {self.endpoint} ({first}); start one with "
                    f"`quadzen serve --listen {self.endpoint}`"
                ) from None
        binary = find_server_binary()
        if binary is None:
            raise ServerUnavailable(
                f"no server at {self.endpoint}, and no `quadzen` binary to start one: set $QUADZEN_SERVER, "
                "put `quadzen` on PATH, or build it with `make build`"
            )
        self._process = subprocess.Popen(
            [binary, "serve", "--listen", self.endpoint, "--id", self.server_id],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        deadline = time.monotonic() + max(self.timeout, 5.0)
        while True:
            try:
                return zenoh.open(_client_config(self.endpoint))
            except Exception as e:
                code = self._process.poll()
                if code is not None:
                    err = self._process.stderr.read().decode(errors="replace") if self._process.stderr else ""
                    raise ServerUnavailable(
                        f"the embedded server {binary} exited with {code}: {err.strip()}"
                    ) from None
                if time.monotonic() > deadline:
                    self._process.terminate()
                    raise ServerUnavailable(
                        f"started {binary} but it did not listen on {self.endpoint}: {e}"
                    ) from None
                time.sleep(0.05)

    def __copy__(self) -> Connection:
        return self

    def __deepcopy__(self, memo: dict[int, Any]) -> Connection:
        # A connection is a shared resource, like a file handle: gymnasium.make deep-copies
        # its kwargs when re-making an env from its spec, and the copy must reach the same
        # server.
        return self

    @property
    def embedded(self) -> bool:
        """Whether this connection started its own server."""
        return self._process is not None

    @staticmethod
    def _finalize(session: Any, process: subprocess.Popen[bytes] | None) -> None:
        with contextlib.suppress(Exception):
            session.close()
        if process is not None and process.poll() is None:
            process.terminate()
            try:
                process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                process.kill()

    def close(self) -> None:
        """Closes the session (freeing this client's envs) and stops an embedded server."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
        Connection._finalize(self._session, self._process)

    # -- requests -------------------------------------------------------------------------

    def server_hello(self) -> _wire.HelloReply:
        """The server's versions, capabilities, scenarios and live env counts."""
        return _wire.decode_hello_reply(self.request("hello", _wire.encode_hello()))

    def request(self, op: str, payload: bytes) -> bytes:
        """One query; returns the reply bytes or raises the server's typed error."""
        if self._closed:
            raise QuadzenError("this connection is closed")
        replies = self._queriers[op].get(payload=payload)
        for reply in replies:
            ok = reply.ok
            if ok is not None:
                return bytes(ok.payload.to_bytes())
            err = reply.err
            raw = err.payload.to_bytes() if err is not None else b""
            try:
                decoded = _wire.decode_error_reply(raw)
            except _wire.WireError:
                raise QuadzenError(f"{op}: error from the network: {raw.decode(errors='replace')}") from None
            raise from_code(decoded.code, decoded.message)
        raise ServerUnavailable(
            f"{op}: no reply from the quadzen server `{self.server_id}` at {self.endpoint} within "
            f"{self.timeout:g} s (is it running?)"
        )


def _is_loopback(endpoint: str) -> bool:
    host = endpoint.split("/", 1)[-1].rsplit(":", 1)[0].strip("[]")
    return host in ("127.0.0.1", "localhost", "::1") or host.startswith("127.")


_shared: dict[tuple[str, str], tuple[Connection, int]] = {}
_shared_lock = threading.Lock()


def acquire_shared(endpoint: str, server_id: str, timeout: float, spawn: bool) -> Connection:
    """One connection per (endpoint, server id) in this process, shared by the envs made
    without an explicit connection. Pair with ``release_shared``: the last release closes it,
    which stops an embedded server."""
    key = (endpoint, server_id)
    with _shared_lock:
        conn, users = _shared.get(key, (None, 0))
        if conn is None or conn._closed:
            conn, users = Connection(endpoint, server_id=server_id, timeout=timeout, spawn=spawn), 0
        _shared[key] = (conn, users + 1)
        return conn


def release_shared(conn: Connection) -> None:
    key = (conn.endpoint, conn.server_id)
    with _shared_lock:
        held, users = _shared.get(key, (None, 0))
        if held is not conn:
            return
        if users <= 1:
            del _shared[key]
            conn.close()
        else:
            _shared[key] = (conn, users - 1)


@atexit.register
def _close_shared() -> None:
    for conn, _ in list(_shared.values()):
        conn.close()
