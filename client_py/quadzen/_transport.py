"""The only module that knows Zenoh: sessions, queries with timeouts, the client's liveliness
token, and reaching the embedded server (``_embedded``) or, in a forked child, a relay
(``_relay``)."""

from __future__ import annotations

import atexit
import contextlib
import json
import os
import re
import socket
import threading
import time
import uuid
import warnings
import weakref
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import zenoh

from quadzen import _checks, _embedded, _relay, _wire
from quadzen._embedded import cache_dir, find_server_binary
from quadzen.errors import (
    AccessDenied,
    AuthenticationFailed,
    ForeignReply,
    InvalidArgument,
    QuadzenError,
    ServerBuildMismatch,
    ServerUnavailable,
    VersionMismatch,
    from_code,
)

__all__ = ["DEFAULT_ENDPOINT", "OPERATIONS", "Connection", "ZenohConfig", "cache_dir", "find_server_binary"]

#: Where envs look for a server; ``$QUADZEN_ENDPOINT`` changes it.
DEFAULT_ENDPOINT = os.environ.get("QUADZEN_ENDPOINT", "tcp/127.0.0.1:7447")
DEFAULT_SERVER_ID = "local"
_SERVER_ID = re.compile(r"[A-Za-z0-9_.-]{1,64}")
_ZENOH_TIMEOUT = b"Timeout"
OPERATIONS = ("hello", "make", "reset", "step", "close", "render")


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


class PendingReply:
    """A query sent and not yet answered (``Connection.send``)."""

    __slots__ = ("_conn", "_error", "_op", "_replies", "_result", "_sent")

    def __init__(self, conn: Connection | None, op: str, replies: Any, sent: float) -> None:
        self._conn, self._op, self._replies, self._sent = conn, op, replies, sent
        self._result: bytes | None = None
        self._error: BaseException | None = None

    @classmethod
    def done(cls, result: bytes) -> PendingReply:
        p = cls(None, "", None, 0.0)
        p._result = result
        return p

    @classmethod
    def failed(cls, error: BaseException) -> PendingReply:
        p = cls(None, "", None, 0.0)
        p._error = error
        return p

    def wait(self) -> bytes:
        """The reply bytes, or the server's typed error; waits for them at most the timeout."""
        if self._conn is not None:
            conn, self._conn = self._conn, None
            try:
                self._result = conn._collect(self._op, self._replies, self._sent)
            except BaseException as e:
                self._error = e
            self._replies = None
        if self._error is not None:
            raise self._error
        assert self._result is not None
        return self._result


