"""Frames per second of ``render_mode="rgb_array"`` through the real server, beside a plain
step in the same run so the figure can be read as a ratio on a shared machine.

    QUADZEN_SERVER=... python client_py/benchmarks/render_fps.py [--frames 300] [--size 480]

It starts its own server on a free loopback port, flies the circle with zero residuals, and
times, interleaved in rounds: ``env.step`` alone (the baseline), ``env.render()`` alone
(chase and fixed cameras), and a RecordVideo-style ``step`` + ``render``. It prints the
median rate of each over the rounds.
"""

from __future__ import annotations

import argparse
import os
import socket
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

import quadzen
from quadzen.env import TrackEnv


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def rate(fn: Callable[[], object], n: int) -> float:
    start = time.perf_counter()
    for _ in range(n):
        fn()
    return n / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--frames", type=int, default=300, help="calls per measurement")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--size", type=int, default=480)
    args = parser.parse_args()
    binary = os.environ.get("QUADZEN_SERVER") or quadzen.find_server_binary()
    if binary is None or not Path(binary).is_file():
        sys.exit("no quadzen binary: set QUADZEN_SERVER or run `make build`")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    server = subprocess.Popen(
        [binary, "serve", "--listen", endpoint, "--id", "bench"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 20
        while True:
            try:
                conn = quadzen.connect(endpoint, server_id="bench")
                break
            except quadzen.ServerUnavailable:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        zero = np.zeros(4, np.float32)
        envs = {
            cam: TrackEnv(
                "circle",
                connection=conn,
                render_mode="rgb_array",
                width=args.size,
                height=args.size,
                camera=cam,
            )
            for cam in ("chase", "fixed")
        }
        for env in envs.values():
            env.reset(seed=0)
            for _ in range(200):  # a trail to draw
                env.step(zero)
        chase, fixed = envs["chase"], envs["fixed"]

        def step_and_render() -> None:
            _, _, terminated, truncated, _ = chase.step(zero)
            chase.render()
            if terminated or truncated:
                chase.reset(seed=0)

        def step() -> None:
            _, _, terminated, truncated, _ = fixed.step(zero)
            if terminated or truncated:
                fixed.reset(seed=0)

        cases: dict[str, Callable[[], object]] = {
            "step (baseline)": step,
            f"render chase {args.size}x{args.size}": chase.render,
            f"render fixed {args.size}x{args.size}": fixed.render,
            "step + render chase": step_and_render,
        }
        rates: dict[str, list[float]] = {name: [] for name in cases}
        for _ in range(args.rounds):
            for name, fn in cases.items():
                rates[name].append(rate(fn, args.frames))
        base = statistics.median(rates["step (baseline)"])
        print(f"{args.rounds} rounds of {args.frames} calls, medians (one client, one server, loopback):")
        for name, values in rates.items():
            r = statistics.median(values)
            print(f"  {name:<26} {r:8.0f} /s   {r / base:5.2f} x the step rate")
        for env in envs.values():
            env.close()
        conn.close()
    finally:
        server.terminate()
        server.wait(timeout=10)


if __name__ == "__main__":
    main()
