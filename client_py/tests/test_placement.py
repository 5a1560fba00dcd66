"""Where a sharded vector env's envs go (``_placement``), and what ``ShardedHandle`` refuses
before anything is sent."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from quadzen import _placement, _wire
from quadzen._shards import ShardedHandle
from quadzen.errors import InvalidArgument, LimitExceeded, QuadzenError, ServerUnavailable
from quadzen.fleet import ServerInfo


def server(
    sid: str, threads: int = 1, limit: int = 1000, used: int = 0, version: int | None = None
) -> ServerInfo:
    return ServerInfo(
        id=sid,
        host="h",
        threads=threads,
        env_limit=limit,
        envs_in_use=used,
        handles=0,
        protocol_version=_wire.PROTOCOL_VERSION if version is None else version,
        server_version="0",
        build_id="b",
    )


fleets = st.lists(
    st.builds(
        server,
        sid=st.text("abc", min_size=1, max_size=4),
        threads=st.integers(1, 64),
        limit=st.integers(0, 5000),
        used=st.integers(0, 5000),
    ),
    min_size=1,
    max_size=16,
    unique_by=lambda s: s.id,
)


@given(fleets, st.integers(1, 20000))
def test_spread_places_every_env_within_each_servers_free_envs(found: list[ServerInfo], n: int) -> None:
    free = sum(s.free_envs for s in found)
    counts = _placement.spread(min(n, free), found)
    assert sum(counts) == min(n, free)
    assert all(0 <= c <= s.free_envs for c, s in zip(counts, found, strict=True))


@given(st.lists(st.integers(1, 32), min_size=1, max_size=16), st.integers(1, 4096))
def test_empty_servers_share_in_proportion_to_threads_within_one_env(threads: list[int], n: int) -> None:
    found = [server(f"s{i}", t, limit=10**6) for i, t in enumerate(threads)]
    counts = _placement.spread(n, found)
    total = sum(threads)
    assert sum(counts) == n
    assert all(abs(c - n * t / total) < 1 for c, t in zip(counts, threads, strict=True)), counts


def test_a_full_server_passes_its_share_on_and_a_busy_one_takes_less() -> None:
    found = [
        server("a", 4, limit=100, used=90),
        server("b", 4, limit=100),
        server("c", 4, limit=100, used=50),
    ]
    # a has 10 free envs and so 0.4 free threads, c has 2: shares 0.4 : 4 : 2.
    assert _placement.spread(64, found) == [4, 40, 20]
    assert _placement.spread(160, found) == [10, 100, 50]


def test_choose_names_what_is_wrong() -> None:
    found = [server("a", 2), server("b", 1), server("old", 8, version=_wire.PROTOCOL_VERSION - 1)]
    assert _placement.choose(found, "all", 9, "tcp/r:7447") == [("a", 6), ("b", 3)]
    assert _placement.choose(found, 1, 9, "tcp/r:7447") == [("a", 9)]
    assert _placement.choose(found, ["b", "a"], 9, "tcp/r:7447") == [("b", 3), ("a", 6)]
    # Fewer envs than servers: a server left with none is left out.
    assert _placement.choose(found, "all", 1, "tcp/r:7447") == [("a", 1)]
    v = _wire.PROTOCOL_VERSION
    with pytest.raises(InvalidArgument, match=rf"no server 'x' .*found: a \(protocol v{v}, 1000 free\), b"):
        _placement.choose(found, ["a", "x"], 9, "tcp/r:7447")
    with pytest.raises(InvalidArgument, match=rf"'old' speaks protocol v{v - 1}, this client v{v}"):
        _placement.choose(found, ["old"], 9, "tcp/r:7447")
    with pytest.raises(
        LimitExceeded, match=r"num_envs=2001 is more than the 2000 envs free .*a: 1000, b: 1000"
    ):
        _placement.choose(found, "all", 2001, "tcp/r:7447")
    with pytest.raises(ServerUnavailable, match=r"no quadzen server behind tcp/r:7447"):
        _placement.choose([], "all", 9, "tcp/r:7447")
    with pytest.raises(ServerUnavailable, match=r"all speak another protocol version .*old"):
        _placement.choose(found[2:], "all", 9, "tcp/r:7447")
    for bad, message in [
        (0, r"servers=0: expected 1 to 2"),
        (True, r"servers must be 'all'"),
        ("every", r"servers='every'"),
        ([], r"name at least one"),
        (["a", "a"], r"names a server twice"),
        ([1], r"list of server ids"),
    ]:
        with pytest.raises((InvalidArgument, TypeError), match=message):
            _placement.choose(found, bad, 9, "tcp/r:7447")


@dataclasses.dataclass
class FakeShard:
    """What ``ShardedHandle`` needs of an ``EnvHandle``."""

    spec: Any
    server_id: str
    first_env: int
    num_envs: int
    closed: bool = False

    @property
    def env_indices(self) -> range:
        return range(self.first_env, self.first_env + self.num_envs)

    def close(self) -> None:
        self.closed = True


def spec(**changes: Any) -> _wire.MakeReply:
    space = _wire.SpaceSpec(
        shape=[35],
        dtype="float32",
        low=np.zeros(35, np.float32),
        high=np.ones(35, np.float32),
        names=["x"] * 35,
    )
    base = _wire.MakeReply(
        handle=1,
        num_envs=1,
        observation=space,
        action=space,
        privileged_names=[],
        control_dt=0.02,
        max_episode_steps=100,
        warmup_steps=10,
        scenario_name="hover",
        action_mode="ctbr",
        autoreset=0,
        viewer_status="",
        warnings=[],
    )
    return dataclasses.replace(base, **changes)


def test_servers_that_would_make_different_envs_are_refused_and_every_shard_closed() -> None:
    made: list[FakeShard] = []
    specs = iter([spec(), spec(handle=7), spec(max_episode_steps=50)])

    def make(**kw: Any) -> FakeShard:
        made.append(FakeShard(next(specs), kw["server_id"], kw["first_env"], kw["num_envs"]))
        return made[-1]

    with pytest.raises(QuadzenError, match=r"'a' and 'c' make different envs .*max_episode_steps"):
        ShardedHandle([("a", 2), ("b", 3), ("c", 1)], seed=None, view_envs=(), viewer="", make=make)
    assert [(s.server_id, s.first_env, s.num_envs) for s in made] == [("a", 0, 2), ("b", 2, 3), ("c", 5, 1)]
    assert all(s.closed for s in made)


def test_each_shard_is_made_with_the_seed_of_its_first_env() -> None:
    seeds: list[int] = []

    def make(**kw: Any) -> FakeShard:
        seeds.append(kw["seed"])
        return FakeShard(spec(), kw["server_id"], kw["first_env"], kw["num_envs"])

    ShardedHandle([("a", 2), ("b", 3)], seed=2**64 - 3, view_envs=(), viewer="", make=make)
    assert seeds == [2**64 - 3, (2**64 - 1) % 2**64]
    seeds.clear()
    ShardedHandle([("a", 2), ("b", 3)], seed=None, view_envs=(), viewer="", make=make)
    assert seeds == [0, 2]
    with pytest.raises(InvalidArgument, match=r"views envs of its first server only \(envs 0..1, on 'a'\)"):
        ShardedHandle([("a", 2), ("b", 3)], seed=None, view_envs=[2], viewer="save=x.rrd", make=make)
