"""One server reached over a connection's Zenoh session (``Connection.link``): a querier per
operation, this client's presence token under the server's id, and the server's Zenoh id,
pinned at ``hello``. A connection to a router holds one link per server it uses."""

from __future__ import annotations

import collections
import contextlib
import time
import warnings
from typing import TYPE_CHECKING, Any, Protocol

import zenoh

from quadzen import _wire
from quadzen.errors import (
    AccessDenied,
    ForeignReply,
    QuadzenError,
    ServerUnavailable,
    VersionMismatch,
    from_code,
)

if TYPE_CHECKING:
    from quadzen._transport import Connection

_ZENOH_TIMEOUT = b"Timeout"
OPERATIONS = ("hello", "make", "reset", "step", "close", "render")
#: Every this many queries, the replies that came after the pinned server's are looked through.
_TAIL_EVERY = 4
#: Answered queries whose other replies are kept for a look, at most.
_MAX_TAILS = 16
#: How long the first hello waits for a route to the server, at most, and its first pause.
_ROUTE_WAIT_S = 3.0
_ROUTE_PAUSE_S = 0.01


class _Collector(Protocol):
    def _collect(self, op: str, replies: Any, sent: float) -> bytes: ...


class PendingReply:
    """A query sent and not yet answered (``ServerLink.send``)."""

    __slots__ = ("_error", "_link", "_op", "_replies", "_result", "_sent")

    def __init__(self, link: _Collector | None, op: str, replies: Any, sent: float) -> None:
        self._link, self._op, self._replies, self._sent = link, op, replies, sent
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
        if self._link is not None:
            link, self._link = self._link, None
            try:
                self._result = link._collect(self._op, self._replies, self._sent)
            except BaseException as e:
                self._error = e
            self._replies = None
        if self._error is not None:
            raise self._error
        assert self._result is not None
        return self._result


