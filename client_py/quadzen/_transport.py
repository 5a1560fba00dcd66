"""The client's Zenoh session: opening it (or, in a forked child, a relay, ``_relay``), reaching
the embedded server (``_embedded``), and its links to servers (``_server_link``, where queries
and their timeouts live). With ``fleet`` these are the only modules that know Zenoh."""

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
import weakref
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import zenoh

from quadzen import _checks, _embedded, _relay, _wire
from quadzen._embedded import cache_dir, find_server_binary
from quadzen._server_link import OPERATIONS, PendingReply, RelayLink, ServerLink
from quadzen.errors import (
    AuthenticationFailed,
    InvalidArgument,
    InvalidArgumentType,
    QuadzenError,
    ServerBuildMismatch,
    ServerUnavailable,
)

__all__ = [
    "DEFAULT_ENDPOINT",
    "OPERATIONS",
    "Connection",
    "PendingReply",
    "ZenohConfig",
    "cache_dir",
    "find_server_binary",
]

#: Where envs look for a server; ``$QUADZEN_ENDPOINT`` changes it.
DEFAULT_ENDPOINT = os.environ.get("QUADZEN_ENDPOINT", "tcp/127.0.0.1:7447")
DEFAULT_SERVER_ID = "local"
_SERVER_ID = re.compile(r"[A-Za-z0-9_.-]{1,64}")
# A Zenoh locator: <protocol>/<address>, then optional ?metadata and #config.
_ENDPOINT = re.compile(r"[a-z][a-z0-9_-]*/[^\s?#]\S*")


class _Forks:
    """How many forks this process is from the one that imported quadzen: a connection opened
    before a fork is the parent's (``Connection._check_open``), seen without a getpid system
    call on every request (about 1 µs here)."""

    count = 0

    @classmethod
    def after_fork_in_child(cls) -> None:
        cls.count += 1


os.register_at_fork(after_in_child=_Forks.after_fork_in_child)
#: A server reached over a connection: over its own session, or a forked child's relay.
Link = ServerLink | RelayLink


def check_server_id(server_id: str) -> None:
    if not isinstance(server_id, str) or not _SERVER_ID.fullmatch(server_id) or server_id == "servers":
        # Key-expression syntax (`*`, `/`) in an id would address other servers' keys.
        raise InvalidArgument(
            f"server_id {server_id!r}: expected 1 to 64 of A-Z, a-z, 0-9, `_`, `.`, `-` (and not 'servers')"
        )


ZenohConfig = str | os.PathLike[str] | Mapping[str, Any]


def check_endpoint(endpoint: object) -> str:
    """``endpoint`` if it has a Zenoh endpoint's form, ``<protocol>/<address>``. Checked before a
    session opens: Zenoh reports a malformed one as a refused session."""
    if not isinstance(endpoint, str):
        raise InvalidArgumentType(f"endpoint must be a string like 'tcp/127.0.0.1:7447', got {endpoint!r}")
    if _ENDPOINT.fullmatch(endpoint):
        return endpoint
    source = " (from $QUADZEN_ENDPOINT)" if endpoint == os.environ.get("QUADZEN_ENDPOINT") else ""
    address = endpoint.split("://", 1)[-1].strip()
    hint = f"; did you mean 'tcp/{address}'?" if address and "/" not in address else ""
    raise InvalidArgument(
        f"endpoint {endpoint!r}{source} is not of the form <protocol>/<address>, e.g. "
        f"'tcp/127.0.0.1:7447' or 'tls/host:7447'{hint}"
    )


