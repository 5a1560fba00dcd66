"""The servers a connection can reach: ``quadzen.servers(conn)``.

Each server holds a liveliness token ``quadzen/v1/servers/<id>`` and answers a query on that key
with its capacity, as JSON, so that servers of any protocol version are listed (those of
another version are marked unusable). A server that goes away drops out with its token.
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from typing import Any

import zenoh

from quadzen import _wire
from quadzen._transport import Connection
from quadzen.errors import QuadzenError


@dataclass(frozen=True)
class ServerInfo:
    """One server's identity and capacity, as it reports them."""

    id: str
    host: str
    threads: int
    env_limit: int
    envs_in_use: int
    handles: int
    protocol_version: int
    server_version: str
    build_id: str
    #: The Zenoh id of the participant that answered (not part of its answer).
    zid: str = ""

    @property
    def usable(self) -> bool:
        """Whether this client speaks the server's protocol."""
        return self.protocol_version == _wire.PROTOCOL_VERSION

    @property
    def free_envs(self) -> int:
        return max(0, self.env_limit - self.envs_in_use)


_FIELDS = tuple(f.name for f in dataclasses.fields(ServerInfo) if f.name != "zid")


def _parse(payload: bytes, zid: str) -> ServerInfo | None:
    """A discovery answer, or None if it is not one (anything on the network may answer)."""
    try:
        d: Any = json.loads(payload)
        info = ServerInfo(**{k: d[k] for k in _FIELDS}, zid=zid)
    except (ValueError, KeyError, TypeError):
        return None
    ints = (info.threads, info.env_limit, info.envs_in_use, info.handles, info.protocol_version)
    strs = (info.id, info.host, info.server_version, info.build_id)
    if not all(type(x) is int for x in ints) or not all(isinstance(x, str) for x in strs):
        return None
    return info


def servers(conn: Connection, timeout: float = 2.0) -> list[ServerInfo]:
    """The servers reachable through ``conn``'s endpoint (a router, or one server), by id.

    A server whose token is seen is asked until it answers or ``timeout`` (s) passes: its
    token can arrive a moment before its queryable's route does."""
    session = conn._zenoh_session()
    if session is None:
        raise QuadzenError(
            "quadzen.servers needs the connection's own Zenoh session; a forked child has none"
        )
    key = _wire.server_token_key("*")
    seen = {
        str(r.ok.key_expr).rsplit("/", 1)[-1] for r in session.liveliness().get(key, timeout=timeout) if r.ok
    }
    found: dict[str, ServerInfo] = {}
    deadline = time.monotonic() + timeout
    while True:
        for reply in session.get(key, timeout=timeout, consolidation=zenoh.ConsolidationMode.NONE):
            rid = reply.replier_id
            zid = "" if rid is None else str(rid.zid)
            if reply.ok is None or (info := _parse(reply.ok.payload.to_bytes(), zid)) is None:
                continue
            # Anyone may answer a query: keep answers for a server whose token is up, on
            # that id's own key (access control, docs/security.md, stops forged tokens too).
            if info.id in seen and str(reply.ok.key_expr) == _wire.server_token_key(info.id):
                found[info.id] = info
        if seen <= found.keys() or time.monotonic() >= deadline:
            break
        time.sleep(0.1)
    return [found[k] for k in sorted(found)]
