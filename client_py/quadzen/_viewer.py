"""Turning the envs' viewing options into the server's viewer sink, and starting a local rerun
viewer for ``render_mode="human"``. The server does the logging; the client only asks for it and
says where to send it."""

from __future__ import annotations

import atexit
import contextlib
import importlib.util
import os
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.parse
import uuid
from pathlib import Path

from quadzen._transport import cache_dir
from quadzen.errors import ViewerStartFailed

VIEWER_PORT = 9876
"""The viewer's gRPC port by default (rerun's own default); ``QUADZEN_VIEWER_PORT`` changes it."""
VIEWER_URL = f"rerun+http://127.0.0.1:{VIEWER_PORT}/proxy"
WEB_VIEWER_PORT = 9090
"""The web viewer's HTTP port by default; ``QUADZEN_VIEWER_WEB_PORT`` changes it."""
START_TIMEOUT = 10.0
"""Seconds a starting viewer has to accept connections on its gRPC port."""

# Viewers this process started, by gRPC port.
_started: dict[int, subprocess.Popen[bytes]] = {}
# The viewers this process owns (started without QUADZEN_VIEWER_KEEP=1), each with the pid of
# the process that started it and its watchdog, which ends it when that process goes, however
# it goes.
_owned: list[tuple[subprocess.Popen[bytes], int, subprocess.Popen[bytes]]] = []

# The watchdog's program: it waits for its stdin, the write end of which only the owner (and
# the owner's forked children) hold, to close, then ends the viewer's process group. The pipe
# closes when the owner exits, even by SIGKILL, which no atexit handler sees.
_WATCHDOG = """
import os, signal, sys
sys.stdin.buffer.read()
try:
    os.killpg(int(sys.argv[1]), signal.SIGTERM)
except OSError:
    pass
"""


def _port_from_env(name: str, default: int) -> int:
    raw = os.environ.get(name, "").strip()
    if not raw:
        return default
    try:
        port = int(raw)
    except ValueError:
        port = 0
    if not 1 <= port <= 65535:
        raise ValueError(f"{name}={raw!r}: expected a TCP port, 1 to 65535")
    return port


def viewer_port() -> int:
    """The local viewer's gRPC port: ``$QUADZEN_VIEWER_PORT``, else 9876."""
    return _port_from_env("QUADZEN_VIEWER_PORT", VIEWER_PORT)


def web_viewer_port() -> int:
    """The local web viewer's HTTP port: ``$QUADZEN_VIEWER_WEB_PORT``, else 9090."""
    return _port_from_env("QUADZEN_VIEWER_WEB_PORT", WEB_VIEWER_PORT)


def viewer_url(port: int | None = None) -> str:
    """The gRPC URL the server streams to for a viewer on this machine."""
    return f"rerun+http://127.0.0.1:{viewer_port() if port is None else port}/proxy"


def web_viewer_link(web_port: int, grpc_port: int) -> str:
    """The page to open in a browser: rerun's web viewer, told where its data is."""
    return f"http://127.0.0.1:{web_port}/?url={urllib.parse.quote(viewer_url(grpc_port), safe='')}"


def viewer_kind() -> str:
    """``"native"`` or ``"web"``: ``$QUADZEN_VIEWER`` if set, else native when there is a display
    (``DISPLAY`` or ``WAYLAND_DISPLAY`` on Linux; always elsewhere), web when there is none."""
    forced = os.environ.get("QUADZEN_VIEWER", "").strip().lower()
    if forced in ("native", "web"):
        return forced
    if forced:
        raise ValueError(f"QUADZEN_VIEWER={forced!r}: expected 'native' or 'web'")
    if not sys.platform.startswith("linux"):
        return "native"
    return "native" if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") else "web"


def keep_viewer() -> bool:
    """``QUADZEN_VIEWER_KEEP=1``: a viewer this process starts outlives it (the viewer started
    for ``render_mode="human"`` otherwise ends with the process that started it)."""
    raw = os.environ.get("QUADZEN_VIEWER_KEEP", "").strip()
    if raw in ("", "0"):
        return False
    if raw == "1":
        return True
    raise ValueError(f"QUADZEN_VIEWER_KEEP={raw!r}: expected 1 (keep the viewer after exit) or 0")


def _listening(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.3)
        return s.connect_ex(("127.0.0.1", port)) == 0


