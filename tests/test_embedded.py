"""The embedded default: with no server answering, the client starts one and stops it."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

from conftest import BINARY, free_port

SCRIPT = textwrap.dedent(
    """
    import gymnasium, numpy as np, quadzen
    env = gymnasium.make("quadzen/Track-v0", scenario="hover")
    conn = env.unwrapped._handle.connection
    assert conn.embedded, "expected the client to start its own server"
    pid = conn._process.pid
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.zeros(4, np.float32))
    env.close()
    assert conn._process.poll() is not None, "the embedded server still runs after close"
    print("ok", pid)
    """
)


def test_make_starts_a_server_when_none_answers_and_close_stops_it() -> None:
    env = dict(os.environ, QUADZEN_SERVER=str(BINARY), QUADZEN_ENDPOINT=f"tcp/127.0.0.1:{free_port()}")
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT], env=env, capture_output=True, timeout=60, check=False
    )
    assert out.returncode == 0, out.stderr.decode()
    assert out.stdout.startswith(b"ok")
