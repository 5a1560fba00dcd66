"""End-to-end fixtures: the real `quadzen` server binary on a free loopback port."""

from __future__ import annotations

import os
import socket
import subprocess
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

import quadzen

BINARY = os.environ.get("QUADZEN_SERVER") or quadzen.find_server_binary()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Server:
    endpoint: str
    server_id: str
    process: subprocess.Popen[bytes]

    def connect(self, timeout: float = 10.0) -> quadzen.Connection:
        return quadzen.connect(self.endpoint, server_id=self.server_id, timeout=timeout)

    def kill(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait(timeout=10)


def start_server(*extra: str) -> Server:
    assert BINARY and Path(BINARY).is_file(), (
        f"no quadzen binary (QUADZEN_SERVER={BINARY!r}); run `make build`"
    )
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    server_id = f"test-{uuid.uuid4().hex[:8]}"
    proc = subprocess.Popen(
        [BINARY, "serve", "--listen", endpoint, "--id", server_id, *extra],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 20
    while True:
        try:
            quadzen.connect(endpoint, server_id=server_id, timeout=2).close()
            return Server(endpoint, server_id, proc)
        except quadzen.ServerUnavailable:
            if proc.poll() is not None or time.monotonic() > deadline:
                proc.kill()
                raise
            time.sleep(0.05)


@pytest.fixture(scope="session")
def server() -> Iterator[Server]:
    """One server shared by the tests that do not stop it."""
    s = start_server()
    yield s
    s.process.terminate()
    s.process.wait(timeout=10)


@pytest.fixture
def own_server() -> Iterator[Server]:
    """A server of the test's own, which the test may kill."""
    s = start_server()
    yield s
    s.kill()


@pytest.fixture
def conn(server: Server) -> Iterator[quadzen.Connection]:
    c = server.connect()
    yield c
    c.close()
