"""Live viewing with real rerun processes: a flight's records reach a running viewer while the env
is still flying (not only at close), and ``render_mode="human"`` starts a viewer when none runs.

What a viewer holds is read with a second rerun process that connects to it as a viewer would
(``rerun rerun+http://127.0.0.1:PORT/proxy --save copy.rrd``): the viewer's gRPC server sends it
the backlog and then the live stream, which it appends to the file as it arrives; rerun-sdk's
reader counts the file's rows per entity."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
import urllib.request
import uuid
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import rerun.experimental as rx

import quadzen
from quadzen import _viewer
from quadzen.env import TrackEnv

from conftest import Server, free_port

VEHICLE = "/world/circle/live/vehicle"


def start(args: list[str], log: Path) -> subprocess.Popen[bytes]:
    """rerun-sdk's viewer binary in a session of its own, logging into ``log``."""
    with log.open("ab") as out:
        return subprocess.Popen(
            [*_viewer.rerun_command(), *args],
            stdin=subprocess.DEVNULL,
            stdout=out,
            stderr=out,
            start_new_session=True,
        )


def stop(proc: subprocess.Popen[bytes]) -> None:
    """Ends the process and anything it started (its session's process group)."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=5)


def wait_until(what: str, done: Callable[[], bool], timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while not done():
        if time.monotonic() > deadline:
            raise AssertionError(f"not within {timeout:g} s: {what}")
        time.sleep(0.05)


@dataclass
class Viewer:
    url: str
    process: subprocess.Popen[bytes]
    log: Path


@pytest.fixture
def grpc_viewer(tmp_path: Path) -> Iterator[Viewer]:
    """rerun's headless gRPC server, the part of a viewer the server streams to."""
    port = free_port()
    log = tmp_path / "grpc-viewer.log"
    proc = start(["--serve-grpc", "--port", str(port), "--bind", "127.0.0.1"], log)
    try:
        wait_until(f"rerun --serve-grpc listens on {port} ({log})", lambda: _viewer._listening(port))
        yield Viewer(_viewer.viewer_url(port), proc, log)
    finally:
        stop(proc)


class LiveCopy:
    """A second rerun process, connected to a viewer's gRPC server as a viewer is, saving what
    it receives to ``path`` as it arrives."""

    def __init__(self, url: str, folder: Path) -> None:
        self.path = folder / f"copy-{uuid.uuid4().hex[:8]}.rrd"
        log = self.path.with_suffix(".log")
        # It also hosts a gRPC server of its own: on a free loopback port, out of the way.
        self.process = start(
            [url, "--save", str(self.path), "--port", str(free_port()), "--bind", "127.0.0.1"], log
        )
        self.error = ""

    def rows(self, recording_id: str, entity: str) -> int:
        """Non-static rows of ``entity`` in the recording so far (0 while none arrived)."""
        if not self.path.exists():
            return 0
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # "no footer": the file is still being written
                reader = rx.RrdReader(self.path)
                stores = [s for s in reader.recordings() if s.recording_id == recording_id]
                if not stores:
                    return 0
                return sum(
                    c.num_rows
                    for c in reader.stream(store=stores[0])
                    if c.entity_path == entity and not c.is_static
                )
        except Exception as err:  # a message cut in the middle: read again later
            self.error = repr(err)
            return 0

    def wait_rows(self, recording_id: str, entity: str, expected: int, timeout: float = 10.0) -> None:
        deadline = time.monotonic() + timeout
        while (n := self.rows(recording_id, entity)) < expected:
            if time.monotonic() > deadline:
                raise AssertionError(
                    f"the viewer holds {n} rows of {entity} after {timeout:g} s, expected {expected}"
                    + (f" (last read error: {self.error})" if self.error else "")
                )
            time.sleep(0.1)
        assert n == expected, f"{n} rows of {entity}, expected {expected}"

    def close(self) -> None:
        stop(self.process)


@pytest.fixture
def live_copy(tmp_path: Path) -> Iterator[Callable[[str], LiveCopy]]:
    copies: list[LiveCopy] = []

    def make(url: str) -> LiveCopy:
        copies.append(LiveCopy(url, tmp_path))
        return copies[-1]

    yield make
    for c in copies:
        c.close()