class ServerLink:
    """Queries to the server ``server_id`` over ``conn``'s session.

    The first participant to answer ``hello`` is pinned by its Zenoh id: a reply from any other
    is dropped, and if only such replies come, the request raises ``ForeignReply`` (a restarted
    server, or someone answering in its place; ``docs/security.md``). The presence token lets
    the server free this client's envs when the session ends, whichever router it came through.
    """

    def __init__(self, conn: Connection, session: Any, server_id: str) -> None:
        self.conn = conn
        self.server_id = server_id
        self._pinned: str | None = None
        #: The pinned id as Zenoh's own object, which compares without formatting a string.
        self._pinned_id: Any = None
        self._warned_foreign = False
        #: Queries answered whose other replies may still come (``_collect``).
        self._tails: collections.deque[tuple[str, Any]] = collections.deque(maxlen=_MAX_TAILS)
        self._queries = 0
        self._token = session.liveliness().declare_token(_wire.client_token_key(server_id, conn.client_id))
        self._queriers = {
            op: session.declare_querier(
                _wire.operation_key(server_id, op),
                timeout=conn.timeout,
                consolidation=zenoh.ConsolidationMode.NONE,
                express=True,
            )
            for op in OPERATIONS
        }
        try:
            self.hello_bytes = self._first_hello(session)
        except BaseException:
            self.undeclare()
            raise
        self.hello = _wire.decode_hello_reply(self.hello_bytes)

    @property
    def zid(self) -> str | None:
        """The Zenoh id of the server pinned at ``hello``."""
        return self._pinned

    def undeclare(self) -> None:
        """Withdraws the presence token and the queriers: the server frees this client's envs."""
        # The session may be closed already, which undeclared them all.
        for declared in (*self._queriers.values(), self._token):
            with contextlib.suppress(Exception):
                declared.undeclare()

    def _first_hello(self, session: Any) -> bytes:
        from quadzen._transport import _is_loopback, _servers_seen

        conn = self.conn
        try:
            return self._hello_once_routed(session)
        except ServerUnavailable as e:
            seen = _servers_seen(session, timeout=1.0)
            if self.server_id in seen:
                raise AccessDenied(
                    f"the quadzen server `{self.server_id}` at {conn.endpoint} is up (its liveliness "
                    f"token is visible) but did not answer hello within {conn.timeout:g} s: an "
                    "access-control rule on the server or a router likely denies this client's queries on "
                    f"{_wire.operation_key(self.server_id, '*')}; check its access_control for your user"
                ) from None
            others = f"; servers seen there: {', '.join(sorted(seen))}" if seen else ""
            raise ServerUnavailable(f"{e}{others}") from None
        except VersionMismatch as e:
            stop = f" {conn._how_to_stop()}" if _is_loopback(conn.endpoint) else ""
            raise VersionMismatch(
                f"the quadzen server `{self.server_id}` at {conn.endpoint} speaks another protocol version "
                f"than this client (v{_wire.PROTOCOL_VERSION}): {e}.{stop}"
            ) from None

    def request(self, op: str, payload: bytes) -> bytes:
        """One query; returns the reply bytes of the pinned server, or raises its typed error."""
        # send(op, payload).wait() without the PendingReply: the hot path at small N.
        self.conn._check_request(op, payload)
        return self._collect(op, self._queriers[op].get(payload=payload), time.monotonic())

    def send(self, op: str, payload: bytes) -> PendingReply:
        """Sends one query without waiting for its reply: ``.wait()`` on the result returns what
        ``request`` would."""
        self.conn._check_request(op, payload)
        return PendingReply(self, op, self._queriers[op].get(payload=payload), time.monotonic())

    def _hello_once_routed(self, session: Any) -> bytes:
        """The first ``hello``, asked again while Zenoh ends it at once for want of a route.

        A session just opened can have its first queries ended at once, before the server's
        declarations have reached it (eclipse-zenoh/zenoh#2767, and #588 for a presence token
        that comes before them); they arrive within milliseconds to a second. So while neither
        this server nor another is visible yet, or this one is and its queryable is not, the
        hello is asked again, for at most ``_ROUTE_WAIT_S`` within the timeout. When only other
        servers are visible, the id is wrong: that fails at once."""
        from quadzen._transport import _servers_seen

        deadline = time.monotonic() + min(self.conn.timeout, _ROUTE_WAIT_S)
        pause = _ROUTE_PAUSE_S
        while True:
            try:
                return self.request("hello", _wire.encode_hello())
            except ServerUnavailable as e:
                if not e.no_route or time.monotonic() + pause > deadline:
                    raise
                seen = _servers_seen(session, timeout=max(0.0, min(0.5, deadline - time.monotonic())))
                if seen and self.server_id not in seen:
                    raise
            time.sleep(pause)
            pause = min(2 * pause, 0.2)

    def _collect(self, op: str, replies: Any, sent: float) -> bytes:
        """The reply bytes of the pinned server among ``replies``, or its typed error.

        Returns at the pinned server's reply, without waiting for the query to end (Zenoh's
        final message comes after it, one more wake-up of this thread, and after every other
        replier's): the rest of ``replies`` is looked through later, without blocking
        (``_look_through_tails``), so a foreign reply that came later is still reported."""
        self._queries += 1
        look = not self._queries % _TAIL_EVERY
        if look:
            self._look_through_tails()
        foreign: set[str] | None = None
        for reply in replies:
            rid = reply.replier_id
            if rid is None:
                continue
            zid = rid.zid
            if zid != self._pinned_id:
                if self._pinned_id is None and op == "hello":
                    self._pinned_id, self._pinned = zid, str(zid)
                else:
                    err = reply.err
                    # Zenoh's own reply when the query timed out is not an answer; no
                    # ErrorReply encodes to these 7 bytes.
                    if err is None or bytes(err.payload.to_bytes()) != _ZENOH_TIMEOUT:
                        foreign = (foreign or set()) | {str(zid)}
                    continue
            ok = reply.ok
            if ok is None:
                err = reply.err
                raw = err.payload.to_bytes() if err is not None else b""
                if raw == _ZENOH_TIMEOUT:
                    continue
            if look:
                # A participant answering for the server answers every query: the tails of
                # the queries that are looked through catch it.
                self._tails.append((op, replies))
            if foreign:
                self._warn_foreign(op, foreign)
            if ok is not None:
                payload: bytes = ok.payload.to_bytes()
                return payload
            try:
                decoded = _wire.decode_error_reply(raw)
            except _wire.WireError:
                raise QuadzenError(f"{op}: undecodable error reply from the server: {raw[:200]!r}") from None
            raise from_code(decoded.code, decoded.message)
        if foreign:
            raise ForeignReply(
                f"{op}: only Zenoh participant(s) {sorted(foreign)} replied, not the server "
                f"`{self.server_id}` "
                f"({self._pinned}) met at hello: it restarted (open a new connection), or someone else "
                "answers on its keys (docs/security.md)"
            )
        waited = time.monotonic() - sent
        endpoint, timeout = self.conn.endpoint, self.conn.timeout
        if waited < 0.5 * timeout:
            # Zenoh ended the query early: nothing was there to route it to.
            gone = ServerUnavailable(
                f"{op}: the quadzen server `{self.server_id}` at {endpoint} is gone: the query found no "
                f"server to route to after {waited:.2f} s (it stopped, or the connection to it was lost)"
            )
            gone.no_route = True
            raise gone
        raise ServerUnavailable(
            f"{op}: no reply from the quadzen server `{self.server_id}` at {endpoint} within "
            f"{timeout:g} s (is it running, and reachable?)"
        )

    def _look_through_tails(self) -> None:
        """Reports foreign replies that came after the pinned server's reply to earlier queries.
        Never blocks: a query whose replies are not all in yet (another replier is slower than
        the server) stays for a later look, up to ``_MAX_TAILS`` of them. Done on every
        ``_TAIL_EVERY``-th query only (``_collect`` counts them): a look costs microseconds, and a
        participant that answers for the server answers every query."""
        foreign: set[str] = set()
        op = ""
        for _ in range(len(self._tails)):
            op, replies = self._tails.popleft()
            try:
                while (reply := replies.try_recv()) is not None:
                    rid = reply.replier_id
                    if rid is not None and rid.zid != self._pinned_id:
                        err = reply.err
                        if err is None or bytes(err.payload.to_bytes()) != _ZENOH_TIMEOUT:
                            foreign.add(str(rid.zid))
            except Exception:
                continue  # Zenoh raises once the query has ended: every reply was seen
            self._tails.append((op, replies))  # still open: look again later
        if foreign:
            self._warn_foreign(op, foreign)

    def _warn_foreign(self, op: str, foreign: set[str]) -> None:
        if self._warned_foreign:
            return
        self._warned_foreign = True
        warnings.warn(
            f"{op}: dropped replies from Zenoh participant(s) {sorted(foreign)} answering for the "
            f"quadzen server `{self.server_id}` (pinned {self._pinned}); see docs/security.md",
            stacklevel=4,
        )


class RelayLink:
    """A forked child's one server, reached through its relay (``_relay``): each query
    completes as it is sent."""

    def __init__(self, conn: Connection, server_id: str, zid: str | None, hello_bytes: bytes) -> None:
        self.conn = conn
        self.server_id = server_id
        self.zid = zid
        self.hello_bytes = hello_bytes
        self.hello = _wire.decode_hello_reply(hello_bytes)

    def undeclare(self) -> None:
        pass

    def request(self, op: str, payload: bytes) -> bytes:
        return self.send(op, payload).wait()

    def send(self, op: str, payload: bytes) -> PendingReply:
        self.conn._check_request(op, payload)
        relay = self.conn._relay
        assert relay is not None
        try:
            return PendingReply.done(relay.request(op, payload))
        except QuadzenError as e:
            return PendingReply.failed(e)
