"""End-to-end fixtures: the real `quadzen` server binary on a free loopback port."""

from __future__ import annotations

import os
import socket
import subprocess
import tempfile
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

import quadzen
from quadzen import _wire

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
    recordings_dir: Path
    log: Path
    _tmp: Any = field(default=None, repr=False)

    def connect(self, timeout: float = 10.0, **kwargs: Any) -> quadzen.Connection:
        return quadzen.connect(
            self.endpoint,
            server_id=self.server_id,
            timeout=timeout,
            recordings_dir=self.recordings_dir,
            **kwargs,
        )

    def kill(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait(timeout=10)

    def threads(self) -> int:
        return len(os.listdir(f"/proc/{self.process.pid}/task"))

    def rss_kib(self) -> int:
        for line in Path(f"/proc/{self.process.pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
        raise AssertionError("no VmRSS")

    def log_text(self) -> str:
        return self.log.read_text(errors="replace")


def start_server(*extra: str, endpoint: str | None = None, server_id: str | None = None) -> Server:
    """A real server on a free loopback port, saving recordings into a temporary folder and
    logging into a file there."""
    assert BINARY and Path(BINARY).is_file(), (
        f"no quadzen binary (QUADZEN_SERVER={BINARY!r}); run `make build`"
    )
    endpoint = endpoint or f"tcp/127.0.0.1:{free_port()}"
    server_id = server_id or f"test-{uuid.uuid4().hex[:8]}"
    tmp = tempfile.TemporaryDirectory(prefix="quadzen-test-server-")
    recordings, log = Path(tmp.name) / "recordings", Path(tmp.name) / "serve.log"
    with log.open("wb") as out:
        proc = subprocess.Popen(
            [
                BINARY,
                "serve",
                "--listen",
                endpoint,
                "--id",
                server_id,
                "--recordings-dir",
                str(recordings),
                *extra,
            ],
            stdin=subprocess.DEVNULL,
            stdout=out,
            stderr=out,
        )
    deadline = time.monotonic() + 20
    while True:
        try:
            quadzen.connect(endpoint, server_id=server_id, timeout=2).close()
            return Server(endpoint, server_id, proc, recordings, log, tmp)
        except quadzen.ServerUnavailable:
            if proc.poll() is not None or time.monotonic() > deadline:
                proc.kill()
                raise
            time.sleep(0.05)
        except BaseException:
            # A server that answers wrongly (another protocol version, say) must not outlive
            # the test that started it.
            proc.kill()
            raise


@pytest.fixture()
def router(tmp_path: Path) -> Iterator[str]:
    """A `quadzen router` on a free loopback port; its endpoint."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    log = (tmp_path / "router.log").open("wb")
    proc = subprocess.Popen([BINARY, "router", "--listen", endpoint], stdout=log, stderr=log)
    time.sleep(0.5)
    try:
        assert proc.poll() is None, (tmp_path / "router.log").read_text()
        yield endpoint
    finally:
        proc.kill()
        proc.wait()
        log.close()


def behind(router: str, server_id: str, *extra: str) -> Server:
    """A server connected to the router; it listens on a loopback port of its own too, where
    the readiness check reaches it."""
    return start_server("--connect", router, *extra, server_id=server_id)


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


def forged_batch_reply(obs_len: int) -> bytes:
    """A well-formed step reply of one env whose values no flight produces (obs all 42)."""
    return _wire.encode(
        "BatchReply",
        num_envs=1,
        obs_len=obs_len,
        obs=[42.0] * obs_len,
        reward=[1000.0],
        terminated=[0],
        truncated=[0],
        t=[0.0],
        e_p=[0.0],
        ref_speed=[0.0],
        crash=[0],
        privileged=[0.0] * 10,
        command=[0.0] * 4,
        final_obs=[],
        final_mask=[],
        reset_mask=[0],
    )