def check_server_variable() -> None:
    """A ``$QUADZEN_SERVER`` that names no program is an error that says so, before the client
    would start it (rather than ``Popen``'s bare ``FileNotFoundError``)."""
    named = os.environ.get("QUADZEN_SERVER")
    if not named:
        return
    path = Path(named)
    if path.is_file() and os.access(path, os.X_OK):
        return
    why = "is not executable" if path.is_file() else "is a directory" if path.is_dir() else "does not exist"
    raise ServerUnavailable(
        f"$QUADZEN_SERVER={named!r} {why}: point it at the quadzen server binary (`make build` "
        "writes target/release/quadzen), or unset it to use `quadzen` on PATH"
    )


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
    """A Zenoh session to a quadzen server, or to a router with several behind it, shared by
    every env made through it.

    Requests go to a server through its link (``link(server_id)``, made on first use): the
    first participant to answer ``hello`` there is pinned by its Zenoh id, and replies from any
    other are dropped (``ForeignReply`` if only such come; ``docs/security.md``). ``request`` and
    ``send`` use the connection's own server, ``server_id``: the one asked for, or else the only
    server seen at the endpoint (``"local"`` if several are and it is among them). Behind a
    router with several servers and none named, ``server_id`` is ``None``, and envs name theirs
    (``server_id=``) or are spread over several (``servers=``; ``docs/fleet.md``).

    With ``spawn`` and a loopback endpoint where nothing listens, it starts the embedded
    server, which every process of the user then shares and which exits by itself once idle
    (``docs/embedded.md``); a server there of another build than the local binary is refused
    (``ServerBuildMismatch``). In a process forked after Zenoh started, the session lives in a
    relay process (``_relay``), because Zenoh's runtime does not survive ``fork()``; such a
    connection reaches its one server only.

    A connection cannot be pickled: each process connects itself. ``copy``/``deepcopy`` return
    the connection itself, like a shared file handle.

    Args:
        endpoint: where the server (or router) listens, e.g. ``tcp/10.0.0.5:7447``.
        server_id: the server's ``--id``; ``None`` for the one found there (see above).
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
        server_id: str | None = DEFAULT_SERVER_ID,
        timeout: float = 10.0,
        spawn: bool = True,
        zenoh_config: ZenohConfig | None = None,
        recordings_dir: str | os.PathLike[str] | None = None,
    ) -> None:
        check_endpoint(endpoint)
        if server_id is not None:
            check_server_id(server_id)
        elif spawn and _is_loopback(endpoint):
            server_id = DEFAULT_SERVER_ID
        self.endpoint = endpoint
        self.server_id: str | None = server_id
        self.timeout = _checks.timeout(timeout)
        self.recordings_dir = None if recordings_dir is None else Path(recordings_dir)
        self.server_log: Path | None = None
        self._zenoh_config = zenoh_config
        self._pid = os.getpid()
        self._forks = _Forks.count
        self._lock = threading.Lock()
        self._links_lock = threading.Lock()
        self._links: dict[str, Link] = {}
        # Under which (endpoint, server id asked) ``acquire_shared`` keeps this connection.
        self._shared_key: tuple[str, str | None] | None = None
        self._closed = False
        self._started: _embedded.Started | None = None
        self._relay: _relay.Relay | None = None
        self._finalizer: weakref.finalize[..., Connection]
        if _relay.forked_after_zenoh():
            self._connect_by_relay(spawn)
            return
        self.client_id = uuid.uuid4().hex
        _relay.mark_zenoh_used()
        self._session = self._open(spawn)
        self._finalizer = weakref.finalize(self, Connection._finalize, self._session, self._pid)
        try:
            if self.server_id is None:
                self.server_id = self._only_server()
            if self.server_id is not None:
                self.link(self.server_id)
        except BaseException:
            self.close()
            raise
        if spawn and _is_loopback(endpoint):
            self._refuse_other_build()
            # A server another client here started saves where its record says.
            rec = _embedded.record(endpoint)
            if self.recordings_dir is None and rec is not None:
                self.recordings_dir = Path(rec.recordings_dir)

    def _only_server(self) -> str | None:
        """For ``server_id=None``: the one server seen at the endpoint (``"local"`` among
        several), or ``None`` for several; ``ServerUnavailable`` if none shows within the
        timeout."""
        deadline = time.monotonic() + self.timeout
        while not (seen := _servers_seen(self._session, timeout=min(1.0, self.timeout))):
            if time.monotonic() >= deadline:
                raise ServerUnavailable(
                    f"no quadzen server at {self.endpoint}: the Zenoh session opened, but no server's "
                    f"liveliness token ({_wire.server_token_key('*')}) showed within {self.timeout:g} s "
                    "(is a server running there, or connected to the router there?)"
                )
            time.sleep(0.1)
        if len(seen) == 1:
            return next(iter(seen))
        return DEFAULT_SERVER_ID if DEFAULT_SERVER_ID in seen else None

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
        self.server_id = str(info["server_id"])
        self._links[self.server_id] = RelayLink(
            self, self.server_id, info["server_zid"], bytes.fromhex(info["hello"])
        )
        if info["recordings_dir"] is not None:
            self.recordings_dir = Path(info["recordings_dir"])
        if info["server_log"] is not None:
            self.server_log = Path(info["server_log"])

    # -- links to servers -----------------------------------------------------------------

    def link(self, server_id: str | None = None, zid: str | None = None) -> Link:
        """The link to the server ``server_id`` (the connection's own by default), saying
        ``hello`` to it on first use. ``zid``, the server's Zenoh id as discovery saw it, renews
        a link pinned to another (the server restarted under its id)."""
        sid = self.server_id if server_id is None else server_id
        if sid is None:
            seen = sorted(_servers_seen(self._session, timeout=1.0)) if self._zenoh_session() else []
            raise InvalidArgument(
                f"several quadzen servers are behind {self.endpoint} ({', '.join(seen)}) and this "
                "connection names none: pass server_id= to pick one, or servers= to a vector env to "
                "spread its envs over them"
            )
        with self._links_lock:
            link = self._links.get(sid)
            if link is not None and zid is not None and link.zid is not None and link.zid != zid:
                del self._links[sid]
                link.undeclare()
                link = None
            if link is not None:
                return link
            self._check_open()
            if self._relay is not None:
                raise QuadzenError(
                    f"this forked process reaches the server {self.server_id!r} only (through its relay), "
                    f"not {sid!r}: make envs on other servers in a process of their own that did not fork "
                    "from one using Zenoh"
                )
            check_server_id(sid)
            link = ServerLink(self, self._session, sid)
            self._links[sid] = link
            return link

    def forget(self, server_id: str) -> None:
        """Drops the link to ``server_id`` (a server lost or restarted): the next use says
        ``hello`` again, and pins whoever answers then."""
        with self._links_lock:
            link = self._links.pop(server_id, None)
        if link is not None:
            link.undeclare()

    @property
    def hello(self) -> _wire.HelloReply:
        """The ``hello`` reply of the connection's own server."""
        return self.link().hello

    @property
    def hello_bytes(self) -> bytes:
        return self.link().hello_bytes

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
        check_server_variable()
        binary = find_server_binary()
        if binary is None:
            raise ServerUnavailable(
                f"no server at {self.endpoint}, and no `quadzen` binary to start one: "
                f"{_embedded.missing_binary_hint()}"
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
        process, started = _embedded.start(binary, self.endpoint, self.server_id or DEFAULT_SERVER_ID)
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
        """The Zenoh id of the connection's own server, pinned at ``hello``."""
        link = self._links.get(self.server_id) if self.server_id is not None else None
        return None if link is None else link.zid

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

    def server_hello(self) -> _wire.HelloReply:
        """The server's versions, capabilities, scenarios and live env counts."""
        return _wire.decode_hello_reply(self.request("hello", _wire.encode_hello()))

    def request(self, op: str, payload: bytes) -> bytes:
        """One query to the connection's own server; its reply bytes, or its typed error."""
        return self.send(op, payload).wait()

    def send(self, op: str, payload: bytes) -> PendingReply:
        """Sends one query to the connection's own server without waiting: ``.wait()`` on the
        result returns what ``request`` would. Through a relay (a forked child) the query
        completes here."""
        self._check_open()
        return self.link().send(op, payload)

    def _check_open(self) -> None:
        if self._closed:
            raise QuadzenError("this connection is closed")
        if _Forks.count != self._forks:
            raise QuadzenError(
                "this connection was opened by the parent of this forked process and cannot be used here; "
                "make the env in this process instead (quadzen connects forked processes by themselves)"
            )

    def _check_request(self, op: str, payload: bytes) -> None:
        """What every query is checked for before it is sent, on any link."""
        self._check_open()
        if len(payload) > _wire.MAX_REQUEST_BYTES:
            raise InvalidArgument(
                f"{op} request of {len(payload)} bytes exceeds the protocol's limit of "
                f"{_wire.MAX_REQUEST_BYTES} bytes (an inline scenario or overrides too large?)"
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


_shared: dict[tuple[str, str | None], tuple[Connection, int]] = {}
_shared_lock = threading.Lock()
#: Connections a forked child inherited: kept, never closed nor dropped there (dropping one
#: would reach into a Zenoh runtime the child does not have).
_inherited: list[Connection] = []


def acquire_shared(endpoint: str, server_id: str | None, timeout: float, spawn: bool) -> Connection:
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
            conn._shared_key = key
        _shared[key] = (conn, users + 1)
        return conn


def release_shared(conn: Connection) -> None:
    key = conn._shared_key
    if key is None:
        return
    with _shared_lock:
        entry = _shared.get(key)
        if entry is None or entry[0] is not conn:
            return
        users = entry[1]
        if users <= 1:
            del _shared[key]
            conn.close()
        else:
            _shared[key] = (conn, users - 1)


@atexit.register
def _close_shared() -> None:
    for conn, _ in list(_shared.values()):
        conn.close()
