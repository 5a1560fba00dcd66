"""PufferLib's vector backends over quadzen and over envs that are not quadzen: whose is the
slowdown of ``pufferlib.vector.Multiprocessing`` on a small machine?

Three envs, each wrapped in ``pufferlib.emulation.GymnasiumPufferEnv`` as a user would:

- ``trivial``: a numpy-only env of quadzen's spaces (35 floats in, 4 out), no I/O at all;
- ``echo``: the same env, but each step is a round trip over a pipe to a process of its own
  that answers at once (a blocking call to another process, as quadzen's step is, without
  Zenoh, the relay or the simulator);
- ``quadzen``: ``quadzen/Track-v0`` on ``hover``, on the server at ``$QUADZEN_ENDPOINT``.

Each runs with 2 envs under ``Serial`` and ``Multiprocessing`` (``mp2``: 2 workers of one env
each, forked as PufferLib does by default or spawned; ``mp1``: one worker of both), for
``--seconds`` of steps with small random actions, reporting steps/s of the vector env (one step
= every env stepped once) and the CPU seconds per second its processes (and ``--server-pid``)
used.

Run in a venv with pufferlib-core 3.0.23 and the client:
``python client_py/benchmarks/pufferlib_vector.py --seconds 5``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import time
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import pufferlib.emulation
import pufferlib.vector

OBS, ACT = 35, 4


class Trivial(gymnasium.Env[np.ndarray, np.ndarray]):
    """quadzen's spaces, a 500-step episode, no I/O."""

    observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (OBS,), np.float32)
    action_space = gymnasium.spaces.Box(-1.0, 1.0, (ACT,), np.float32)

    def __init__(self) -> None:
        self._obs = np.zeros(OBS, np.float32)
        self._t = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._t = 0
        return self._obs.copy(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        self._t += 1
        self._obs[:ACT] = action
        return self._obs.copy(), 0.0, False, self._t >= 500, {}


def _echo_server(conn: Connection) -> None:
    while True:
        msg = conn.recv_bytes()
        if not msg:
            return
        conn.send_bytes(msg)


class Echo(Trivial):
    """``Trivial`` whose step waits for another process to answer, as a remote call does."""

    def __init__(self) -> None:
        super().__init__()
        ctx = multiprocessing.get_context("spawn")
        self._conn, theirs = ctx.Pipe()
        self._server = ctx.Process(target=_echo_server, args=(theirs,), daemon=True)
        self._server.start()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        self._conn.send_bytes(np.asarray(action, np.float32).tobytes())
        self._conn.recv_bytes()
        return super().step(action)

    def close(self) -> None:
        self._conn.send_bytes(b"")
        self._server.join(5)


def _quadzen() -> gymnasium.Env[Any, Any]:
    import quadzen  # noqa: F401  (registers the id)

    return gymnasium.make("quadzen/Track-v0", scenario="hover", endpoint=os.environ["QUADZEN_ENDPOINT"])


def make_trivial(buf: Any = None, seed: int = 0) -> pufferlib.emulation.GymnasiumPufferEnv:
    return pufferlib.emulation.GymnasiumPufferEnv(env_creator=Trivial, buf=buf, seed=seed)


def make_echo(buf: Any = None, seed: int = 0) -> pufferlib.emulation.GymnasiumPufferEnv:
    return pufferlib.emulation.GymnasiumPufferEnv(env_creator=Echo, buf=buf, seed=seed)


def make_quadzen(buf: Any = None, seed: int = 0) -> pufferlib.emulation.GymnasiumPufferEnv:
    return pufferlib.emulation.GymnasiumPufferEnv(env_creator=_quadzen, buf=buf, seed=seed)


MAKERS = {"trivial": make_trivial, "echo": make_echo, "quadzen": make_quadzen}


def _stat(pid: int) -> list[str]:
    """``/proc/<pid>/stat`` after the command name ([] if the process is gone)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return []


def _descendants(root: int) -> set[int]:
    parents: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit() and (fields := _stat(int(entry))):
            parents[int(entry)] = int(fields[1])
    found, frontier = set(), {root}
    while frontier:
        frontier = {pid for pid, ppid in parents.items() if ppid in frontier} - found
        found |= frontier
    return found


def _cpu(extra: list[int]) -> float:
    """CPU seconds used so far by this process, its live descendants (PufferLib's workers,
    their relays and echo processes) and ``extra`` (the server)."""
    tick = os.sysconf("SC_CLK_TCK")
    total = 0.0
    for pid in {os.getpid(), *_descendants(os.getpid()), *extra}:
        if fields := _stat(pid):
            total += (int(fields[11]) + int(fields[12])) / tick
    return total


def measure(env: str, backend: str, seconds: float, extra: list[int]) -> dict[str, Any]:
    kwargs: dict[str, Any] = {"backend": pufferlib.vector.Serial}
    if backend.startswith("mp"):
        # "mp2-fork": 2 workers of one env each, forked; "mp1-fork": one worker of both envs.
        kwargs = {"backend": pufferlib.vector.Multiprocessing, "num_workers": int(backend[2])}
    venv = pufferlib.vector.make(MAKERS[env], num_envs=2, **kwargs)
    try:
        venv.reset(seed=0)
        rng = np.random.default_rng(0)
        actions = rng.uniform(-0.1, 0.1, (256, 2, ACT)).astype(np.float32)
        for k in range(20):  # warm-up
            venv.step(actions[k % 256])
        steps, cpu0, t0 = 0, _cpu(extra), time.perf_counter()
        while (elapsed := time.perf_counter() - t0) < seconds:
            venv.step(actions[steps % 256])
            steps += 1
        cpu = _cpu(extra) - cpu0
    finally:
        venv.close()
    return {"env": env, "backend": backend, "steps_per_s": steps / elapsed, "cpu_per_wall_s": cpu / elapsed}


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--envs", nargs="+", default=list(MAKERS), choices=list(MAKERS))
    parser.add_argument("--backends", nargs="+", default=["serial", "mp2-fork", "mp2-spawn", "mp1-fork"])
    parser.add_argument("--server-pid", type=int, action="append", default=[], help="count its CPU too")
    args = parser.parse_args()
    for backend in args.backends:
        multiprocessing.set_start_method("spawn" if backend.endswith("spawn") else "fork", force=True)
        for env in args.envs:
            print(json.dumps(measure(env, backend, args.seconds, args.server_pid)), flush=True)


if __name__ == "__main__":
    main()
