"""Issue 29, item 1, measured (not a test): N viewed envs made at once against a port that
accepts and never reads, each stepped and closed from its own thread; then the server's
threads, a second client's make/step/close cycles for 10 s, and how long SIGTERM takes.

    QUADZEN_SERVER=path/to/quadzen python tests/viewer_hang_measure.py 41
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

import numpy as np
from test_viewer_hang import HungViewer, fly_viewed

import quadzen
from quadzen.env import TrackEnv

from conftest import start_server


def main(n: int) -> None:
    hung = HungViewer()
    s = start_server()
    warm = s.connect()
    TrackEnv("hover", connection=warm).close()
    warm.close()
    before = s.threads()
    attacker = s.connect(timeout=60)
    closes: dict[int, float | str] = {}

    def one(i: int) -> None:
        try:
            env = fly_viewed(attacker, hung.url, steps=200)
            start = time.monotonic()
            env.close()
            closes[i] = time.monotonic() - start
        except quadzen.QuadzenError as e:
            closes[i] = type(e).__name__

    for i in range(n):
        threading.Thread(target=one, args=(i,), daemon=True).start()
    time.sleep(20)
    peak = s.threads()
    ok = busy = other = 0
    end = time.monotonic() + 10
    bystander = None
    while bystander is None and time.monotonic() < end:
        try:
            bystander = s.connect()
        except quadzen.QuadzenError:
            time.sleep(0.5)
    while bystander is not None and time.monotonic() < end:
        try:
            env = TrackEnv("hover", connection=bystander)
            env.reset(seed=0)
            env.step(np.zeros(4, np.float32))
            env.close()
            ok += 1
        except quadzen.ServerBusy:
            busy += 1
        except quadzen.QuadzenError:
            other += 1
    done = [v for v in closes.values() if isinstance(v, float)]
    print(f"threads: {before} before, {peak} 20 s after {n} viewed makes, {s.threads()} 10 s later")
    connected = bystander is not None
    print(f"second client in 10 s: connected {connected}, {ok} ok, {busy} busy, {other} other errors")
    print(f"closes returned: {len(done)}/{n}, slowest {max(done, default=float('nan')):.3f} s")
    start = time.monotonic()
    s.process.send_signal(signal.SIGTERM)
    try:
        s.process.wait(timeout=60)
        print(f"SIGTERM: exited in {time.monotonic() - start:.2f} s")
    except Exception:
        print("SIGTERM: still running after 60 s")
    s.kill()
    hung.close()
    os._exit(0)  # the attacker's threads may still wait on the old server


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 41)
