"""Where a vector env's envs go across a fleet (``servers=`` of ``TrackVectorEnv``): which
servers, and how many envs on each, in proportion to their free worker threads."""

from __future__ import annotations

from collections.abc import Sequence

from quadzen import _wire
from quadzen.errors import InvalidArgument, InvalidArgumentType, LimitExceeded, ServerUnavailable
from quadzen.fleet import ServerInfo

#: What ``servers=`` may be: every usable server, how many of them, or which.
ServersArg = str | int | Sequence[str]


def weight(s: ServerInfo) -> float:
    """A server's free worker threads: its threads, times the share of its env limit not in
    use (the server does not report busy threads; its envs in use are what keeps them busy)."""
    if s.env_limit <= 0:
        return 0.0
    return s.threads * s.free_envs / s.env_limit


def spread(num_envs: int, servers: Sequence[ServerInfo]) -> list[int]:
    """Envs per server, in proportion to ``weight`` and at most each one's free envs; the
    remainder goes by largest fraction, then by order. The caller checks the total fits."""
    caps = [s.free_envs for s in servers]
    counts = [0] * len(servers)
    active = [i for i, c in enumerate(caps) if c > 0]
    remaining = num_envs
    while remaining > 0 and active:
        w = [weight(servers[i]) for i in active]
        total = sum(w)
        if total <= 0.0:
            w, total = [float(caps[i]) for i in active], float(sum(caps[i] for i in active))
        ideal = [remaining * wi / total for wi in w]
        capped = [i for i, x in zip(active, ideal, strict=True) if x >= caps[i] - counts[i]]
        if capped:
            # Fill the servers that cannot take their share, and share the rest again.
            for i in capped:
                remaining -= caps[i] - counts[i]
                counts[i] = caps[i]
            active = [i for i in active if i not in capped]
            continue
        floors = [int(x) for x in ideal]
        for i, f in zip(active, floors, strict=True):
            counts[i] += f
        left = remaining - sum(floors)
        by_fraction = sorted(range(len(active)), key=lambda k: (-(ideal[k] - floors[k]), k))
        for k in by_fraction[:left]:
            counts[active[k]] += 1
        remaining = 0
    return counts


def choose(
    found: Sequence[ServerInfo], servers: object, num_envs: int, endpoint: str
) -> list[tuple[str, int]]:
    """(server id, envs) for each server a vector env of ``num_envs`` uses, in env order; a
    server left with no env is left out. ``found`` is what discovery listed at ``endpoint``."""
    usable = [s for s in found if s.usable]
    if not found:
        raise ServerUnavailable(
            f"servers={servers!r}: no quadzen server behind {endpoint}; discovery found no server's "
            f"liveliness token ({_wire.server_token_key('*')}) there: start servers with "
            f"`quadzen serve --connect {endpoint}`"
        )
    listing = ", ".join(f"{s.id} (protocol v{s.protocol_version}, {s.free_envs} free)" for s in found)
    if not usable:
        raise ServerUnavailable(
            f"servers={servers!r}: the servers behind {endpoint} all speak another protocol version than "
            f"this client (v{_wire.PROTOCOL_VERSION}): {listing}"
        )
    chosen = _selected(usable, found, servers, listing)
    free = sum(s.free_envs for s in chosen)
    if num_envs > free:
        per = ", ".join(f"{s.id}: {s.free_envs}" for s in chosen)
        raise LimitExceeded(
            f"num_envs={num_envs} is more than the {free} envs free on the chosen servers ({per})"
        )
    counts = spread(num_envs, chosen)
    return [(s.id, n) for s, n in zip(chosen, counts, strict=True) if n > 0]


def _selected(
    usable: list[ServerInfo], found: Sequence[ServerInfo], servers: object, listing: str
) -> list[ServerInfo]:
    if isinstance(servers, str):
        if servers != "all":
            raise InvalidArgument(
                f"servers={servers!r}: expected 'all', a number of servers, or a list of server ids"
            )
        return sorted(usable, key=lambda s: s.id)
    if isinstance(servers, bool):
        raise InvalidArgumentType(f"servers must be 'all', an int or a list of ids, got {servers!r}")
    if isinstance(servers, int):
        if not 1 <= servers <= len(usable):
            raise InvalidArgument(
                f"servers={servers}: expected 1 to {len(usable)}, the usable servers found: {listing}"
            )
        # The freest first; the env order follows the ids.
        freest = sorted(usable, key=lambda s: (-weight(s), s.id))[:servers]
        return sorted(freest, key=lambda s: s.id)
    if not isinstance(servers, Sequence) or not all(isinstance(x, str) for x in servers):
        raise InvalidArgumentType(
            f"servers must be 'all', an int or a list of server ids (str), got {type(servers).__name__}"
        )
    if not servers:
        raise InvalidArgument("servers=[]: name at least one server")
    if len(set(servers)) != len(servers):
        raise InvalidArgument(f"servers={list(servers)!r} names a server twice")
    by_id = {s.id: s for s in found}
    chosen = []
    for sid in servers:
        s = by_id.get(sid)
        if s is None:
            raise InvalidArgument(f"servers: no server {sid!r} was found; found: {listing}")
        if not s.usable:
            raise InvalidArgument(
                f"servers: {sid!r} speaks protocol v{s.protocol_version}, this client "
                f"v{_wire.PROTOCOL_VERSION}: it is listed, but envs cannot be made on it"
            )
        chosen.append(s)
    return chosen
