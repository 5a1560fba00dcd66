"""One vector env over several servers behind a router (issue 13 §3, §5): placement, bit-identity
with one server in every autoreset mode, the errors of a bad ``servers=``, and the faults."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Iterator
from typing import Any

import gymnasium
import numpy as np
import numpy.typing as npt
import pytest
import zenoh
from gymnasium.vector import AutoresetMode

import quadzen
from quadzen import _wire
from quadzen.vector import TrackVectorEnv

from conftest import Server, behind

# Episodes of 60 steps, so that every env ends (and autoresets) a few times in a test.
SHORT = {
    "episode": {"loops": 0.2, "warmup_loops": 0},
    "env": {"randomize": {"mass_scale": [0.8, 1.2], "wind_speed": [0.0, 3.0]}},
}
STEPS = 300


@pytest.fixture()
def fleet(router: str) -> Iterator[tuple[str, list[Server]]]:
    servers = [behind(router, "shard-a", "--threads", "1"), behind(router, "shard-b", "--threads", "3")]
    try:
        yield router, servers
    finally:
        for s in servers:
            s.kill()


def _arrays(info: dict[str, Any], prefix: str = "") -> dict[str, npt.NDArray[Any]]:
    """``info``'s arrays as copies, SAME_STEP's ``final_info`` flattened into ``final_info.<key>``."""
    out: dict[str, npt.NDArray[Any]] = {}
    for k, v in info.items():
        if isinstance(v, dict):
            out.update(_arrays(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = np.array(v)
    return out


def rollout(envs: TrackVectorEnv, steps: int, seed: int) -> list[dict[str, npt.NDArray[Any]]]:
    """Every array a run returns, step by step, from actions that depend on the step only: it
    starts from the make's seed, resets every env with ``seed`` a third of the way, and some
    envs (across the shards' boundary) two thirds of the way."""
    rng = np.random.default_rng(seed)
    obs, info = envs.reset()
    out = [{"obs": np.array(obs), **_arrays(info)}]
    for t in range(steps):
        actions = rng.uniform(-1, 1, size=(envs.num_envs, 4)).astype(np.float32)
        if t in (steps // 3, 2 * steps // 3):
            if t == steps // 3:
                obs, info = envs.reset(seed=seed)
            else:
                obs, info = envs.reset(options={"reset_mask": np.arange(envs.num_envs) % 3 == 0})
            out.append({"obs": np.array(obs), **_arrays(info)})
        obs, rew, term, trunc, info = envs.step(actions)
        out.append(
            {
                "obs": np.array(obs),
                "rew": np.array(rew),
                "term": np.array(term),
                "trunc": np.array(trunc),
                **_arrays(info),
            }
        )
        if envs.autoreset_mode == AutoresetMode.DISABLED and (term | trunc).any():
            obs, info = envs.reset(options={"reset_mask": term | trunc})
            out.append({"obs": np.array(obs), **_arrays(info)})
    return out


@pytest.mark.parametrize("mode", list(AutoresetMode), ids=lambda m: m.name.lower())
def test_a_run_over_two_servers_is_bit_identical_to_the_same_run_on_one(
    fleet: tuple[str, list[Server]], mode: AutoresetMode
) -> None:
    router, _ = fleet
    conn = quadzen.connect(router)
    assert conn.server_id is None  # two servers, none named "local"
    try:
        kw: dict[str, Any] = {"overrides": SHORT, "autoreset_mode": mode, "connection": conn, "seed": 11}
        one = TrackVectorEnv(10, "circle", server_id="shard-b", **kw)
        many = TrackVectorEnv(10, "circle", servers="all", **kw)
        assert [(sid, list(r)) for sid, r in many.placement] == [
            ("shard-a", [0, 1, 2]),
            ("shard-b", list(range(3, 10))),
        ]
        a, b = rollout(one, STEPS, seed=7), rollout(many, STEPS, seed=7)
        one.close()
        many.close()
    finally:
        conn.close()
    ended = sum(int(s.get("term", np.zeros(1)).sum() + s.get("trunc", np.zeros(1)).sum()) for s in a)
    assert ended >= 10, f"only {ended} episode ends in {STEPS} steps: the autoreset path went untested"
    assert len(a) == len(b)
    for t, (x, y) in enumerate(zip(a, b, strict=True)):
        assert x.keys() == y.keys(), t
        for k in x:
            assert x[k].dtype == y[k].dtype and np.array_equal(x[k], y[k], equal_nan=True), (t, k, x[k], y[k])


def test_envs_go_in_proportion_to_free_threads_and_servers_picks_which(
    fleet: tuple[str, list[Server]],
) -> None:
    router, _ = fleet
    conn = quadzen.connect(router)
    try:
        # As a user makes it: gymnasium passes servers= through to the vector env.
        envs = gymnasium.make_vec(
            "quadzen/Track-v0",
            num_envs=8,
            vectorization_mode="vector_entry_point",
            scenario="hover",
            connection=conn,
            servers="all",
        ).unwrapped
        assert isinstance(envs, TrackVectorEnv)
        assert [(s, len(r)) for s, r in envs.placement] == [("shard-a", 2), ("shard-b", 6)]
        listed = {s.id: s.envs_in_use for s in quadzen.servers(conn)}
        assert listed == {"shard-a": 2, "shard-b": 6}
        # One server, the freest: b has 3 threads, 6 of its envs taken of 16384.
        one = TrackVectorEnv(4, "hover", connection=conn, servers=1)
        assert [s for s, _ in one.placement] == ["shard-b"]
        listed_order = TrackVectorEnv(4, "hover", connection=conn, servers=["shard-b", "shard-a"])
        assert [s for s, _ in listed_order.placement] == ["shard-b", "shard-a"]
        obs, _ = listed_order.reset(seed=1)
        assert obs.shape == (4, 35) and not obs.flags.writeable
        for e in (envs, one, listed_order):
            e.close()
        assert {s.id: s.envs_in_use for s in quadzen.servers(conn)} == {"shard-a": 0, "shard-b": 0}
    finally:
        conn.close()


def test_a_bad_servers_argument_names_the_problem_and_makes_nothing(fleet: tuple[str, list[Server]]) -> None:
    router, _ = fleet
    conn = quadzen.connect(router)
    try:
        with pytest.raises(quadzen.InvalidArgument, match=r"no server 'shard-x'.*found: shard-a .*shard-b"):
            TrackVectorEnv(4, "hover", connection=conn, servers=["shard-a", "shard-x"])
        with pytest.raises(quadzen.InvalidArgument, match=r"servers=3: expected 1 to 2"):
            TrackVectorEnv(4, "hover", connection=conn, servers=3)
        with pytest.raises(quadzen.InvalidArgument, match=r"servers='some'"):
            TrackVectorEnv(4, "hover", connection=conn, servers="some")
        with pytest.raises(quadzen.InvalidArgument, match=r"names a server twice"):
            TrackVectorEnv(4, "hover", connection=conn, servers=["shard-a", "shard-a"])
        with pytest.raises(quadzen.InvalidArgument, match=r"server_id='shard-a' and servers="):
            TrackVectorEnv(4, "hover", connection=conn, servers="all", server_id="shard-a")
        with pytest.raises(
            quadzen.LimitExceeded, match=r"num_envs=40000 is more than the 32768 envs free.*shard-a: 16384"
        ):
            TrackVectorEnv(40000, "hover", connection=conn, servers="all")
        with pytest.raises(quadzen.InvalidArgument, match=r"views envs of its first server only"):
            TrackVectorEnv(8, "hover", connection=conn, servers="all", rerun="save=x.rrd", render_envs=[5])
        # A connection naming no server makes no env without servers= or server_id=.
        with pytest.raises(quadzen.InvalidArgument, match=r"several quadzen servers .*shard-a, shard-b"):
            TrackVectorEnv(4, "hover", connection=conn)
        assert {s.id: s.envs_in_use for s in quadzen.servers(conn)} == {"shard-a": 0, "shard-b": 0}
    finally:
        conn.close()


def test_a_fleet_with_no_server_says_which_endpoint_was_asked(router: str) -> None:
    with pytest.raises(quadzen.ServerUnavailable, match=rf"no quadzen server at {router}.*liveliness token"):
        quadzen.connect(router, timeout=1.0)
    with pytest.raises(quadzen.ServerUnavailable, match=rf"no quadzen server (at|behind) {router}"):
        TrackVectorEnv(4, "hover", endpoint=router, servers="all", timeout=1.0)


def test_a_server_of_another_protocol_is_listed_but_never_sharded_onto(
    fleet: tuple[str, list[Server]],
) -> None:
    router, _ = fleet
    cfg = {
        "mode": "client",
        "connect": {"endpoints": [router]},
        "scouting": {"multicast": {"enabled": False}},
    }
    old = zenoh.open(zenoh.Config.from_json5(json.dumps(cfg)))
    key = _wire.server_token_key("shard-old")
    info = {
        "id": "shard-old",
        "host": "h",
        "threads": 64,
        "env_limit": 16384,
        "envs_in_use": 0,
        "handles": 0,
        "protocol_version": _wire.PROTOCOL_VERSION - 1,
        "server_version": "0.0.9",
        "build_id": "old",
    }
    token = old.liveliness().declare_token(key)
    queryable = old.declare_queryable(key, lambda q: q.reply(key, json.dumps(info).encode()))
    conn = quadzen.connect(router)
    try:
        listed = {s.id: s for s in quadzen.servers(conn)}
        assert not listed["shard-old"].usable and listed["shard-a"].usable
        envs = TrackVectorEnv(6, "hover", connection=conn, servers="all")
        assert {s for s, _ in envs.placement} == {"shard-a", "shard-b"}
        envs.close()
        v = _wire.PROTOCOL_VERSION
        with pytest.raises(
            quadzen.InvalidArgument, match=rf"'shard-old' speaks protocol v{v - 1}, this client v{v}"
        ):
            TrackVectorEnv(6, "hover", connection=conn, servers=["shard-a", "shard-old"])
    finally:
        conn.close()
        queryable.undeclare()
        token.undeclare()
        old.close()


def test_a_killed_server_raises_server_lost_naming_it_and_its_envs_and_frees_the_rest(
    fleet: tuple[str, list[Server]],
) -> None:
    router, (_, b) = fleet
    conn = quadzen.connect(router, timeout=5.0)
    try:
        envs = TrackVectorEnv(8, "hover", connection=conn, servers="all")
        envs.reset(seed=0)
        envs.step(np.zeros((8, 4), np.float32))
        b.kill()
        sent = time.monotonic()
        with pytest.raises(quadzen.ServerLost) as lost:
            # Until the router has dropped the server, a step may still be routed to it.
            for _ in range(50):
                envs.step(np.zeros((8, 4), np.float32))
        assert time.monotonic() - sent < 5.0 + 1.0
        assert lost.value.server_id == "shard-b" and lost.value.env_indices == range(2, 8)
        assert "shard-b" in str(lost.value) and "envs 2..7" in str(lost.value)
        assert "shard-a (envs 0..1)" in str(lost.value)
        assert {s.id: s.envs_in_use for s in quadzen.servers(conn)} == {"shard-a": 0}
        with pytest.raises(quadzen.QuadzenError, match="closed"):
            envs.step(np.zeros((8, 4), np.float32))
        envs.close()

        # Restarted under its id, the server takes a new make on the same connection.
        restarted = behind(router, "shard-b", "--threads", "3")
        fleet[1][1] = restarted
        deadline = time.monotonic() + 10
        while {s.id for s in quadzen.servers(conn)} != {"shard-a", "shard-b"}:
            assert time.monotonic() < deadline, "the restarted server is not listed"
            time.sleep(0.1)
        again = TrackVectorEnv(8, "hover", connection=conn, servers="all")
        obs, _ = again.reset(seed=0)
        again.step(np.zeros((8, 4), np.float32))
        assert np.isfinite(obs).all()
        again.close()
    finally:
        conn.close()


def test_a_step_one_server_refuses_while_the_others_take_it_asks_for_a_reset(
    fleet: tuple[str, list[Server]],
) -> None:
    """Without autoreset, envs that ended must be reset: if only shard b's have, b refuses the
    step that a carries out, and the env says so until a full reset."""
    router, _ = fleet
    conn = quadzen.connect(router)
    try:
        envs = TrackVectorEnv(
            4,
            "hover",
            connection=conn,
            servers="all",
            autoreset_mode=AutoresetMode.DISABLED,
            overrides={"episode": {"duration": 0.2}},
        )
        assert [len(r) for _, r in envs.placement] == [1, 3]
        envs.reset(seed=0)
        zero = np.zeros((4, 4), np.float32)
        for _ in range(10):
            envs.step(zero)
        envs.reset(options={"reset_mask": np.array([True, False, False, False])})
        trunc = np.zeros(4, bool)
        while not trunc[1:].all():
            _, _, _, trunc, _ = envs.step(zero)
        assert not trunc[0]
        with pytest.raises(quadzen.NeedsReset):
            envs.step(zero)
        with pytest.raises(
            quadzen.QuadzenError, match=r"'shard-b' \(envs 1..3\) refused a request .*reset\(\) every env"
        ):
            envs.step(zero)
        envs.reset(seed=1)
        envs.step(zero)
        # A NaN is refused before anything is sent, so no server steps.
        bad = zero.copy()
        bad[3, 2] = np.nan
        with pytest.raises(quadzen.BadAction, match=r"action of env 3 is not finite.*nothing was stepped"):
            envs.step(bad)
        envs.step(zero)
        envs.close()
    finally:
        conn.close()


def test_step_async_over_shards_returns_what_step_does(fleet: tuple[str, list[Server]]) -> None:
    router, _ = fleet
    conn = quadzen.connect(router)
    try:
        x = TrackVectorEnv(6, "circle", connection=conn, servers="all", overrides=SHORT)
        y = TrackVectorEnv(6, "circle", connection=conn, servers="all", overrides=SHORT)
        x.reset(seed=3)
        y.reset(seed=3)
        rng = np.random.default_rng(0)
        for _ in range(80):
            a = rng.uniform(-1, 1, (6, 4)).astype(np.float32)
            x.step_async(a)
            a_copy = a.copy()
            a[:] = 99.0  # overwritten at once: the step was encoded already
            got = x.step_wait()
            want = y.step(a_copy)
            for g, w in zip(got[:4], want[:4], strict=True):
                assert np.array_equal(g, w)
        x.close()
        y.close()
    finally:
        conn.close()


CLIENT = """
import sys, time, numpy as np, quadzen
from quadzen.vector import TrackVectorEnv
conn = quadzen.connect(sys.argv[1])
envs = TrackVectorEnv(8, "hover", connection=conn, servers="all")
envs.reset(seed=0)
envs.step(np.zeros((8, 4), np.float32))
print(envs._handle.shards[1].spec.handle, flush=True)
time.sleep(60)
"""


def test_two_clients_never_see_each_others_envs_and_a_dead_clients_shards_are_freed(
    fleet: tuple[str, list[Server]],
) -> None:
    router, _ = fleet
    other = subprocess.Popen([sys.executable, "-c", CLIENT, router], stdout=subprocess.PIPE)
    conn = quadzen.connect(router)
    try:
        assert other.stdout is not None
        theirs = int(other.stdout.readline())
        assert {s.id: s.envs_in_use for s in quadzen.servers(conn)} == {"shard-a": 2, "shard-b": 6}
        # Handles are capabilities: ours are not theirs, and counting ids finds none of them.
        mine = TrackVectorEnv(8, "circle", connection=conn, servers="all", overrides=SHORT)
        assert all(h.spec.handle != theirs for h in mine._handle.shards)
        for guess in range(1, 20):
            with pytest.raises(quadzen.UnknownHandle):
                conn.link("shard-b").request("step", _wire.encode_step(guess, np.zeros((6, 4), np.float32)))
        beside = rollout(mine, 40, seed=5)
        mine.close()
        other.kill()
        other.wait()
        deadline = time.monotonic() + 15
        while {s.id: s.envs_in_use for s in quadzen.servers(conn)} != {"shard-a": 0, "shard-b": 0}:
            assert time.monotonic() < deadline, "a dead client's shards stay on the servers"
            time.sleep(0.2)
        # Alone on the fleet, the same run gives the same numbers.
        alone = TrackVectorEnv(8, "circle", connection=conn, servers="all", overrides=SHORT)
        for x, y in zip(beside, rollout(alone, 40, seed=5), strict=True):
            assert all(np.array_equal(x[k], y[k]) for k in x)
        alone.close()
    finally:
        other.kill()
        conn.close()
