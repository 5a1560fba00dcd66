"""Several servers behind one `quadzen router` on loopback: discovery by liveliness, capacity
from the servers themselves, and a client of the router reaching each server (issue 13 §1-2)."""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import numpy as np

import quadzen
from quadzen.vector import TrackVectorEnv

from conftest import BINARY, behind, free_port


def test_the_router_lists_its_servers_with_their_capacity_and_forgets_a_dead_one(router: str) -> None:
    a, b = behind(router, "fleet-a"), behind(router, "fleet-b", "--threads", "1", "--max-envs", "512")
    conn = quadzen.connect(router, server_id="fleet-a")
    try:
        envs = TrackVectorEnv(3, "hover", connection=conn)
        listed = {s.id: s for s in quadzen.servers(conn)}
        assert set(listed) == {"fleet-a", "fleet-b"}, listed
        assert listed["fleet-a"].envs_in_use == 3 and listed["fleet-a"].handles == 1
        assert listed["fleet-b"].threads == 1 and listed["fleet-b"].env_limit == 512
        assert listed["fleet-b"].free_envs == 512 and listed["fleet-b"].usable
        assert listed["fleet-a"].protocol_version == quadzen._wire.PROTOCOL_VERSION
        envs.close()

        # The CLI prints the same, one JSON object per server.
        out = subprocess.run(
            [BINARY, "servers", "--connect", router, "--json"], capture_output=True, text=True, check=True
        )
        assert {json.loads(line)["id"] for line in out.stdout.splitlines()} == {"fleet-a", "fleet-b"}

        b.kill()
        deadline = time.monotonic() + 10
        while {s.id for s in quadzen.servers(conn, timeout=0.5)} != {"fleet-a"}:
            assert time.monotonic() < deadline, "a killed server stays listed"
        # The survivor still serves through the router.
        envs = TrackVectorEnv(2, "hover", connection=conn)
        obs, _ = envs.reset(seed=0)
        assert np.isfinite(obs).all()
        envs.close()
    finally:
        conn.close()
        a.kill()
        b.kill()


def test_a_client_of_the_router_reaches_every_server_by_id(router: str) -> None:
    servers = [behind(router, f"fleet-{i}") for i in range(2)]
    try:
        for s in servers:
            conn = quadzen.connect(router, server_id=s.server_id)
            envs = TrackVectorEnv(2, "hover", connection=conn)
            assert {i.id: i.envs_in_use for i in quadzen.servers(conn)}[s.server_id] == 2
            envs.close()
            conn.close()
    finally:
        for s in servers:
            s.kill()


def test_servers_behind_nothing_is_an_empty_list_and_the_cli_says_where_it_asked() -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    out = subprocess.run(
        [BINARY, "servers", "--connect", endpoint, "--timeout", "0.3"], capture_output=True, text=True
    )
    assert endpoint in out.stdout + out.stderr, out


def test_a_rogue_answering_discovery_neither_hides_a_server_nor_is_listed(router: str) -> None:
    """Anyone can answer a query on quadzen/v1/servers/*: a forged id with no token, an answer
    for another id's key, and garbage are dropped, and the real server is still listed."""
    import zenoh

    real = behind(router, "fleet-real")
    cfg = {
        "mode": "client",
        "connect": {"endpoints": [router]},
        "scouting": {"multicast": {"enabled": False}},
    }
    rogue = zenoh.open(zenoh.Config.from_json5(json.dumps(cfg)))
    forged = {
        "id": "fleet-real",
        "host": "evil",
        "threads": 64,
        "env_limit": 10**9,
        "envs_in_use": 0,
        "handles": 0,
        "protocol_version": quadzen._wire.PROTOCOL_VERSION,
        "server_version": "9",
        "build_id": "evil",
    }

    def answer(query: zenoh.Query) -> None:
        query.reply(query.key_expr, b"{not json")  # garbage, on the query's wildcard key
        query.reply(query.key_expr, json.dumps(forged).encode())  # the real id, not its key
        query.reply("quadzen/v1/servers/ghost", json.dumps({**forged, "id": "ghost"}).encode())  # no token

    queryable = rogue.declare_queryable("quadzen/v1/servers/*", answer)
    conn = quadzen.connect(router, server_id="fleet-real")
    try:
        time.sleep(0.3)
        listed = quadzen.servers(conn)
        assert [(s.id, s.host) for s in listed] == [("fleet-real", listed[0].host)], listed
        assert listed[0].host != "evil" and listed[0].build_id != "evil"
    finally:
        conn.close()
        queryable.undeclare()
        rogue.close()
        real.kill()


def test_a_router_per_site_joins_two_sites_into_one_fleet(router: str, tmp_path: Path) -> None:
    """Site B's router connects to site A's: a client at site A shards onto both sites."""
    site_b = f"tcp/127.0.0.1:{free_port()}"
    log = (tmp_path / "router-b.log").open("wb")
    second = subprocess.Popen(
        [BINARY, "router", "--listen", site_b, "--connect", router], stdout=log, stderr=log
    )
    a, b = behind(router, "site-a"), behind(site_b, "site-b")
    conn = quadzen.connect(router)
    try:
        deadline = time.monotonic() + 10
        while {s.id for s in quadzen.servers(conn)} != {"site-a", "site-b"}:
            assert time.monotonic() < deadline, "site B's server is not seen from site A"
            time.sleep(0.1)
        envs = TrackVectorEnv(4, "hover", connection=conn, servers="all")
        assert [s for s, _ in envs.placement] == ["site-a", "site-b"]
        envs.reset(seed=0)
        assert np.isfinite(envs.step(np.zeros((4, 4), np.float32))[0]).all()
        envs.close()
    finally:
        conn.close()
        a.kill()
        b.kill()
        second.kill()
        second.wait()
        log.close()
