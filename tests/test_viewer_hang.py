"""A viewer that accepts and never reads must not take the server down (issue 29, item 1).

The "viewer" here is a loopback socket that accepts every connection and never reads from it,
so rerun's gRPC stream to it stalls once its flow-control window and the socket buffers are
full. Against it, a viewed env's close returns at once, a client that disconnects is cleaned up,
a bystander client keeps making, stepping and closing envs throughout, the viewer's threads end,
and SIGTERM stops the server within a few seconds while the hung viewer is still connected.
"""

from __future__ import annotations

import signal
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

import quadzen
from quadzen.env import TrackEnv

from conftest import Server, start_server

#: Longest a viewed env's close may take, s (the server never waits on the viewer).
CLOSE_WITHIN = 3.0
#: Longest the server may take to stop on SIGTERM, s.
STOP_WITHIN = 5.0
#: Time for a dropped viewer's threads to end: its write deadline, flush deadline and rerun's
#: connect timeout are a few seconds each (docs/viewer.md, "Viewers that stop reading").
THREADS_SETTLE = 12.0


class HungViewer:
    """A TCP port that accepts every connection and never reads a byte."""

    def __init__(self) -> None:
        self.listener = socket.socket()
        self.listener.bind(("127.0.0.1", 0))
        self.listener.listen(128)
        self.port = int(self.listener.getsockname()[1])
        self.accepted: list[socket.socket] = []
        self._thread = threading.Thread(target=self._accept, daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"connect=rerun+http://127.0.0.1:{self.port}/proxy"

    def _accept(self) -> None:
        while True:
            try:
                conn, _ = self.listener.accept()
            except OSError:
                return
            # Keep a small receive buffer so the stall comes early; never read.
            conn.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
            self.accepted.append(conn)

    def close(self) -> None:
        self.listener.close()
        for c in self.accepted:
            c.close()


@pytest.fixture
def hung() -> Iterator[HungViewer]:
    v = HungViewer()
    yield v
    v.close()


class Bystander:
    """A client that makes, steps and closes envs in a loop, counting what fails."""

    def __init__(self, server: Server) -> None:
        self.conn = server.connect()
        self.cycles = 0
        self.errors: list[str] = []
        self.slowest = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            start = time.monotonic()
            try:
                env = TrackEnv("hover", connection=self.conn)
                env.reset(seed=self.cycles)
                for _ in range(5):
                    env.step(np.zeros(4, np.float32))
                env.close()
                self.cycles += 1
            except quadzen.QuadzenError as e:
                self.errors.append(f"{type(e).__name__}: {e}")
            self.slowest = max(self.slowest, time.monotonic() - start)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=30)
        self.conn.close()


def fly_viewed(conn: quadzen.Connection, viewer: str, steps: int = 300) -> TrackEnv:
    """A viewed env, stepped long enough (with pauses, so the logger flushes) to fill the hung
    viewer's window."""
    env = TrackEnv("circle", connection=conn, rerun=viewer)
    env.reset(seed=1)
    for k in range(steps):
        env.step(np.zeros(4, np.float32))
        if k % 50 == 0:
            time.sleep(0.12)
    return env


def settle_threads(server: Server, limit: int) -> int:
    deadline = time.monotonic() + THREADS_SETTLE
    while server.threads() > limit and time.monotonic() < deadline:
        time.sleep(0.25)
    return server.threads()


def test_a_hung_viewer_blocks_no_close_no_cleanup_no_bystander_and_not_shutdown(hung: HungViewer) -> None:
    server = start_server()
    try:
        warm = server.connect()
        TrackEnv("hover", connection=warm).close()
        warm.close()
        before = server.threads()
        bystander = Bystander(server)

        # 1. Viewed envs closed by their client: each close returns at once.
        attacker = server.connect()
        closes = []
        for _ in range(6):
            env = fly_viewed(attacker, hung.url)
            start = time.monotonic()
            env.close()
            closes.append(time.monotonic() - start)
        assert max(closes) < CLOSE_WITHIN, closes

        # 2. Viewed envs left open by a client that disconnects: the server's cleanup frees them.
        for _ in range(4):
            fly_viewed(attacker, hung.url, steps=100)
        start = time.monotonic()
        attacker.close()
        assert time.monotonic() - start < CLOSE_WITHIN

        peak = server.threads()
        after = settle_threads(server, before + 4)
        bystander_cycles = bystander.cycles
        time.sleep(1.0)
        assert bystander.cycles > bystander_cycles, "the bystander is still being served"
        bystander.stop()
        print(f"threads: {before} before, {peak} at the peak, {after} once settled")
        assert not bystander.errors, bystander.errors[:5]
        assert bystander.cycles >= 10, bystander.cycles
        assert after <= before + 4, (before, peak, after)
        assert len(hung.accepted) >= 10, "the viewed envs really connected to the hung viewer"

        # 3. SIGTERM with a hung viewer still connected to a live, viewed env.
        holder = server.connect()
        fly_viewed(holder, hung.url, steps=100)
        start = time.monotonic()
        server.process.send_signal(signal.SIGTERM)
        server.process.wait(timeout=STOP_WITHIN)
        assert time.monotonic() - start < STOP_WITHIN
        holder.close()
        log = server.log_text()
        assert "rerun viewer" in log and "dropped" in log, log[-3000:]
    finally:
        server.kill()


def test_live_viewer_streams_are_capped_server_wide(hung: HungViewer, tmp_path: Path) -> None:
    server = start_server("--max-viewers", "2")
    try:
        a, b = server.connect(), server.connect()
        first = TrackEnv("hover", connection=a, rerun=hung.url)
        second = TrackEnv("hover", connection=b, rerun=f"save={tmp_path / 'capped.rrd'}")
        with pytest.raises(quadzen.LimitExceeded, match=r"--max-viewers 2"):
            TrackEnv("hover", connection=b, rerun=hung.url)
        # Unviewed envs are not counted.
        TrackEnv("hover", connection=b).close()
        second.close()
        # The slot comes back once the stream has ended.
        deadline = time.monotonic() + THREADS_SETTLE
        while True:
            try:
                third = TrackEnv("hover", connection=b, rerun=f"save={tmp_path / 'capped-2.rrd'}")
                break
            except quadzen.LimitExceeded:
                assert time.monotonic() < deadline, "the closed viewer's slot never came back"
                time.sleep(0.2)
        third.close()
        first.close()
        a.close()
        b.close()
    finally:
        server.kill()
