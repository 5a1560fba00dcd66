"""The only module that knows Zenoh: sessions, queries with timeouts, the client's liveliness
token, and the embedded server that is started when none answers."""

from __future__ import annotations

import atexit
import contextlib
import json
import os
import re
import shutil
import socket
import subprocess
import threading
import time
import uuid
import warnings
import weakref
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import zenoh

from quadzen import _checks, _wire
from quadzen.errors import (
    AccessDenied,
    AuthenticationFailed,
    ForeignReply,
    InvalidArgument,
    QuadzenError,
    ServerUnavailable,
    from_code,
)

#: Where envs look for a server; ``$QUADZEN_ENDPOINT`` changes it.
DEFAULT_ENDPOINT = os.environ.get("QUADZEN_ENDPOINT", "tcp/127.0.0.1:7447")
DEFAULT_SERVER_ID = "local"
_SERVER_ID = re.compile(r"[A-Za-z0-9_.-]{1,64}")
_ZENOH_TIMEOUT = b"Timeout"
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


def cache_dir() -> Path:
    """``$QUADZEN_CACHE``, or ``~/.cache/quadzen``: the embedded server's logs and recordings."""
    env = os.environ.get("QUADZEN_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "quadzen"


ZenohConfig = str | os.PathLike[str] | Mapping[str, Any]


def _leaves(tree: Mapping[str, Any], prefix: str = "") -> Iterator[tuple[str, Any]]:
    """``{"a": {"b": 1}}`` -> ``("a/b", 1)``: each leaf is set on its own, so a partial section
    keeps Zenoh's defaults for the keys it leaves out."""
    for key, value in tree.items():
        path = f"{prefix}{key}"
        if isinstance(value, Mapping) and value:
            yield from _leaves(value, path + "/")
        else:
            yield path, value


def _client_config(endpoint: str, zenoh_config: ZenohConfig | None = None) -> zenoh.Config:
    """Client mode to ``endpoint`` with multicast scouting off, and ``zenoh_config`` (a json5
    file, or a dict of nested Zenoh keys) for TLS, user/password and the like. From a file,
    everything but the mode, the endpoint and scouting comes from the file; a dict may set
    those too."""
    if zenoh_config is None or isinstance(zenoh_config, Mapping):
        conf = zenoh.Config()
    else:
        path = Path(zenoh_config)
        if not path.is_file():
            raise InvalidArgument(f"zenoh_config {str(path)!r}: no such file")
        try:
            conf = zenoh.Config.from_file(str(path))
        except Exception as e:
            raise InvalidArgument(f"zenoh_config {str(path)!r}: {e}") from None
    conf.insert_json5("mode", json.dumps("client"))
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    if isinstance(zenoh_config, Mapping):
        for key, value in _leaves(zenoh_config):
            try:
                conf.insert_json5(key, json.dumps(value))
            except Exception as e:
                raise InvalidArgument(f"zenoh_config[{key!r}] = {value!r}: {e}") from None
    return conf


def _endpoint_accepts(endpoint: str) -> bool:
    """Whether a TCP connection to the endpoint's host and port opens (for telling a refused
    session from an absent server)."""
    addr = endpoint.split("/", 1)[-1].split("#", 1)[0]
    host, _, port = addr.rpartition(":")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=1.0):
            return True
    except (OSError, ValueError):
        return False


