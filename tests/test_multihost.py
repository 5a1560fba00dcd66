"""Several hosts on one machine (network namespaces, ``tests/netns.py``): a router host, two
server hosts and a client host. Discovery across hosts, a killed client's envs freed, and a
server whose link goes down dropping out of the list (issue 13)."""

from __future__ import annotations

import socket
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

import netns
from netns import Fleet


@pytest.fixture()
def fleet(tmp_path: Path) -> Iterator[Fleet]:
    with netns.network(tmp_path) as f:
        yield f


def report(what: str, seconds: float) -> None:
    print(f"multihost: {what}: {seconds:.3f} s")


DISCOVER = """\
import dataclasses
t0 = time.monotonic()
conn = quadzen.connect(ROUTER, server_id=ARGS["via"])
t1 = time.monotonic()
listed = quadzen.servers(conn)
t2 = time.monotonic()
hello_b = quadzen.connect(ROUTER, server_id=ARGS["other"]).hello
emit(
    connect_s=t1 - t0,
    servers_s=t2 - t1,
    servers=[{**dataclasses.asdict(s), "usable": s.usable, "free_envs": s.free_envs} for s in listed],
    other_hello=str(hello_b),
)
"""


def test_a_client_on_another_host_lists_both_servers_through_the_router(fleet: Fleet) -> None:
    report("setup (namespaces, router, two servers listed)", fleet.timings["setup"])
    report("servers listed from the client host after their start", fleet.timings["servers_listed"])
    out = fleet.run_client(DISCOVER, timeout=20, args={"via": "srv-a", "other": "srv-b"})
    report("connect through the router", out["connect_s"])
    report("quadzen.servers", out["servers_s"])
    listed: dict[str, dict[str, Any]] = {s["id"]: s for s in out["servers"]}
    assert set(listed) == {"srv-a", "srv-b"}, listed
    for s in listed.values():
        assert s["usable"] and s["threads"] >= 1 and s["envs_in_use"] == 0 and s["handles"] == 0, s
        assert s["free_envs"] == s["env_limit"] > 0, s
        # The namespaces share the machine's host name (no UTS namespace).
        assert s["host"] == socket.gethostname(), s
    assert out["other_hello"], out

    # A server that --connects listens nowhere; the only listener is the router's.
    for sid in fleet.servers:
        ss = fleet.exec(fleet.server_ns(sid), ["ss", "-Hltn"])
        assert ss.returncode == 0 and ss.stdout.strip() == "", (sid, ss.stdout)
    ss = fleet.exec(fleet.router_ns, ["ss", "-Hltn"])
    assert [line.split()[3] for line in ss.stdout.splitlines()] == [f"{netns.ROUTER_IP}:{netns.ROUTER_PORT}"]


HOLD_ENVS = """\
import numpy as np
from quadzen.vector import TrackVectorEnv
conn = quadzen.connect(ROUTER)
envs = TrackVectorEnv(ARGS["n"] * len(SERVERS), "hover", connection=conn, servers="all")
assert [len(r) for _, r in envs.placement] == [ARGS["n"]] * len(SERVERS), envs.placement
obs, _ = envs.reset(seed=0)
for _ in range(5):
    obs, reward, terminated, truncated, _ = envs.step(np.zeros(envs.action_space.shape, np.float32))
assert np.isfinite(obs).all() and np.isfinite(reward).all()
emit(ready=True)
time.sleep(120)
"""


def test_the_servers_free_the_envs_of_a_client_killed_on_another_host(fleet: Fleet) -> None:
    n = 4
    watcher = fleet.start_watcher()
    client = fleet.start_client(HOLD_ENVS, args={"n": n}, name="holder")
    client.wait_for(lambda ln: ln.get("ready") is True, 30, "the client's vector env across both servers")

    def each_holds(count: int) -> Any:
        return lambda listed: (
            set(listed) == set(fleet.servers)
            and all(
                s["envs_in_use"] == count and s["handles"] == (1 if count else 0) for s in listed.values()
            )
        )

    watcher.wait_servers(each_holds(n), 10, f"{n} envs in use on each server")
    killed = time.monotonic()
    client.kill()
    client.wait(timeout=5)
    freed, listed = watcher.wait_servers(each_holds(0), 15, "both servers freeing the envs", since=killed)
    report("envs freed on both servers after the client's SIGKILL (<= one watcher poll late)", freed - killed)
    assert freed - killed < 10, listed