def rerun_command() -> list[str]:
    """The viewer that rerun-sdk ships: its binary itself when it can be found (so that the
    process started is the viewer, not a Python wrapper around it), else the ``rerun`` script
    beside the interpreter, else ``python -m rerun_cli``."""
    exe = ".exe" if sys.platform.startswith("win") else ""
    spec = importlib.util.find_spec("rerun_cli")
    for folder in (spec.submodule_search_locations or []) if spec else []:
        for name in ("Rerun.app/Contents/MacOS/Rerun", f"rerun{exe}"):
            binary = Path(folder) / name
            if binary.is_file() and os.access(binary, os.X_OK):
                return [str(binary)]
    script = Path(sys.executable).parent / f"rerun{exe}"
    if script.is_file():
        return [str(script)]
    return [sys.executable, "-m", "rerun_cli"]


def _kill(proc: subprocess.Popen[bytes]) -> None:
    """Ends the viewer and whatever it started (its session's process group, on POSIX)."""
    if sys.platform.startswith("win"):
        proc.kill()
    else:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()


def _log_tail(log: Path, lines: int = 5) -> str:
    try:
        text = log.read_text(errors="replace").strip().splitlines()
    except OSError:
        return ""
    tail = "\n".join(re.sub(r"\x1b\[[0-9;]*m", "", line) for line in text[-lines:])
    return f":\n{tail}" if tail else ""


def ensure_local_viewer() -> str:
    """A rerun viewer listening on 127.0.0.1 at ``viewer_port()``: the one already there, or one
    started now (``viewer_kind()``: a native window, or with no display rerun's web viewer,
    whose address is printed). Returns the gRPC URL the server should stream to. Raises
    ``ViewerStartFailed``, naming the viewer's log, if it does not listen within
    ``START_TIMEOUT`` seconds."""
    port = viewer_port()
    url = viewer_url(port)
    if _listening(port):
        return url
    kind = viewer_kind()
    keep = keep_viewer()
    args = ["--port", str(port), "--bind", "127.0.0.1"]
    web_port = web_viewer_port()
    if kind == "web":
        if _listening(web_port):
            raise ViewerStartFailed(
                f"cannot start rerun's web viewer: port {web_port} is taken (by something other "
                f"than a viewer on gRPC port {port}); set QUADZEN_VIEWER_WEB_PORT to a free port"
            )
        args += ["--serve-web", "--web-viewer-port", str(web_port)]
    else:
        args += ["--expect-data-soon"]
    logs = cache_dir() / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    log = logs / f"viewer-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}-{port}.log"
    command = [*rerun_command(), *args]
    try:
        with log.open("ab") as out:
            # Its own session, so that a Ctrl-C meant for a training script does not close it;
            # this process ends it at exit (its watchdog, below), unless it is kept.
            proc = subprocess.Popen(
                command,
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=out,
                start_new_session=True,
            )
    except OSError as err:
        raise ViewerStartFailed(f"could not start the rerun viewer ({command[0]}): {err}") from err
    ports = [port, web_port] if kind == "web" else [port]
    deadline = time.monotonic() + START_TIMEOUT
    while not all(_listening(p) for p in ports):
        if proc.poll() is not None:
            if _listening(port):  # another process started one meanwhile: use it
                return url
            raise ViewerStartFailed(
                f"the rerun viewer ({' '.join(command)}) exited with status {proc.returncode}; "
                f"see its log {log}{_log_tail(log)}"
            )
        if time.monotonic() > deadline:
            _kill(proc)
            raise ViewerStartFailed(
                f"the rerun viewer ({' '.join(command)}) did not listen on 127.0.0.1:{port} within "
                f"{START_TIMEOUT:g} s; see its log {log}{_log_tail(log)}"
            )
        time.sleep(0.05)
    _started[port] = proc
    if not keep:
        _own(proc)
    if kind == "web":
        lasts = (
            "it stays after this process (QUADZEN_VIEWER_KEEP=1)"
            if keep
            else ("it stops when this process exits; QUADZEN_VIEWER_KEEP=1 keeps it")
        )
        print(
            f"quadzen: rerun web viewer started (pid {proc.pid}, log {log}; {lasts}); open\n"
            f"    {web_viewer_link(web_port, port)}\nin a browser on this machine to watch the flight.",
            file=sys.stderr,
            flush=True,
        )
    return url