class Connection:
    """A Zenoh session to one quadzen server, shared by every env made through it.

    The first server to answer ``hello`` is pinned by its Zenoh id: a reply from any other
    participant is dropped, and if only such replies come, the request raises
    ``ForeignReply`` (a restarted server, or someone answering in its place; see
    ``docs/security.md`` for the access-control rule that keeps others from answering at all).

    With ``spawn`` and a loopback endpoint where nothing listens, it starts the embedded
    server, which every process of the user then shares and which exits by itself once idle
    (``docs/embedded.md``); a server there of another build than the local binary is refused
    (``ServerBuildMismatch``). In a process forked after Zenoh started, the session lives in a
    relay process (``_relay``), because Zenoh's runtime does not survive ``fork()``.

    A connection cannot be pickled: each process connects itself. ``copy``/``deepcopy`` return
    the connection itself, like a shared file handle.

    Args:
        endpoint: where the server listens, e.g. ``tcp/10.0.0.5:7447`` or ``tls/host:7447``.
        server_id: the server's ``--id``.
        timeout: seconds to wait for any reply before raising ``ServerUnavailable``.
        spawn: start a local server when none answers (only for loopback endpoints).
        zenoh_config: a Zenoh json5 file or a dict of nested keys (``quadzen.security`` builds
            the TLS and user/password parts).
        recordings_dir: where this server writes ``save=`` recordings, when it runs on this
            machine: then ``rerun="save=PATH"`` moves each file to PATH when its env closes.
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
        self.recordings_dir = None if recordings_dir is None else Path(recordings_dir)
        self.server_log: Path | None = None
        self._zenoh_config = zenoh_config
        self._pid = os.getpid()
        self._lock = threading.Lock()
        self._closed = False
        self._pinned: str | None = None
        self._warned_foreign = False
        self._started: _embedded.Started | None = None
        self._relay: _relay.Relay | None = None
        self._finalizer: weakref.finalize[..., Connection]
        if _relay.forked_after_zenoh():
            self._connect_by_relay(spawn)
            return
        self.client_id = uuid.uuid4().hex
        _relay.mark_zenoh_used()
        self._session = self._open(spawn)
        self._token = self._session.liveliness().declare_token(
            _wire.client_token_key(server_id, self.client_id)
        )
        self._queriers = {
            op: self._session.declare_querier(
                _wire.operation_key(server_id, op),
                timeout=self.timeout,
                consolidation=zenoh.ConsolidationMode.NONE,
                express=True,
            )
            for op in OPERATIONS
        }
        self._finalizer = weakref.finalize(self, Connection._finalize, self._session, self._pid)
        self.hello_bytes = self._first_hello()
        self.hello = _wire.decode_hello_reply(self.hello_bytes)
        if spawn and _is_loopback(endpoint):
            self._refuse_other_build()
            # A server another client here started saves where its record says.
            rec = _embedded.record(endpoint)
            if self.recordings_dir is None and rec is not None:
                self.recordings_dir = Path(rec.recordings_dir)

    def _connect_by_relay(self, spawn: bool) -> None:
        options = {
            "endpoint": self.endpoint,
            "server_id": self.server_id,
            "timeout": self.timeout,
            "spawn": spawn,
            "zenoh_config": None if self._zenoh_config is None else _jsonable(self._zenoh_config),
            "recordings_dir": None if self.recordings_dir is None else str(self.recordings_dir),
        }
        relay = _relay.Relay(options, OPERATIONS)
        self._relay = relay
        self._finalizer = weakref.finalize(self, relay.close)
        info = relay.info
        self.client_id = str(info["client_id"])
        self._pinned = info["server_zid"]
        self.hello_bytes = bytes.fromhex(info["hello"])
        self.hello = _wire.decode_hello_reply(self.hello_bytes)
        if info["recordings_dir"] is not None:
            self.recordings_dir = Path(info["recordings_dir"])
        if info["server_log"] is not None:
            self.server_log = Path(info["server_log"])

    # -- session and embedded server ------------------------------------------------------

    def _zenoh_open(self) -> Any:
        return zenoh.open(_client_config(self.endpoint, self._zenoh_config))

    def _open(self, spawn: bool) -> Any:
        embedding = spawn and _is_loopback(self.endpoint)
        failure: Exception | None = None
        try:
            session = self._zenoh_open()
        except InvalidArgument:
            raise
        except Exception as e:
            session, failure = None, e
            if embedding and _endpoint_accepts(self.endpoint):
                # Another process's server may be starting: its port accepts before its Zenoh
                # session does. Only a refusal that lasts is an authentication failure.
                session, failure = self._open_soon(e, within=3.0)
        if session is None:
            first = failure
            if _endpoint_accepts(self.endpoint):
                raise AuthenticationFailed(
                    f"the endpoint {self.endpoint} accepts connections but refused this client's Zenoh "
                    f"session: check the user/password (transport/auth/usrpwd) and the TLS certificates "
                    f"in zenoh_config, and that a quadzen server listens there ({first})"
                ) from None
            if not embedding:
                raise ServerUnavailable(
                    f"no quadzen server reachable at {self.endpoint} ({first}); start one with "
                    f"`quadzen serve --listen {self.endpoint}`"
                ) from None
        else:
            # Another process's embedded server may be listening but not yet serving: it
            # declares its token once its queryables are up.
            if embedding and not self._server_ready(session, max(self.timeout, 10.0)):
                seen = sorted(_servers_seen(session, 0.5))
                session.close()
                raise ServerUnavailable(
                    f"something listens on {self.endpoint}, but no quadzen server `{self.server_id}` "
                    f"became ready there; servers seen: {', '.join(seen) or 'none'}"
                )
            return session
        binary = find_server_binary()
        if binary is None:
            raise ServerUnavailable(
                f"no server at {self.endpoint}, and no `quadzen` binary to start one: set $QUADZEN_SERVER, "
                "put `quadzen` on PATH, or build it with `make build`"
            )
        wait = max(self.timeout, 10.0)
        try:
            with _embedded.start_lock(self.endpoint, timeout=2 * wait):
                return self._start_embedded(binary, wait)
        except TimeoutError as e:
            raise ServerUnavailable(f"could not start a server on {self.endpoint}: {e}") from None

    def _open_soon(self, error: Exception, within: float) -> tuple[Any, Exception]:
        """Retries opening for ``within`` s: (session or None, the last error)."""
        deadline = time.monotonic() + within
        while time.monotonic() < deadline:
            time.sleep(0.1)
            try:
                return self._zenoh_open(), error
            except Exception as e:
                error = e
        return None, error

    def _start_embedded(self, binary: str, wait: float) -> Any:
        """Under the start lock: whoever held it before may have started the server already."""
        with contextlib.suppress(Exception):
            session = self._zenoh_open()
            if self._server_ready(session, wait):
                return session
            session.close()
        process, started = _embedded.start(binary, self.endpoint, self.server_id)
        self._started = started
        self.server_log = Path(started.log)
        self.recordings_dir = Path(started.recordings_dir)
        deadline = time.monotonic() + wait
        while True:
            try:
                session = self._zenoh_open()
            except Exception as e:
                code = process.poll()
                if code is not None:
                    raise ServerUnavailable(
                        f"the embedded server {binary} exited with {code}: {_embedded.log_tail(started.log)}"
                        f" (log: {started.log})"
                    ) from None
                if time.monotonic() > deadline:
                    process.terminate()
                    raise ServerUnavailable(
                        f"started {binary} but it did not listen on {self.endpoint} within {wait:g} s: {e} "
                        f"(log: {started.log})"
                    ) from None
                time.sleep(0.05)
                continue
            # Listening comes before the server's queryables: its token says they are up.
            if self._server_ready(session, max(0.0, deadline - time.monotonic())):
                return session
            session.close()
            code = process.poll()
            raise ServerUnavailable(
                f"started {binary} on {self.endpoint} but it did not become ready within {wait:g} s"
                f"{'' if code is None else f' (it exited with {code})'}: {_embedded.log_tail(started.log)} "
                f"(log: {started.log})"
            )

    def _server_ready(self, session: Any, wait: float) -> bool:
        """Whether the server's liveliness token appears on ``session`` within ``wait`` s."""
        deadline = time.monotonic() + wait
        while True:
            if self.server_id in _servers_seen(session, timeout=0.5):
                return True
            if time.monotonic() > deadline:
                return False
            time.sleep(0.05)

    def _refuse_other_build(self) -> None:
        """A server on the default endpoint must be of the build this client would start."""
        binary = find_server_binary()
        if binary is None:
            return
        ours = _embedded.build_id(binary)
        theirs = self.hello.build_id
        if ours is None or theirs == ours:
            return
        self.close()
        raise ServerBuildMismatch(
            f"the quadzen server at {self.endpoint} is build {theirs} (server {self.hello.server_version}), "
            f"but this client's server binary {binary} is build {ours}: it is a stale server from before a "
            f"rebuild, or another checkout's. {self._how_to_stop()} Or use it on purpose with "
            f"quadzen.connect({self.endpoint!r}) (no build check)."
        )

    def _how_to_stop(self) -> str:
        rec = _embedded.record(self.endpoint)
        if rec is None:
            return "Stop it, or wait for it to exit."
        return (
            f"It is process {rec.pid} (started from {rec.binary}; log {rec.log}); it exits by itself once "
            f"no client has used it for its idle period, or stop it now with `kill {rec.pid}`."
        )

    def __copy__(self) -> Connection:
        return self

    def __deepcopy__(self, memo: dict[int, Any]) -> Connection:
        # A connection is a shared resource, like a file handle: gymnasium.make deep-copies
        # its kwargs when re-making an env from its spec, and the copy must reach the same
        # server.
        return self

    def __reduce__(self) -> Any:
        raise TypeError(
            "a quadzen Connection holds a live Zenoh session and cannot be pickled or sent to another "
            "process; pass endpoint= (and server_id=, zenoh_config=) instead, so each process connects itself"
        )

    @property
    def embedded(self) -> bool:
        """Whether this connection started the (shared) embedded server."""
        return self._started is not None or bool(self._relay and self._relay.info.get("started_server"))

    def _zenoh_session(self) -> Any:
        """This process's own Zenoh session, or None through a relay (a forked child)."""
        return getattr(self, "_session", None)

    @property
    def server_pid(self) -> int | None:
        """The pid of the embedded server on this endpoint, when a client on this machine
        started it."""
        rec = _embedded.record(self.endpoint)
        return None if rec is None else rec.pid

    @property
    def server_zid(self) -> str | None:
        """The Zenoh id of the server pinned at ``hello``."""
        return self._pinned

    @staticmethod
    def _finalize(session: Any, pid: int) -> None:
        # A forked child must not touch its parent's session: Zenoh's runtime is not there.
        if os.getpid() != pid:
            return
        with contextlib.suppress(Exception):
            session.close()

    def close(self) -> None:
        """Closes the session, which frees this client's envs. The embedded server goes on
        serving the machine's other clients and exits once none is left."""
        with self._lock:
            if self._closed or os.getpid() != self._pid:
                return
            self._closed = True
        self._finalizer()

    # -- requests -------------------------------------------------------------------------

    def _first_hello(self) -> bytes:
        try:
            return self.request("hello", _wire.encode_hello())
        except ServerUnavailable as e:
            seen = _servers_seen(self._session, timeout=1.0)
            self.close()
            if self.server_id in seen:
                raise AccessDenied(
                    f"the quadzen server `{self.server_id}` at {self.endpoint} is up (its liveliness "
                    f"token is visible) but did not answer hello within {self.timeout:g} s: an "
                    "access-control rule on the server or a router likely denies this client's queries on "
                    f"{_wire.operation_key(self.server_id, '*')}; check its access_control for your user"
                ) from None
            others = f"; servers seen there: {', '.join(sorted(seen))}" if seen else ""
            raise ServerUnavailable(f"{e}{others}") from None
        except VersionMismatch as e:
            self.close()
            stop = f" {self._how_to_stop()}" if _is_loopback(self.endpoint) else ""
            raise VersionMismatch(
                f"the quadzen server at {self.endpoint} speaks another protocol version than this client "
                f"(v{_wire.PROTOCOL_VERSION}): {e}.{stop}"
            ) from None
        except BaseException:
            self.close()
            raise

    def server_hello(self) -> _wire.HelloReply:
        """The server's versions, capabilities, scenarios and live env counts."""
        return _wire.decode_hello_reply(self.request("hello", _wire.encode_hello()))

    def request(self, op: str, payload: bytes) -> bytes:
        """One query; returns the reply bytes of the pinned server, or raises its typed error."""
        return self.send(op, payload).wait()

    def send(self, op: str, payload: bytes) -> PendingReply:
        """Sends one query without waiting for its reply: ``.wait()`` on the result returns what
        ``request`` would. Through a relay (a forked child) the query completes here."""
        if self._closed:
            raise QuadzenError("this connection is closed")
        if os.getpid() != self._pid:
            raise QuadzenError(
                "this connection was opened by the parent of this forked process and cannot be used here; "
                "make the env in this process instead (quadzen connects forked processes by themselves)"
            )
        if len(payload) > _wire.MAX_REQUEST_BYTES:
            raise InvalidArgument(
                f"{op} request of {len(payload)} bytes exceeds the protocol's limit of "
                f"{_wire.MAX_REQUEST_BYTES} bytes (an inline scenario or overrides too large?)"
            )
        if self._relay is not None:
            try:
                return PendingReply.done(self._relay.request(op, payload))
            except QuadzenError as e:
                return PendingReply.failed(e)
        return PendingReply(self, op, self._queriers[op].get(payload=payload), time.monotonic())

    def _collect(self, op: str, replies: Any, sent: float) -> bytes:
        """The reply bytes of the pinned server among ``replies``, or its typed error."""
        foreign: set[str] = set()
        result: bytes | None = None
        error: Exception | None = None
        for reply in replies:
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
        waited = time.monotonic() - sent
        if waited < 0.5 * self.timeout:
            # Zenoh ended the query early: nothing was there to route it to.
            raise ServerUnavailable(
                f"{op}: the quadzen server `{self.server_id}` at {self.endpoint} is gone: the query found no "
                f"server to route to after {waited:.2f} s (it stopped, or the connection to it was lost)"
            )
        raise ServerUnavailable(
            f"{op}: no reply from the quadzen server `{self.server_id}` at {self.endpoint} within "
            f"{self.timeout:g} s (is it running, and reachable?)"
        )