class Connection:
    """A Zenoh session to one quadzen server, shared by every env made through it.

    The first server to answer ``hello`` is pinned by its Zenoh id: a reply from any other
    participant is dropped, and if only such replies come, the request raises
    ``ForeignReply`` (a restarted server, or someone answering in its place; see
    ``docs/security.md`` for the access-control rule that keeps others from answering at all).

    Args:
        endpoint: where the server listens, e.g. ``tcp/10.0.0.5:7447`` or ``tls/host:7447``.
        server_id: the server's ``--id``.
        timeout: seconds to wait for any reply before raising ``ServerUnavailable``.
        spawn: start a local server when none answers (only for loopback endpoints).
        zenoh_config: a Zenoh json5 file or a dict of nested keys (``quadzen.security`` builds
            the TLS and user/password parts).
        recordings_dir: where this server writes ``save=`` recordings, when it runs on this
            machine: then ``rerun="save:PATH"`` moves each file to PATH when its env closes.
            Set for an embedded server.
    """

    def __init__(
        self,
        endpoint: str = DEFAULT_ENDPOINT,
        *,
        server_id: str = DEFAULT_SERVER_ID,
        timeout: float = 10.0,
        spawn: bool = True,
        zenoh_config: ZenohConfig | None = None,
        recordings_dir: str | os.PathLike[str] | None = None,
    ) -> None:
        if not isinstance(server_id, str) or not _SERVER_ID.fullmatch(server_id) or server_id == "servers":
            # Key-expression syntax (`*`, `/`) in an id would address other servers' keys.
            raise InvalidArgument(
                f"server_id {server_id!r}: expected 1 to 64 of A-Z, a-z, 0-9, `_`, `.`, `-` "
                "(and not 'servers')"
            )
        self.endpoint = endpoint
        self.server_id = server_id
        self.timeout = _checks.timeout(timeout)
        self.client_id = uuid.uuid4().hex
        self.recordings_dir = None if recordings_dir is None else Path(recordings_dir)
        self.server_log: Path | None = None
        self._zenoh_config = zenoh_config
        self._process: subprocess.Popen[bytes] | None = None
        self._lock = threading.Lock()
        self._closed = False
        self._pinned: str | None = None
        self._warned_foreign = False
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
        weakref.finalize(self, Connection._finalize, self._session, self._process)
        self.hello = self._first_hello()

    # -- session and embedded server ------------------------------------------------------

    def _open(self, spawn: bool) -> Any:
        try:
            return zenoh.open(_client_config(self.endpoint, self._zenoh_config))
        except InvalidArgument:
            raise
        except Exception as first:
            if _endpoint_accepts(self.endpoint):
                raise AuthenticationFailed(
                    f"the endpoint {self.endpoint} accepts connections but refused this client's Zenoh "
                    f"session: check the user/password (transport/auth/usrpwd) and the TLS certificates "
                    f"in zenoh_config, and that a quadzen server listens there ({first})"
                ) from None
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
        cache = cache_dir()
        logs = cache / "logs"
        logs.mkdir(parents=True, exist_ok=True)
        self.recordings_dir = cache / "recordings"
        self.server_log = logs / f"serve-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.log"
        # A file, never a pipe: nobody reads the server's output after start-up, and a full
        # pipe would block its logging, then every request.
        with self.server_log.open("ab") as log:
            self._process = subprocess.Popen(
                [
                    binary,
                    "serve",
                    "--listen",
                    self.endpoint,
                    "--id",
                    self.server_id,
                    "--recordings-dir",
                    str(self.recordings_dir),
                ],
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=log,
            )
        deadline = time.monotonic() + max(self.timeout, 5.0)
        while True:
            try:
                return zenoh.open(_client_config(self.endpoint, self._zenoh_config))
            except Exception as e:
                code = self._process.poll()
                if code is not None:
                    raise ServerUnavailable(
                        f"the embedded server {binary} exited with {code}: {self._log_tail()}"
                        f" (log: {self.server_log})"
                    ) from None
                if time.monotonic() > deadline:
                    self._process.terminate()
                    raise ServerUnavailable(
                        f"started {binary} but it did not listen on {self.endpoint}: {e} "
                        f"(log: {self.server_log})"
                    ) from None
                time.sleep(0.05)

    def _log_tail(self, lines: int = 5) -> str:
        if self.server_log is None:
            return ""
        with contextlib.suppress(OSError):
            return " | ".join(self.server_log.read_text(errors="replace").strip().splitlines()[-lines:])
        return ""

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

    @property
    def server_zid(self) -> str | None:
        """The Zenoh id of the server pinned at ``hello``."""
        return self._pinned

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

    def _first_hello(self) -> _wire.HelloReply:
        try:
            return self.server_hello()
        except ServerUnavailable as e:
            seen = self._servers_seen()
            self.close()
            if self.server_id in seen:
                raise AccessDenied(
                    f"the quadzen server `{self.server_id}` at {self.endpoint} is up (its liveliness "
                    f"token is visible) but did not answer hello within {self.timeout:g} s: an "
                    "access-control rule on the server or a router likely denies this client's queries on "
                    f"quadzen/v1/{self.server_id}/*; check its access_control for your user"
                ) from None
            others = f"; servers seen there: {', '.join(sorted(seen))}" if seen else ""
            raise ServerUnavailable(f"{e}{others}") from None
        except BaseException:
            self.close()
            raise

    def _servers_seen(self) -> set[str]:
        """Ids of the servers whose liveliness tokens this session sees."""
        seen: set[str] = set()
        with contextlib.suppress(Exception):
            for reply in self._session.liveliness().get("quadzen/v1/servers/*", timeout=1.0):
                if reply.ok is not None:
                    seen.add(str(reply.ok.key_expr).rsplit("/", 1)[-1])
        return seen

    def server_hello(self) -> _wire.HelloReply:
        """The server's versions, capabilities, scenarios and live env counts."""
        return _wire.decode_hello_reply(self.request("hello", _wire.encode_hello()))

    def request(self, op: str, payload: bytes) -> bytes:
        """One query; returns the reply bytes of the pinned server, or raises its typed error."""
        if self._closed:
            raise QuadzenError("this connection is closed")
        if len(payload) > _wire.MAX_REQUEST_BYTES:
            raise InvalidArgument(
                f"{op} request of {len(payload)} bytes exceeds the protocol's limit of "
                f"{_wire.MAX_REQUEST_BYTES} bytes (an inline scenario or overrides too large?)"
            )
        foreign: set[str] = set()
        result: bytes | None = None
        error: Exception | None = None
        for reply in self._queriers[op].get(payload=payload):
            err = reply.err
            if err is not None and bytes(err.payload.to_bytes()) == _ZENOH_TIMEOUT:
                # Zenoh's own reply when the query timed out (its replier id is not the
                # server's answer); no ErrorReply encodes to these 7 bytes.
                continue
            rid = reply.replier_id
            zid = None if rid is None else str(rid.zid)
            if zid is None:
                continue
            if self._pinned is None and op == "hello":
                self._pinned = zid
            if zid != self._pinned:
                foreign.add(zid)
                continue
            if result is not None or error is not None:
                continue
            ok = reply.ok
            if ok is not None:
                result = bytes(ok.payload.to_bytes())
                continue
            raw = err.payload.to_bytes() if err is not None else b""
            try:
                decoded = _wire.decode_error_reply(raw)
                error = from_code(decoded.code, decoded.message)
            except _wire.WireError:
                error = QuadzenError(f"{op}: undecodable error reply from the server: {raw[:200]!r}")
        if foreign and (result is not None or error is not None) and not self._warned_foreign:
            self._warned_foreign = True
            warnings.warn(
                f"{op}: dropped replies from Zenoh participant(s) {sorted(foreign)} answering for the "
                f"quadzen server `{self.server_id}` (pinned {self._pinned}); see docs/security.md",
                stacklevel=3,
            )
        if result is not None:
            return result
        if error is not None:
            raise error
        if foreign:
            raise ForeignReply(
                f"{op}: only Zenoh participant(s) {sorted(foreign)} replied, not the server "
                f"`{self.server_id}` "
                f"({self._pinned}) met at hello: it restarted (open a new connection), or someone else "
                "answers on its keys (docs/security.md)"
            )
        raise ServerUnavailable(
            f"{op}: no reply from the quadzen server `{self.server_id}` at {self.endpoint} within "
            f"{self.timeout:g} s (is it running, and reachable?)"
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
