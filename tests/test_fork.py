"""Forked children of a process that had started Zenoh: they connect through a relay of their
own instead of hanging in ``zenoh.open``, and what they inherited fails at once with a clear
error. Each case runs in a subprocess with a hard timeout, so a hang fails the test rather
than the suite."""

from __future__ import annotations

import subprocess
import sys
import textwrap

from conftest import Server

FORKS = textwrap.dedent(
    """
    import os, sys, numpy as np, quadzen
    from quadzen.env import TrackEnv
    endpoint, server_id = sys.argv[1], sys.argv[2]
    parent = TrackEnv("hover", endpoint=endpoint, server_id=server_id)
    expected = parent.reset(seed=7)[0]
    children = []
    for _ in range(2):
        pid = os.fork()
        if pid == 0:
            code = 1
            try:
                # What the child inherited is refused at once, naming the fix.
                try:
                    parent.step(np.zeros(4, np.float32))
                except quadzen.QuadzenError as e:
                    assert "forked process" in str(e), e
                else:
                    raise AssertionError("the inherited env stepped its parent's handle")
                mine = TrackEnv("hover", endpoint=endpoint, server_id=server_id)
                assert np.array_equal(mine.reset(seed=7)[0], expected)
                for _ in range(20):
                    mine.step(np.zeros(4, np.float32))
                mine.close()
                code = 0
            finally:
                os._exit(code)
        children.append(pid)
    codes = [os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]) for pid in children]
    # The parent's own env still works after its children came and went.
    parent.step(np.zeros(4, np.float32))
    parent.close()
    print(codes)
    """
)


def test_forked_children_connect_through_a_relay_and_never_hang(server: Server) -> None:
    out = subprocess.run(
        [sys.executable, "-c", FORKS, server.endpoint, server.server_id],
        capture_output=True,
        timeout=120,
        check=False,
    )
    assert out.returncode == 0, out.stderr.decode()[-3000:]
    assert out.stdout.strip() == b"[0, 0]", out.stderr.decode()[-3000:]