def fly(env: TrackEnv, steps: int) -> None:
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(np.zeros(4, np.float32))
        assert not (term or trunc), "the flight ended early"


def fly_then_pause(env: TrackEnv, steps: int) -> None:
    """``steps`` steps, a pause longer than the server's 100 ms logging buffer, one step more: the
    server sends what it buffered at that step (it sends at a step, not on a timer)."""
    fly(env, steps)
    time.sleep(0.15)
    fly(env, 1)


def test_records_reach_a_live_viewer_while_the_env_flies(
    conn: quadzen.Connection, grpc_viewer: Viewer, live_copy: Callable[[str], LiveCopy]
) -> None:
    recording_id = f"live-{uuid.uuid4()}"
    env = TrackEnv(
        "circle",
        connection=conn,
        rerun=f"connect={grpc_viewer.url}",
        view_run="live",
        recording_id=recording_id,
    )
    try:
        copy = live_copy(grpc_viewer.url)
        env.reset(seed=0)
        fly_then_pause(env, 100)
        # The env is open, more steps are to come: every step so far is in the viewer.
        copy.wait_rows(recording_id, VEHICLE, 101)
        fly_then_pause(env, 200)
        copy.wait_rows(recording_id, VEHICLE, 302)
        copy.wait_rows(recording_id, "/plots/circle/reward/live/reward", 302)
        fly(env, 10)
    finally:
        env.close()
    copy.wait_rows(recording_id, VEHICLE, 312)


@pytest.mark.xfail(
    # Not strict: since a viewer named over the network is fed by a thread of its own
    # (viz/guarded_sink.rs), the last buffer sometimes goes out before the deadline (1 run in 5).
    strict=False,
    reason="the server sends its logging buffer at a step or at close, not on a timer "
    "(server/node/src/viz/flight_logger.rs, FlightLogger::push): an env that stops stepping "
    "keeps its last steps from the viewer until it steps again",
)
def test_an_idle_envs_last_steps_reach_the_viewer(
    conn: quadzen.Connection, grpc_viewer: Viewer, live_copy: Callable[[str], LiveCopy]
) -> None:
    recording_id = f"idle-{uuid.uuid4()}"
    env = TrackEnv(
        "circle",
        connection=conn,
        rerun=f"connect={grpc_viewer.url}",
        view_run="live",
        recording_id=recording_id,
    )
    try:
        copy = live_copy(grpc_viewer.url)
        env.reset(seed=0)
        fly(env, 100)
        copy.wait_rows(recording_id, VEHICLE, 100, timeout=3.0)
    finally:
        env.close()


