"""Sixteen servers behind one router on loopback (issue 13 §7): one vector env of 16 x 32 envs
over all of them, bit-identical to the same run on one server. The latency curve over the
number of servers is a benchmark (``client_py/benchmarks/fleet.py``), not a test."""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

import quadzen
from quadzen.vector import TrackVectorEnv

from conftest import Server, behind

K, PER = 16, 32
SHORT = {"episode": {"loops": 0.2, "warmup_loops": 0}, "env": {"randomize": {"mass_scale": [0.8, 1.2]}}}


def test_a_vector_env_over_sixteen_servers_steps_as_one_server_does(router: str) -> None:
    ids = [f"scale-{i:02d}" for i in range(K)]
    with ThreadPoolExecutor(max_workers=8) as pool:
        servers: list[Server] = list(pool.map(lambda sid: behind(router, sid, "--threads", "1"), ids))
    conn = quadzen.connect(router)
    try:
        started = time.monotonic()
        while len(listed := quadzen.servers(conn)) < K:
            assert time.monotonic() - started < 20, f"only {[s.id for s in listed]} listed"
        kw: dict[str, Any] = {
            "connection": conn,
            "seed": 5,
            "overrides": SHORT,
            "autoreset_mode": AutoresetMode.SAME_STEP,
        }
        one = TrackVectorEnv(K * PER, "circle", server_id=ids[0], **kw)
        many = TrackVectorEnv(K * PER, "circle", servers="all", **kw)
        # Equal threads, and `one`'s envs in use on the first server only: about 32 each.
        counts = {sid: len(r) for sid, r in many.placement}
        assert set(counts) == set(ids) and sum(counts.values()) == K * PER, counts
        assert counts[ids[0]] <= min(counts[s] for s in ids[1:]) and max(counts.values()) <= PER + 2, counts
        x, y = one.reset(), many.reset()
        assert np.array_equal(x[0], y[0])
        rng = np.random.default_rng(1)
        ends = 0
        for _ in range(60):
            a = rng.uniform(-1, 1, (K * PER, 4)).astype(np.float32)
            sx, sy = one.step(a), many.step(a)
            for u, v in zip(sx[:4], sy[:4], strict=True):
                assert np.array_equal(u, v)
            assert sx[4].keys() == sy[4].keys()
            assert all(np.array_equal(sx[4][k], sy[4][k]) for k in sx[4] if k != "final_info")
            fx, fy = sx[4]["final_info"], sy[4]["final_info"]  # SAME_STEP's ended episodes
            assert fx.keys() == fy.keys() and all(np.array_equal(fx[k], fy[k]) for k in fx)
            ends += int(sx[2].sum() + sx[3].sum())
        assert ends >= K * PER, ends  # every env ended at least once: the autoreset path ran
        one.close()
        many.close()
        assert all(s.envs_in_use == 0 for s in quadzen.servers(conn))
    finally:
        conn.close()
        for s in servers:
            s.kill()
