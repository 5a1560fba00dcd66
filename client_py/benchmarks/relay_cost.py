"""What a forked child pays for its relay (docs/embedded.md): the time to its first env, and a
step through the relay beside a step of the parent's own connection, in one run.

    QUADZEN_SERVER=... python client_py/benchmarks/relay_cost.py [--steps 500]
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import time

import numpy as np

import quadzen
from quadzen.env import TrackEnv


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--steps", type=int, default=500)
    args = parser.parse_args()
    binary = os.environ.get("QUADZEN_SERVER") or quadzen.find_server_binary()
    if binary is None:
        sys.exit("no quadzen binary: set QUADZEN_SERVER or run `make build`")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        endpoint = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    server = subprocess.Popen(
        [binary, "serve", "--listen", endpoint, "--id", "bench"], stderr=subprocess.DEVNULL
    )
    try:
        time.sleep(2.5)  # its start-up check for a duplicate id takes 1.5 s
        zero = np.zeros(4, np.float32)

        def steps_per_call(env: TrackEnv) -> float:
            env.reset(seed=0)
            start = time.perf_counter()
            for _ in range(args.steps):
                env.step(zero)
            return (time.perf_counter() - start) / args.steps

        parent = TrackEnv("hover", endpoint=endpoint, server_id="bench")
        direct = steps_per_call(parent)
        r, w = os.pipe()
        pid = os.fork()
        if pid == 0:
            start = time.perf_counter()
            child = TrackEnv("hover", endpoint=endpoint, server_id="bench")
            made = time.perf_counter() - start
            os.write(w, f"{made} {steps_per_call(child)}".encode())
            os._exit(0)
        os.waitpid(pid, 0)
        made, relayed = map(float, os.read(r, 100).split())
        print(f"first env in a forked child: {made:.2f} s (starts its relay)")
        print(f"step, parent's own connection: {1e6 * direct:6.0f} us")
        print(f"step, through the relay:       {1e6 * relayed:6.0f} us   ({relayed / direct:.2f} x)")
        parent.close()
    finally:
        server.terminate()
        server.wait(timeout=10)


if __name__ == "__main__":
    main()