@pytest.fixture
def viewer_env(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[tuple[int, int]]:
    """The local viewer's ports (gRPC, web) made free ones, the web viewer forced (no window on a
    desktop), the viewer's log under ``tmp_path``; the viewer started is stopped at the end."""
    port, web_port = free_port(), free_port()
    monkeypatch.setenv("QUADZEN_VIEWER_PORT", str(port))
    monkeypatch.setenv("QUADZEN_VIEWER_WEB_PORT", str(web_port))
    monkeypatch.setenv("QUADZEN_VIEWER", "web")
    monkeypatch.setenv("QUADZEN_CACHE", str(tmp_path))
    try:
        yield port, web_port
    finally:
        proc = _viewer._started.pop(port, None)
        if proc is not None:
            stop(proc)


def test_render_mode_human_starts_a_viewer_that_receives_the_flight(
    conn: quadzen.Connection,
    viewer_env: tuple[int, int],
    live_copy: Callable[[str], LiveCopy],
    capfd: pytest.CaptureFixture[str],
    tmp_path: Path,
) -> None:
    port, web_port = viewer_env
    assert not _viewer._listening(port)
    recording_id = f"human-{uuid.uuid4()}"
    env = TrackEnv("circle", connection=conn, render_mode="human", view_run="live", recording_id=recording_id)
    try:
        viewer = _viewer.started_viewer(port)
        assert viewer is not None and viewer.poll() is None, "a viewer was started and runs"
        assert _viewer._listening(port) and _viewer._listening(web_port)
        # Said once, where a user in a terminal sees it: the page to open.
        link = f"http://127.0.0.1:{web_port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{port}%2Fproxy"
        err = capfd.readouterr().err
        assert link in err and str(tmp_path / "logs") in err, err
        with urllib.request.urlopen(f"http://127.0.0.1:{web_port}/", timeout=5) as page:
            assert page.status == 200 and b"<html" in page.read().lower()

        copy = live_copy(_viewer.viewer_url(port))
        env.reset(seed=0)
        fly_then_pause(env, 50)
        copy.wait_rows(recording_id, VEHICLE, 51)

        # A second env reuses the running viewer, silently.
        again = TrackEnv("hover", connection=conn, render_mode="human")
        again.close()
        assert _viewer.started_viewer(port) is viewer and viewer.poll() is None
        assert link not in capfd.readouterr().err
    finally:
        env.close()


def test_a_viewer_that_does_not_start_is_an_error_naming_its_log(
    viewer_env: tuple[int, int], monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    broken = ["/bin/sh", "-c", "echo 'viewer broke: no GPU'; exit 3", "rerun"]
    monkeypatch.setattr(_viewer, "rerun_command", lambda: broken)
    with pytest.raises(quadzen.ViewerStartFailed, match="exited with status 3") as err:
        _viewer.viewer_sink("human", None)
    assert str(tmp_path / "logs") in str(err.value) and "viewer broke: no GPU" in str(err.value)


def test_a_viewer_that_never_listens_is_stopped_and_an_error(
    viewer_env: tuple[int, int], monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    pid_file = tmp_path / "hung.pid"
    hung = ["/bin/sh", "-c", f"echo $$ > {pid_file}; exec sleep 30", "rerun"]
    monkeypatch.setattr(_viewer, "rerun_command", lambda: hung)
    monkeypatch.setattr(_viewer, "START_TIMEOUT", 0.5)
    with pytest.raises(quadzen.ViewerStartFailed, match="did not listen") as err:
        _viewer.viewer_sink("human", None)
    assert str(tmp_path / "logs") in str(err.value)
    pid = int(pid_file.read_text())
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)  # stopped, and reaped


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="a display is an X11/Wayland variable")
def test_a_native_viewer_forced_without_a_display_is_an_error_quoting_rerun(
    viewer_env: tuple[int, int], monkeypatch: pytest.MonkeyPatch
) -> None:
    for name in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("QUADZEN_VIEWER", "native")
    with pytest.raises(quadzen.ViewerStartFailed, match="DISPLAY"):
        _viewer.viewer_sink(None, "spawn")
    assert not _viewer._listening(viewer_env[0])


def test_the_viewer_is_chosen_by_display_and_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("QUADZEN_VIEWER", raising=False)
    monkeypatch.setenv("DISPLAY", ":0")
    assert _viewer.viewer_kind() == "native"
    monkeypatch.delenv("DISPLAY")
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert _viewer.viewer_kind() == ("web" if sys.platform.startswith("linux") else "native")
    monkeypatch.setenv("QUADZEN_VIEWER", "native")
    assert _viewer.viewer_kind() == "native"
    monkeypatch.setenv("QUADZEN_VIEWER", "browser")
    with pytest.raises(ValueError, match="QUADZEN_VIEWER"):
        _viewer.viewer_kind()
    monkeypatch.setenv("QUADZEN_VIEWER_PORT", "70000")
    with pytest.raises(ValueError, match="QUADZEN_VIEWER_PORT"):
        _viewer.viewer_url()


# -- who stops the viewer ------------------------------------------------------------------

# A script that makes what starts a viewer, prints the viewer's pid, and ends as it is told:
# "exit" (a normal exit), "kill" (SIGKILL, no exit handler runs) or "check_env" (gymnasium's
# checker with its defaults, which makes the env again with render_mode="human").
OWNER_SCRIPT = """
import json, os, signal, sys
import gymnasium
from gymnasium.utils.env_checker import check_env
import quadzen
from quadzen import _viewer

endpoint, server_id, how = sys.argv[1:4]
where = {"endpoint": endpoint, "server_id": server_id}
if how == "check_env":
    env = gymnasium.make("quadzen/Track-v0", scenario="hover", **where)
    check_env(env)
    env.close()
else:
    env = gymnasium.make("quadzen/Track-v0", scenario="hover", render_mode="human", **where)
    env.reset(seed=0)
    env.close()
viewer = _viewer.started_viewer()
assert viewer is not None and viewer.poll() is None, "a viewer was started and runs"
print(json.dumps({"viewer": viewer.pid}), flush=True)
if how == "kill":
    os.kill(os.getpid(), signal.SIGKILL)
"""


def _run_owner(tmp_path: Path, server: Server, how: str, env: dict[str, str]) -> int:
    """Runs the script to its end; the pid of the viewer it started."""
    script = tmp_path / "owner.py"
    script.write_text(OWNER_SCRIPT)
    proc = subprocess.run(
        [sys.executable, str(script), server.endpoint, server.server_id, how],
        capture_output=True,
        text=True,
        timeout=90,
        env=env,
        check=False,
    )
    assert proc.returncode == (-signal.SIGKILL if how == "kill" else 0), proc.stderr[-3000:]
    return int(json.loads(proc.stdout.strip().splitlines()[-1])["viewer"])


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


@pytest.fixture
def owner_env(tmp_path: Path) -> Iterator[dict[str, str]]:
    """The environment of a script that starts a web viewer on free ports; any viewer still
    alive at the end (a test that failed) is killed."""
    env = {
        **os.environ,
        "QUADZEN_VIEWER_PORT": str(free_port()),
        "QUADZEN_VIEWER_WEB_PORT": str(free_port()),
        "QUADZEN_VIEWER": "web",
        "QUADZEN_CACHE": str(tmp_path),
    }
    env.pop("QUADZEN_VIEWER_KEEP", None)
    before = set(os.listdir("/proc"))
    yield env
    for entry in set(os.listdir("/proc")) - before:
        if entry.isdigit() and any("--web-viewer-port" in a for a in _cmdline(int(entry))):
            with contextlib.suppress(OSError):
                os.killpg(int(entry), signal.SIGKILL)


def _cmdline(pid: int) -> list[str]:
    with contextlib.suppress(OSError):
        return Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace").split("\0")
    return []


@pytest.mark.parametrize("how", ["exit", "kill", "check_env"])
def test_a_viewer_started_by_a_script_ends_with_it(
    server: Server, tmp_path: Path, owner_env: dict[str, str], how: str
) -> None:
    viewer = _run_owner(tmp_path, server, how, owner_env)
    wait_until("the viewer to end with the script", lambda: not _alive(viewer), timeout=10)
    # The group's SIGTERM reaches rerun's own processes too, which may close their port a
    # moment after the process we started has gone.
    port = int(owner_env["QUADZEN_VIEWER_PORT"])
    wait_until("the viewer's port to close", lambda: not _viewer._listening(port), timeout=10)


def test_quadzen_viewer_keep_leaves_the_viewer_running(
    server: Server, tmp_path: Path, owner_env: dict[str, str]
) -> None:
    viewer = _run_owner(tmp_path, server, "exit", {**owner_env, "QUADZEN_VIEWER_KEEP": "1"})
    try:
        time.sleep(1.0)
        assert _alive(viewer), "the viewer kept on purpose outlives its script"
        assert _viewer._listening(int(owner_env["QUADZEN_VIEWER_PORT"]))
    finally:
        with contextlib.suppress(OSError):
            os.killpg(viewer, signal.SIGKILL)


def test_a_bad_quadzen_viewer_keep_names_the_variable(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("QUADZEN_VIEWER_KEEP", "yes")
    with pytest.raises(ValueError, match=r"QUADZEN_VIEWER_KEEP='yes': expected 1"):
        _viewer.keep_viewer()
