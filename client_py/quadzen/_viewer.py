"""Turning the envs' viewing options into the server's viewer sink. The server does the
logging; the client only asks for it and says where to send it."""

from __future__ import annotations

import re
import socket
import uuid
from pathlib import Path

VIEWER_URL = "rerun+http://127.0.0.1:9876/proxy"
VIEWER_PORT = 9876


def _listening(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.3)
        return s.connect_ex(("127.0.0.1", port)) == 0


def ensure_local_viewer() -> None:
    """Starts the rerun viewer (shipped by rerun-sdk) unless one listens on its port."""
    if _listening(VIEWER_PORT):
        return
    import rerun

    rerun.spawn(port=VIEWER_PORT, connect=False)


def viewer_sink(render_mode: str | None, rerun: str | None) -> str:
    """``render_mode="human"`` streams to a local viewer, spawning one; ``rerun=`` chooses:
    ``"spawn"``, ``"connect"``, ``"connect:URL"`` or ``"save:PATH.rrd"``. Empty: no viewing."""
    if render_mode not in (None, "human"):
        raise ValueError(f"render_mode {render_mode!r}: quadzen supports None or 'human' (rerun)")
    if rerun is None:
        if render_mode == "human":
            ensure_local_viewer()
            return f"connect={VIEWER_URL}"
        return ""
    kind, _, arg = rerun.partition(":")
    if kind == "save" and arg:
        return f"save={Path(arg).expanduser().resolve()}"
    if kind == "connect":
        return f"connect={arg}" if arg else f"connect={VIEWER_URL}"
    if kind == "spawn" and not arg:
        ensure_local_viewer()
        return f"connect={VIEWER_URL}"
    raise ValueError(f"rerun={rerun!r}: expected 'spawn', 'connect', 'connect:URL' or 'save:PATH.rrd'")


def server_side_save(viewer: str) -> tuple[str, Path | None]:
    """A ``save=PATH`` sink as the server accepts it: a plain, unique file name in its
    recordings directory, plus PATH, where the client moves the file once the env closes (when
    the server runs on this machine). Other sinks pass through."""
    if not viewer.startswith("save="):
        return viewer, None
    target = Path(viewer.removeprefix("save="))
    stem = re.sub(r"[^A-Za-z0-9_.-]", "_", target.stem)[:64].lstrip(".") or "flight"
    return f"save={uuid.uuid4().hex[:16]}-{stem}.rrd", target