def test_a_server_whose_link_goes_down_leaves_the_list_after_its_lease(fleet: Fleet) -> None:
    watcher = fleet.start_watcher(via="srv-a")
    watcher.wait_token("srv-b", alive=True, timeout=20)
    watcher.wait_servers(lambda listed: set(listed) == {"srv-a", "srv-b"}, 10, "both servers listed")

    down = time.monotonic()
    fleet.link_down("srv-b")
    unlisted, _ = watcher.wait_servers(
        lambda listed: set(listed) == {"srv-a"}, 15, "srv-b unlisted", since=down
    )
    gone = watcher.wait_token("srv-b", alive=False, timeout=15, since=down)
    report("srv-b missing from quadzen.servers after its link went down", unlisted - down)
    report(f"srv-b's token dropped by the router (lease {fleet.lease_ms} ms)", gone - down)
    # Zenoh drops the link after the lease the server announced, without a keep-alive: not before
    # (it would be a spurious drop), and not much later.
    assert fleet.lease_ms / 1000 * 0.5 < gone - down < fleet.lease_ms / 1000 + 4, gone - down
    # srv-a, on its own link, still answers through the router.
    watcher.wait_servers(lambda listed: set(listed) == {"srv-a"}, 5, "srv-a still listed", since=gone)
    assert fleet.server_process("srv-b").poll() is None, "srv-b itself keeps running"

    # The cable back in: srv-b, which dropped the router after the router's lease, reconnects.
    up = time.monotonic()
    fleet.link_up("srv-b")
    back = watcher.wait_token("srv-b", alive=True, timeout=20, since=up)
    relisted, _ = watcher.wait_servers(
        lambda listed: set(listed) == {"srv-a", "srv-b"}, 10, "srv-b listed again", since=back
    )
    report("srv-b's token back after its link came up", back - up)
    report("srv-b listed again after its link came up", relisted - up)


IDENTICAL = """\
import numpy as np
from quadzen.vector import TrackVectorEnv
conn = quadzen.connect(ROUTER)
kw = dict(connection=conn, seed=3, overrides={"episode": {"loops": 0.2, "warmup_loops": 0},
          "env": {"randomize": {"mass_scale": [0.8, 1.2], "wind_speed": [0.0, 3.0]}}})
one = TrackVectorEnv(12, "circle", server_id=SERVERS[0], **kw)
many = TrackVectorEnv(12, "circle", servers="all", **kw)
rng = np.random.default_rng(0)
x, y = one.reset(), many.reset()
same = all(np.array_equal(a, b) for a, b in zip(x, y) if isinstance(a, np.ndarray))
ends = 0
for t in range(ARGS["steps"]):
    act = rng.uniform(-1, 1, (12, 4)).astype(np.float32)
    x, y = one.step(act), many.step(act)
    same = same and all(np.array_equal(a, b) for a, b in zip(x[:4], y[:4]))
    same = same and x[4].keys() == y[4].keys() and all(np.array_equal(x[4][k], y[4][k]) for k in x[4])
    ends += int(x[2].sum() + x[3].sum())
emit(same=bool(same), ends=ends, placement=[[s, len(r)] for s, r in many.placement])
"""


def test_a_vector_env_across_two_hosts_is_bit_identical_to_one_host(fleet: Fleet) -> None:
    out = fleet.run_client(IDENTICAL, timeout=60, args={"steps": 200})
    assert out["placement"] == [["srv-a", 6], ["srv-b", 6]], out
    assert out["ends"] >= 12, out  # the autoreset path ran on every env
    assert out["same"], out


LOSE_ONE = """\
import numpy as np
from quadzen.vector import TrackVectorEnv
conn = quadzen.connect(ROUTER, timeout=ARGS["timeout"])
envs = TrackVectorEnv(8, "hover", connection=conn, servers="all")
envs.reset(seed=0)
emit(ready=True, placement=[[s, list(r)] for s, r in envs.placement])
zero = np.zeros((8, 4), np.float32)
try:
    while True:
        sent = time.monotonic()
        envs.step(zero)
        time.sleep(0.01)
except quadzen.ServerLost as e:
    emit(lost=e.server_id, envs=list(e.env_indices), sent=sent, message=str(e))
listed = {s.id: s.envs_in_use for s in quadzen.servers(conn)}
emit(done=True, listed=listed)
"""


def test_a_server_whose_link_goes_down_mid_run_raises_server_lost_naming_it(fleet: Fleet) -> None:
    timeout = 3.0
    client = fleet.start_client(LOSE_ONE, args={"timeout": timeout}, name="loser")
    ready = client.wait_for(lambda ln: ln.get("ready") is True, 30, "the vector env across both servers")
    assert ready["placement"] == [["srv-a", [0, 1, 2, 3]], ["srv-b", [4, 5, 6, 7]]], ready
    time.sleep(0.3)
    down = time.monotonic()
    fleet.link_down("srv-b")
    lost = client.wait_for(lambda ln: "lost" in ln, timeout + 10, "ServerLost")
    report("ServerLost raised after srv-b's link went down", lost["t"] - down)
    assert lost["lost"] == "srv-b" and lost["envs"] == [4, 5, 6, 7], lost
    assert "envs 4..7" in lost["message"] and "srv-a (envs 0..3)" in lost["message"], lost
    # Within the timeout of the step that met the dead link.
    assert lost["t"] - max(down, lost["sent"]) < timeout + 1.0, lost
    done = client.result(timeout=15)
    # The surviving shard was closed cleanly; srv-b is no longer listed.
    assert done["listed"] == {"srv-a": 0}, done