def _own(viewer: subprocess.Popen[bytes]) -> None:
    """Ties ``viewer`` to this process: stopped at exit, or by its watchdog when this process is
    killed. A viewer that cannot be tied is stopped now rather than left behind."""
    try:
        watchdog = subprocess.Popen(
            [sys.executable, "-I", "-S", "-c", _WATCHDOG, str(viewer.pid)],
            stdin=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
    except OSError as err:
        _kill(viewer)
        raise ViewerStartFailed(f"could not start the viewer's watchdog ({sys.executable}): {err}") from err
    _owned.append((viewer, os.getpid(), watchdog))


@atexit.register
def _stop_owned() -> None:
    """At exit, ends the viewers this process started and owns (a forked child inherits the
    records of its parent's viewers, not the viewers: it leaves them alone)."""
    for entry in list(_owned):
        viewer, owner, watchdog = entry
        if owner != os.getpid():
            continue
        _owned.remove(entry)
        for port, proc in list(_started.items()):
            if proc is viewer:
                del _started[port]
        # The watchdog goes first: once the viewer is reaped its pid may be reused, and a
        # watchdog woken by the pipe closing would signal whoever has it then.
        with contextlib.suppress(OSError, subprocess.TimeoutExpired):
            watchdog.kill()
            watchdog.wait(timeout=5)
        if watchdog.stdin is not None:
            with contextlib.suppress(OSError):
                watchdog.stdin.close()
        with contextlib.suppress(OSError, subprocess.TimeoutExpired):
            _stop(viewer)


def _stop(proc: subprocess.Popen[bytes]) -> None:
    """SIGTERM to the viewer's process group, SIGKILL if it has not exited within 5 s."""
    if proc.poll() is not None:
        return
    if sys.platform.startswith("win"):
        proc.terminate()
    else:
        os.killpg(proc.pid, signal.SIGTERM)
    try:
        proc.wait(timeout=5)
    except subprocess.TimeoutExpired:
        _kill(proc)


def started_viewer(port: int | None = None) -> subprocess.Popen[bytes] | None:
    """The viewer process this process started on ``port`` (``viewer_port()`` by default), if any."""
    return _started.get(viewer_port() if port is None else port)


#: The kinds of ``rerun=`` sink.
SINKS = ("spawn", "connect", "save")


def viewer_sink(render_mode: str | None, rerun: str | None) -> str:
    """``render_mode="human"`` streams to a local viewer, starting one; ``rerun=`` chooses, in
    the grammar of the CLI's ``--rerun``: ``"spawn"``, ``"connect"``, ``"connect=URL"`` or
    ``"save=PATH.rrd"``. Empty: no viewing."""
    if render_mode not in (None, "human"):
        raise ValueError(f"render_mode {render_mode!r}: quadzen supports None or 'human' (rerun)")
    if rerun is None:
        if render_mode == "human":
            return f"connect={ensure_local_viewer()}"
        return ""
    kind, _, arg = rerun.partition("=")
    if kind == "save" and arg:
        return f"save={Path(arg).expanduser().resolve()}"
    if kind == "connect":
        return f"connect={arg}" if arg else f"connect={viewer_url()}"
    if kind == "spawn" and not arg:
        return f"connect={ensure_local_viewer()}"
    old, _, rest = rerun.partition(":")
    hint = f" (write {old}={rest!r}: sinks take `=`, as `quadzen fly --rerun` does)" if old in SINKS else ""
    raise ValueError(f"rerun={rerun!r}: expected 'spawn', 'connect', 'connect=URL' or 'save=PATH.rrd'{hint}")


def server_side_save(viewer: str) -> tuple[str, Path | None]:
    """A ``save=PATH`` sink as the server accepts it: a plain, unique file name in its
    recordings directory, plus PATH, where the client moves the file once the env closes (when
    the server runs on this machine). Other sinks pass through."""
    if not viewer.startswith("save="):
        return viewer, None
    target = Path(viewer.removeprefix("save="))
    stem = re.sub(r"[^A-Za-z0-9_.-]", "_", target.stem)[:64].lstrip(".") or "flight"
    return f"save={uuid.uuid4().hex[:16]}-{stem}.rrd", target
