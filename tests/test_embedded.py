"""The embedded server: started by the first client that finds none, shared by every process
of the user, never stopped by a client, gone by itself once idle, and refused when it is of
another build than the binary the client would start."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from conftest import BINARY, free_port

# Makes an env on the default endpoint, flies a little, closes, and reports the server.
CLIENT = textwrap.dedent(
    """
    import os, sys, gymnasium, numpy as np, quadzen
    env = gymnasium.make("quadzen/Track-v0", scenario="hover")
    conn = env.unwrapped._handle.connection
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.zeros(4, np.float32))
    pid = conn.server_pid
    env.close()
    os.kill(pid, 0)  # still there after the last env of this process closed
    print(pid, int(conn.embedded), flush=True)
    """
)


def embedded_env(tmp_path: Path, idle: float = 3.0, binary: str | None = BINARY) -> dict[str, str]:
    return dict(
        os.environ,
        QUADZEN_SERVER=str(binary),
        QUADZEN_ENDPOINT=f"tcp/127.0.0.1:{free_port()}",
        QUADZEN_CACHE=str(tmp_path),
        QUADZEN_IDLE_EXIT=str(idle),
    )


def run_client(env: dict[str, str], script: str = CLIENT) -> subprocess.CompletedProcess[bytes]:
    return subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, timeout=90, check=False
    )


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie (exited, not yet reaped by its parent) counts as gone.
    with open(f"/proc/{pid}/stat") as f:
        return f.read().split(") ", 1)[1][0] != "Z"


def wait_gone(pid: int, within: float) -> bool:
    deadline = time.monotonic() + within
    while alive(pid):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.1)
    return True


@pytest.fixture
def reaper() -> Iterator[list[int]]:
    """Pids of servers a test started; killed at the end whatever happened."""
    pids: list[int] = []
    yield pids
    for pid in pids:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, 9)


def test_a_client_starts_a_shared_server_that_outlives_it_then_exits_when_idle(
    tmp_path: Path, reaper: list[int]
) -> None:
    env = embedded_env(tmp_path, idle=3)
    first = run_client(env)
    assert first.returncode == 0, first.stderr.decode()[-3000:]
    pid, started = map(int, first.stdout.split())
    reaper.append(pid)
    assert started == 1
    assert os.getsid(pid) == pid, "the server runs in a session of its own"
    # A second process within the grace period uses the same server and starts none.
    second = run_client(env)
    assert second.returncode == 0, second.stderr.decode()[-3000:]
    assert second.stdout.split() == [str(pid).encode(), b"0"]
    assert wait_gone(pid, within=20), "the idle server did not exit by itself"
    log = next((tmp_path / "logs").glob("serve-*.log")).read_text()
    assert "exiting (--exit-when-idle)" in log


def test_clients_that_start_at_once_share_one_server(tmp_path: Path, reaper: list[int]) -> None:
    env = embedded_env(tmp_path, idle=3)
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", CLIENT], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE
        )
        for _ in range(3)
    ]
    outs = [p.communicate(timeout=90) for p in procs]
    for p, (_, err) in zip(procs, outs, strict=True):
        assert p.returncode == 0, err.decode()[-3000:]
    pids = {int(out.split()[0]) for out, _ in outs}
    reaper.extend(pids)
    assert len(pids) == 1, f"several servers were started: {pids}"
    assert sorted(int(out.split()[1]) for out, _ in outs) == [0, 0, 1], "exactly one client started it"


def test_a_server_of_another_build_is_refused_and_named(tmp_path: Path, reaper: list[int]) -> None:
    env = embedded_env(tmp_path, idle=30)
    first = run_client(env)
    assert first.returncode == 0, first.stderr.decode()[-3000:]
    pid = int(first.stdout.split()[0])
    reaper.append(pid)
    # The same binary after a rebuild: it reports another build id.
    rebuilt = tmp_path / "quadzen-rebuilt"
    rebuilt.write_text(
        "#!/bin/sh\n"
        '[ "$1" = --version ] && echo "quadzen 0.1.0 (build 00000000deadbeef)" && exit 0\n'
        f'exec {BINARY} "$@"\n'
    )
    rebuilt.chmod(0o755)
    refused = run_client(dict(env, QUADZEN_SERVER=str(rebuilt)))
    assert refused.returncode != 0
    err = refused.stderr.decode()
    assert "ServerBuildMismatch" in err and "00000000deadbeef" in err, err[-3000:]
    assert f"kill {pid}" in err, "the message names the stale server's process"
    assert alive(pid), "refusing it does not stop it"


SAVES = textwrap.dedent(
    """
    import sys, gymnasium, numpy as np, quadzen
    env = gymnasium.make("quadzen/Track-v0", scenario="hover", rerun="save=" + sys.argv[1])
    env.reset(seed=0)
    env.step(np.zeros(4, np.float32))
    env.close()
    print(env.unwrapped._handle.connection.server_pid, flush=True)
    """
)


def test_a_process_that_did_not_start_the_server_still_gets_its_recording(
    tmp_path: Path, reaper: list[int]
) -> None:
    env = embedded_env(tmp_path / "cache", idle=10)
    first = run_client(env)
    assert first.returncode == 0, first.stderr.decode()[-3000:]
    reaper.append(int(first.stdout.split()[0]))
    target = tmp_path / "flight.rrd"
    out = subprocess.run(
        [sys.executable, "-c", SAVES, str(target)], env=env, capture_output=True, timeout=90, check=False
    )
    assert out.returncode == 0, out.stderr.decode()[-3000:]
    assert out.stdout.split() == first.stdout.split()[:1], "the running server was reused"
    assert target.is_file() and target.stat().st_size > 0, "the recording was moved to the path asked for"
