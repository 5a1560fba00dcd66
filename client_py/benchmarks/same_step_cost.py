"""What SAME_STEP's client-side reset costs: vector-env steps per second under

- ``server``: the server's own same-step autoreset, through ``EnvHandle`` (what the vector env
  did before it reported ``final_info``; its info lost the ended episode's t, e_p and crash);
- ``same_step``: ``TrackVectorEnv(autoreset_mode=SAME_STEP)``, which steps a server that does not
  autoreset and resets the ended envs in a second request, in the same step;
- ``next_step``: ``TrackVectorEnv``'s default, for reference;

for N envs on ``train_random`` (its own episodes, ~1400 steps) and on ``train_random`` cut to
0.5 s episodes (every env ends every 28 steps, so at N >= 28 nearly every step has an ending).
Zero actions; every loop is bounded in time. The rounds alternate the three, and the table
gives each one's best round.

    QUADZEN_ENDPOINT=tcp/127.0.0.1:PORT python client_py/benchmarks/same_step_cost.py

against a server already running there (``quadzen serve --listen tcp/127.0.0.1:PORT``).
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

import quadzen
from quadzen._handle import EnvHandle
from quadzen.vector import TrackVectorEnv

SHORT = {"episode": {"duration": 0.5, "warmup": 0.0}}


def rate(step: Callable[[], Any], seconds: float) -> float:
    for _ in range(30):
        step()
    n, t0 = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - t0) < seconds:
        step()
        n += 1
    return n / elapsed


def steppers(conn: quadzen.Connection, n: int, overrides: dict[str, Any]) -> dict[str, Callable[[], Any]]:
    zeros = np.zeros((n, 4), np.float32)
    handle = EnvHandle(
        num_envs=n,
        scenario="train_random",
        overrides=overrides,
        action_mode=None,
        seed=0,
        autoreset="same_step",
        connection=conn,
        endpoint=None,
        server_id=None,
        timeout=30.0,
    )
    handle.reset()
    out: dict[str, Callable[[], Any]] = {"server": lambda: handle.step(zeros)}
    for name, mode in (("same_step", AutoresetMode.SAME_STEP), ("next_step", AutoresetMode.NEXT_STEP)):
        envs = TrackVectorEnv(
            n, "train_random", overrides=overrides, seed=0, connection=conn, autoreset_mode=mode, timeout=30.0
        )
        envs.reset(seed=0)
        out[name] = lambda envs=envs: envs.step(zeros)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--num-envs", type=int, nargs="+", default=[16, 256, 1024])
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    conn = quadzen.connect(os.environ["QUADZEN_ENDPOINT"], timeout=30.0)
    print("| episodes | N | server (steps/s) | same_step | next_step | same_step / server |")
    print("|---|---|---|---|---|---|")
    for label, overrides in (("train_random", {}), ("0.5 s", SHORT)):
        for n in args.num_envs:
            run = steppers(conn, n, overrides)
            best = dict.fromkeys(run, 0.0)
            for _ in range(args.rounds):
                for name, step in run.items():
                    best[name] = max(best[name], rate(step, args.seconds))
            s, c, x = best["server"], best["same_step"], best["next_step"]
            print(f"| {label} | {n} | {s:.0f} | {c:.0f} | {x:.0f} | {c / s:.2f} |", flush=True)
    conn.close()


if __name__ == "__main__":
    main()