def _servers_seen(session: Any, timeout: float) -> set[str]:
    """Ids of the servers whose liveliness tokens ``session`` sees."""
    seen: set[str] = set()
    with contextlib.suppress(Exception):
        for reply in session.liveliness().get(_wire.server_token_key("*"), timeout=timeout):
            if reply.ok is not None:
                seen.add(str(reply.ok.key_expr).rsplit("/", 1)[-1])
    return seen


def _jsonable(config: ZenohConfig) -> Any:
    return dict(config) if isinstance(config, Mapping) else os.fspath(config)


def _is_loopback(endpoint: str) -> bool:
    host = endpoint.split("/", 1)[-1].rsplit(":", 1)[0].strip("[]")
    return host in ("127.0.0.1", "localhost", "::1") or host.startswith("127.")


_shared: dict[tuple[str, str], tuple[Connection, int]] = {}
_shared_lock = threading.Lock()
#: Connections a forked child inherited: kept, never closed nor dropped there (dropping one
#: would reach into a Zenoh runtime the child does not have).
_inherited: list[Connection] = []


def acquire_shared(endpoint: str, server_id: str, timeout: float, spawn: bool) -> Connection:
    """One connection per (endpoint, server id) in this process, shared by the envs made
    without an explicit connection. Pair with ``release_shared``; the last release closes it."""
    key = (endpoint, server_id)
    with _shared_lock:
        conn, users = _shared.get(key, (None, 0))
        if conn is not None and conn._pid != os.getpid():
            _inherited.append(conn)
            conn, users = None, 0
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
