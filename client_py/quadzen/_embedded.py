"""The embedded server: one ``quadzen serve`` per loopback endpoint, shared by every process of
the user on the machine. Whichever client finds none starts it, in a session of its own; no
client stops it. It stops itself (``--exit-when-idle``) once no client's liveliness token has
been seen for a grace period, so a killed parent leaves it to that timer, not to PID 1.

Starting is serialised by a lock file, so two processes that find no server at once start one
between them. A record of each started server (pid, build, log) lets a client name the process
when it refuses a server of another build."""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from importlib import metadata
from pathlib import Path

#: Seconds the embedded server waits after its last client leaves before it exits;
#: ``$QUADZEN_IDLE_EXIT`` changes it.
DEFAULT_IDLE_EXIT = 60.0
_BUILD = re.compile(r"\(build ([0-9a-f]+)\)")
_build_ids: dict[tuple[str, int, int], str | None] = {}


def cache_dir() -> Path:
    """``$QUADZEN_CACHE``, or ``~/.cache/quadzen``: the embedded server's logs and recordings."""
    env = os.environ.get("QUADZEN_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "quadzen"


def find_server_binary() -> str | None:
    """The server binary a client starts: ``$QUADZEN_SERVER``; else, for a package installed from
    the wheel, the binary that wheel installed beside it (and no other, so a wheel never starts
    another build's binary); else the ``quadzen`` in this interpreter's scripts directory (found
    whether or not its environment is activated), then on PATH; and only in a source checkout,
    that checkout's build (``$CARGO_TARGET_DIR``, ``~/.cache/quadzen/target``, ``target/``).
    ``None`` if there is none; ``missing_binary_hint()`` then says what to do."""
    env = os.environ.get("QUADZEN_SERVER")
    if env:
        return env
    bundled = wheel_binary()
    if bundled is not None:
        return str(bundled) if _executable(bundled) else None
    for d in (Path(sysconfig.get_path("scripts")), Path(sys.executable).parent):
        if _executable(d / "quadzen"):
            return str(d / "quadzen")
    on_path = shutil.which("quadzen")
    if on_path:
        return on_path
    repo = source_checkout()
    if repo is None:
        return None
    targets = [
        os.environ.get("CARGO_TARGET_DIR"),
        str(Path.home() / ".cache/quadzen/target"),
        str(repo / "target"),
    ]
    for t in targets:
        if t and _executable(Path(t) / "release" / "quadzen"):
            return str(Path(t) / "release" / "quadzen")
    return None


def wheel_binary() -> Path | None:
    """Where the wheel that installed this package put the server binary (its RECORD lists it),
    whether or not the file is still there; ``None`` for a package not installed from the wheel
    (a source checkout's editable install lists no binary)."""
    try:
        dist = metadata.distribution("quadzen")
    except metadata.PackageNotFoundError:
        return None
    # Another installation of quadzen earlier on sys.path would not be this package.
    if (
        Path(str(dist.locate_file("quadzen/__init__.py"))).resolve()
        != Path(__file__).resolve().parent / "__init__.py"
    ):
        return None
    for f in dist.files or []:
        if f.name in ("quadzen", "quadzen.exe") and f.parent.name in ("bin", "Scripts"):
            return Path(str(dist.locate_file(f))).resolve()
    return None


def source_checkout() -> Path | None:
    """The repository root when this package is imported from a source checkout
    (``<repo>/client_py/quadzen``), else ``None``: only a checkout may use a cargo build."""
    repo = Path(__file__).resolve().parents[2]
    if (repo / "Cargo.toml").is_file() and (repo / "server" / "node").is_dir():
        return repo
    return None


def missing_binary_hint() -> str:
    """What to do when ``find_server_binary()`` found nothing."""
    bundled = wheel_binary()
    if bundled is not None:
        return (
            f"this quadzen was installed from a wheel whose server binary {bundled} is missing or not "
            "executable: reinstall it (`pip install --force-reinstall quadzen-*.whl`), or set $QUADZEN_SERVER"
        )
    return "set $QUADZEN_SERVER, put `quadzen` on PATH, or build it with `make build`"


def _executable(path: Path) -> bool:
    return path.is_file() and os.access(path, os.X_OK)


def build_id(binary: str) -> str | None:
    """The build id ``binary --version`` prints (``None`` if it prints none), cached per file
    version so a rebuilt binary is asked again."""
    try:
        st = os.stat(binary)
    except OSError:
        return None
    key = (os.path.realpath(binary), st.st_mtime_ns, st.st_size)
    if key not in _build_ids:
        try:
            out = subprocess.run(
                [binary, "--version"], capture_output=True, timeout=30, check=False, stdin=subprocess.DEVNULL
            ).stdout.decode(errors="replace")
        except (OSError, subprocess.TimeoutExpired):
            out = ""
        m = _BUILD.search(out)
        _build_ids[key] = m.group(1) if m else None
    return _build_ids[key]


def idle_exit() -> float:
    """The grace period given to a started server, s."""
    raw = os.environ.get("QUADZEN_IDLE_EXIT")
    try:
        value = float(raw) if raw else DEFAULT_IDLE_EXIT
    except ValueError:
        value = DEFAULT_IDLE_EXIT
    return max(1.0, value)


@dataclass(frozen=True)
class Started:
    """A server some client started on this machine."""

    pid: int
    endpoint: str
    binary: str
    build_id: str | None
    log: str
    recordings_dir: str


def _slug(endpoint: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", endpoint)


def _servers_dir() -> Path:
    d = cache_dir() / "servers"
    d.mkdir(parents=True, exist_ok=True)
    return d


def recordings_dir() -> Path:
    return cache_dir() / "recordings"


def record(endpoint: str) -> Started | None:
    """What the last client to start a server on ``endpoint`` wrote, if that process still runs."""
    with contextlib.suppress(OSError, ValueError, TypeError):
        rec = Started(**json.loads((_servers_dir() / f"{_slug(endpoint)}.json").read_text()))
        if _alive(rec.pid):
            return rec
    return None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@contextlib.contextmanager
def start_lock(endpoint: str, timeout: float) -> Iterator[None]:
    """Held while a client looks for a server on ``endpoint`` and starts one; released on exit,
    or by the kernel when its holder dies."""
    path = _servers_dir() / f"{_slug(endpoint)}.lock"
    deadline = time.monotonic() + timeout
    with path.open("a") as f:
        while True:
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    raise TimeoutError(f"another process holds {path} for over {timeout:g} s") from None
                time.sleep(0.05)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def start(binary: str, endpoint: str, server_id: str) -> tuple[subprocess.Popen[bytes], Started]:
    """Starts ``quadzen serve`` on ``endpoint`` in a session of its own, logging to a file."""
    logs = cache_dir() / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    recordings = recordings_dir()
    log = logs / f"serve-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.log"
    # A file, never a pipe: nobody reads the server's output after start-up, and a full pipe
    # would block its logging, then every request.
    with log.open("ab") as out:
        process = subprocess.Popen(
            [
                binary,
                "serve",
                "--listen",
                endpoint,
                "--id",
                server_id,
                "--recordings-dir",
                str(recordings),
                "--exit-when-idle",
                f"{round(idle_exit())}",
            ],
            stdin=subprocess.DEVNULL,
            stdout=out,
            stderr=out,
            # Its own session: a terminal's Ctrl-C or a killed parent does not take it down
            # mid-request for the other processes sharing it; its idle timer does.
            start_new_session=True,
        )
    started = Started(process.pid, endpoint, binary, build_id(binary), str(log), str(recordings))
    (_servers_dir() / f"{_slug(endpoint)}.json").write_text(json.dumps(asdict(started)))
    return process, started


def log_tail(log: str | os.PathLike[str], lines: int = 5) -> str:
    with contextlib.suppress(OSError):
        return " | ".join(Path(log).read_text(errors="replace").strip().splitlines()[-lines:])
    return ""
