"""Several hosts on one machine, for the multi-host tests: Linux network namespaces.

``network(tmp_path)`` builds, per test, four namespaces whose names carry a random 6-hex
suffix ``S`` (so a crashed earlier run never collides with this one):

    qz-S-rt   the router host: bridge br0 = 10.213.7.1/24, ``quadzen router`` listening on
              tcp/10.213.7.1:7447
    qz-S-s0   server host 0:  eth0 = 10.213.7.10/24, ``quadzen serve --id srv-a --connect
              tcp/10.213.7.1:7447`` (listening nowhere: a server that connects listens on no port)
    qz-S-s1   server host 1:  eth0 = 10.213.7.11/24, ``srv-b`` likewise
    qz-S-cl   the client host: eth0 = 10.213.7.100/24, where client scripts run

Each leaf's ``eth0`` is one end of a veth pair; the other end, ``vS<role>`` (e.g. ``v1a2b3cs1``,
at most 15 characters), is a port of the bridge ``br0`` inside the router namespace. So the four
share one L2 segment and one /24: nothing is routed, IP forwarding stays off everywhere, and no
namespace has a link to the host's own network (the subnet cannot collide with the host's, and
the traffic never leaves the namespaces). ``lo`` is up in every namespace. ``link_down(id)``
sets the bridge port of a server down (the cable pulled at the switch): no FIN or RST reaches
anyone, so only Zenoh's lease notices.

The router and the servers get a Zenoh configuration with a short link lease
(``transport/link/tx/lease`` = ``LEASE_MS``, ``keep_alive`` 4, so a keep-alive every
``LEASE_MS / 4``). A Zenoh node announces its lease to its peers, and each peer drops the link
after that long without hearing from it: the servers' lease is what the router uses to notice a
dead server link, the router's what the servers use. Clients keep Zenoh's default (10 s); a
killed client's TCP connection is closed by its kernel, which the router sees at once.

Cleanup always happens: ``Fleet.close`` (from ``network``'s ``finally``, from an ``atexit``
handler, and on SIGTERM, which is turned into ``KeyboardInterrupt`` while a network exists)
kills every process started here, then every process still inside the namespaces (``ip netns
pids``), then deletes the namespaces, which deletes the veths and the bridge. Every child is
also started under ``setpriv --pdeathsig KILL``, so it dies with the test process even when
that is SIGKILLed; the namespaces of such a run are removed by the next run: each run writes
``/run/quadzen-netns/S.json`` (its pid, its start time and its namespaces) before it creates
anything, and a later run deletes the namespaces of a marker whose process is gone. Namespaces
without a marker are never touched, whatever their name.

Without root or without working ``ip netns``, the tests skip, loudly (a warning in pytest's
summary and a banner on stderr); with ``$CI`` set (non-empty, not ``0``/``false``) or
``QUADZEN_REQUIRE_NETNS=1`` they fail instead.

Client scripts (``run_client``, ``start_client``) are Python source run inside the client
namespace with this interpreter, after a prelude that imports ``json``, ``os``, ``sys``,
``time`` and ``quadzen`` and defines ``ROUTER`` (the router's endpoint), ``SERVERS`` (the
server ids), ``ARGS`` (the ``args`` mapping given), ``LEASE_CONFIG`` (the path of the short-lease
Zenoh file, for ``quadzen.connect(..., zenoh_config=LEASE_CONFIG)`` when a client should notice
a dead router as fast as the servers do) and ``emit(obj=None, **kw)``, which prints
one JSON object per line with ``t`` = ``time.monotonic()`` (CLOCK_MONOTONIC is system-wide, so
times compare across namespaces and with the test process). ``run_client`` returns the last
JSON object the script printed.
"""

from __future__ import annotations

import atexit
import contextlib
import json
import os
import re
import secrets
import shutil
import signal
import subprocess
import sys
import textwrap
import threading
import time
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from types import FrameType
from typing import IO, Any, NoReturn, TypeVar

import pytest

from conftest import BINARY

SUBNET = "10.213.7"
PREFIX = 24
ROUTER_IP = f"{SUBNET}.1"
CLIENT_IP = f"{SUBNET}.100"
ROUTER_PORT = 7447
LEASE_MS = 2000
KEEP_ALIVE = 4
SERVER_IDS = ("srv-a", "srv-b")
MARKER_DIR = Path("/run/quadzen-netns")
PYTHON = sys.executable

_NS_NAME = re.compile(r"qz-[0-9a-f]{6}-(rt|cl|s[0-9])")
_SUFFIX = re.compile(r"[0-9a-f]{6}")

T = TypeVar("T")


def server_ip(index: int) -> str:
    return f"{SUBNET}.{10 + index}"


class NetnsUnavailable(UserWarning):
    """The multi-host tests could not build their namespaces and were skipped."""


def must_run() -> bool:
    """Whether a missing netns capability fails the tests rather than skipping them."""
    ci = os.environ.get("CI", "").strip().lower()
    return ci not in ("", "0", "false", "no") or os.environ.get("QUADZEN_REQUIRE_NETNS") == "1"


def unavailable(reason: str) -> NoReturn:
    msg = (
        f"MULTI-HOST TESTS NOT RUN: {reason}. They need root and `ip netns` (iproute2); "
        "set CI=1 or QUADZEN_REQUIRE_NETNS=1 to make this a failure"
    )
    if must_run():
        pytest.fail(msg, pytrace=False)
    bar = "!" * 100
    print(f"\n{bar}\n{msg}\n{bar}", file=sys.__stderr__, flush=True)
    warnings.warn(NetnsUnavailable(msg), stacklevel=2)
    pytest.skip(msg)


def _run(argv: Sequence[str], timeout: float = 10.0, check: bool = True) -> subprocess.CompletedProcess[str]:
    """A short command (``ip``, ``ss``), bounded in time; raises with its stderr on failure."""
    out = subprocess.run(
        list(argv), capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL
    )
    if check and out.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)}: exit {out.returncode}: {out.stderr.strip()}")
    return out


def poll(check: Callable[[], T | None], timeout: float, what: str, interval: float = 0.05) -> T:
    """``check()``'s first result that is not None, or AssertionError after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while True:
        got = check()
        if got is not None:
            return got
        if time.monotonic() >= deadline:
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(interval)


# -- markers and stale namespaces ---------------------------------------------------------


def _start_time(pid: int) -> str | None:
    """The process's start time in clock ticks since boot (tells a pid from its reuse)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat.rsplit(")", 1)[1].split()[19]


def _namespaces() -> set[str]:
    out = _run(["ip", "netns", "list"], check=False).stdout
    return {line.split()[0] for line in out.splitlines() if line.strip()}


def _kill_namespace_processes(ns: str) -> None:
    """SIGKILLs every process inside ``ns`` (which must be one of ours) and waits for them."""
    for _ in range(3):
        out = _run(["ip", "netns", "pids", ns], check=False)
        pids = [int(p) for p in out.stdout.split() if p.isdigit()]
        if not pids:
            return
        for pid in pids:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        deadline = time.monotonic() + 2.0
        while any(_start_time(p) is not None for p in pids) and time.monotonic() < deadline:
            time.sleep(0.02)


def _delete_namespace(ns: str) -> None:
    assert _NS_NAME.fullmatch(ns), ns
    _kill_namespace_processes(ns)
    if ns in _namespaces():
        _run(["ip", "netns", "del", ns], check=False)


def clean_stale() -> list[str]:
    """Deletes the namespaces of earlier runs whose process is gone: only those a marker in
    ``MARKER_DIR`` names, and only names of our pattern. Returns the names deleted."""
    deleted: list[str] = []
    if not MARKER_DIR.is_dir():
        return deleted
    for marker in MARKER_DIR.glob("*.json"):
        if not _SUFFIX.fullmatch(marker.stem):
            continue
        try:
            info = json.loads(marker.read_text())
            pid, start, names = int(info["pid"]), str(info["start"]), list(info["namespaces"])
        except (OSError, ValueError, KeyError, TypeError):
            continue
        if _start_time(pid) == start:
            continue  # its run is alive (another pytest at the same time)
        existing = _namespaces()
        for ns in names:
            ours = isinstance(ns, str) and _NS_NAME.fullmatch(ns) and ns.startswith(f"qz-{marker.stem}-")
            if ours and ns in existing:
                _delete_namespace(ns)
                deleted.append(ns)
        marker.unlink(missing_ok=True)
    return deleted


# -- cleanup on exit and SIGTERM ----------------------------------------------------------

_LIVE: set[Fleet] = set()
_previous_sigterm: Any = None


def _close_all() -> None:
    for fleet in list(_LIVE):
        fleet.close()


atexit.register(_close_all)


def _on_sigterm(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def _track(fleet: Fleet) -> None:
    global _previous_sigterm
    if not _LIVE and threading.current_thread() is threading.main_thread():
        current = signal.getsignal(signal.SIGTERM)
        if current in (signal.SIG_DFL, None):
            _previous_sigterm = current
            signal.signal(signal.SIGTERM, _on_sigterm)
    _LIVE.add(fleet)


def _untrack(fleet: Fleet) -> None:
    global _previous_sigterm
    _LIVE.discard(fleet)
    if not _LIVE and _previous_sigterm is not None and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _previous_sigterm)
        _previous_sigterm = None


# -- client processes ---------------------------------------------------------------------

PRELUDE = """\
import json, os, sys, time
import quadzen
ROUTER = os.environ["QZ_ROUTER"]
SERVERS = json.loads(os.environ["QZ_SERVERS"])
ARGS = json.loads(os.environ["QZ_ARGS"])
LEASE_CONFIG = os.environ["QZ_LEASE_CONFIG"]
def emit(obj=None, **kw):
    print(json.dumps({"t": time.monotonic(), **(obj or {}), **kw}), flush=True)
"""


class ClientProcess(subprocess.Popen[bytes]):
    """A client script running in the client namespace; its stdout (JSON lines) and stderr go
    to files, read with ``lines``, ``wait_for`` and ``result``."""

    name: str
    stdout_path: Path
    stderr_path: Path

    def __init__(self, argv: Sequence[str], **kwargs: Any) -> None:
        super().__init__(list(argv), **kwargs)
        self._read = 0
        self._parsed: list[dict[str, Any]] = []

    def lines(self) -> list[dict[str, Any]]:
        """The JSON objects the script printed so far, in order (other lines are skipped;
        the file is read on from where the last call stopped)."""
        with self.stdout_path.open("rb") as f:
            f.seek(self._read)
            chunk = f.read()
        complete = chunk[: chunk.rfind(b"\n") + 1]
        self._read += len(complete)
        for line in complete.splitlines():
            try:
                obj = json.loads(line)
            except ValueError:
                continue
            if isinstance(obj, dict):
                self._parsed.append(obj)
        return list(self._parsed)

    def stderr_text(self) -> str:
        return self.stderr_path.read_text(errors="replace")

    def diagnostics(self) -> str:
        out, err = self.stdout_path.read_text(errors="replace"), self.stderr_text()
        head = f"client {self.name} (exit {self.poll()}):"
        return f"{head}\n--- stdout\n{out[-3000:]}\n--- stderr\n{err[-3000:]}"

    def wait_for(self, pred: Callable[[dict[str, Any]], bool], timeout: float, what: str) -> dict[str, Any]:
        """The first line satisfying ``pred``; AssertionError after ``timeout`` s or if the
        script exits without printing one."""
        deadline = time.monotonic() + timeout
        while True:
            exited = self.poll() is not None
            for line in self.lines():
                if pred(line):
                    return line
            if exited:
                raise AssertionError(f"{what}: the client exited first\n{self.diagnostics()}")
            if time.monotonic() >= deadline:
                raise AssertionError(
                    f"timed out after {timeout:g} s waiting for {what}\n{self.diagnostics()}"
                )
            time.sleep(0.02)

    def result(self, timeout: float) -> dict[str, Any]:
        """The last JSON object printed, once the script exits 0 (killed after ``timeout`` s)."""
        try:
            self.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            self.wait()
            raise AssertionError(f"client {self.name} ran over {timeout:g} s\n{self.diagnostics()}") from None
        lines = self.lines()
        if self.returncode != 0 or not lines:
            raise AssertionError(f"client {self.name} failed\n{self.diagnostics()}")
        return lines[-1]


WATCH_SCRIPT = """\
import dataclasses, threading
import zenoh
lock = threading.Lock()
def out(**kw):
    with lock:
        emit(**kw)
def on_token(sample):
    out(kind="token", id=str(sample.key_expr).rsplit("/", 1)[-1], alive=sample.kind == zenoh.SampleKind.PUT)
cfg = {"mode": "client", "connect": {"endpoints": [ROUTER]}, "scouting": {"multicast": {"enabled": False}}}
session = zenoh.open(zenoh.Config.from_json5(json.dumps(cfg)))
sub = session.liveliness().declare_subscriber(quadzen._wire.server_token_key("*"), on_token, history=True)
deadline = time.monotonic() + ARGS["timeout"]
conn = None
while conn is None:
    try:
        conn = quadzen.connect(ROUTER, server_id=ARGS["via"], timeout=1.0)
    except quadzen.ServerUnavailable:
        if time.monotonic() > deadline:
            raise
        time.sleep(0.1)
while True:
    listed = quadzen.servers(conn, timeout=ARGS["poll_timeout"])
    out(kind="servers", servers={s.id: dataclasses.asdict(s) for s in listed})
    time.sleep(ARGS["interval"])
"""


class Watcher:
    """A client in the client namespace that prints every change of the servers' liveliness
    tokens (a liveliness subscriber of its own) and, every ``interval`` s, what
    ``quadzen.servers`` lists (id -> ServerInfo fields)."""

    def __init__(self, proc: ClientProcess) -> None:
        self.proc = proc

    def wait_servers(
        self,
        pred: Callable[[dict[str, dict[str, Any]]], bool],
        timeout: float,
        what: str,
        since: float = 0.0,
    ) -> tuple[float, dict[str, dict[str, Any]]]:
        """The time and listing of the first poll, made at or after ``since`` (monotonic),
        whose listing satisfies ``pred``."""
        line = self.proc.wait_for(
            lambda ln: ln.get("kind") == "servers" and ln["t"] >= since and pred(ln["servers"]), timeout, what
        )
        return float(line["t"]), line["servers"]

    def wait_token(self, server_id: str, alive: bool, timeout: float, since: float = 0.0) -> float:
        """When the watcher saw ``server_id``'s token appear (``alive``) or go."""
        line = self.proc.wait_for(
            lambda ln: (
                ln.get("kind") == "token"
                and ln["t"] >= since
                and ln["id"] == server_id
                and ln["alive"] is alive
            ),
            timeout,
            f"the token of {server_id} {'appearing' if alive else 'going'}",
        )
        return float(line["t"])


# -- the network ----------------------------------------------------------------------------


class Fleet:
    """The router, the servers and the client namespace of one test; see the module doc."""

    def __init__(
        self,
        tmp: Path,
        servers: Sequence[str] = SERVER_IDS,
        server_args: Mapping[str, Sequence[str]] | None = None,
        lease_ms: int = LEASE_MS,
    ) -> None:
        assert 1 <= len(servers) <= 10 and len(set(servers)) == len(servers), servers
        self.suffix = secrets.token_hex(3)
        self.tmp = tmp / f"netns-{self.suffix}"
        self.router_endpoint = f"tcp/{ROUTER_IP}:{ROUTER_PORT}"
        self.servers: tuple[str, ...] = tuple(servers)
        self.lease_ms = lease_ms
        self._server_role = {sid: f"s{i}" for i, sid in enumerate(self.servers)}
        self._server_args = {sid: tuple((server_args or {}).get(sid, ())) for sid in self.servers}
        roles = ["rt", *self._server_role.values(), "cl"]
        self.ns: dict[str, str] = {role: f"qz-{self.suffix}-{role}" for role in roles}
        self.router_ns, self.client_ns = self.ns["rt"], self.ns["cl"]
        self.zenoh_config = self.tmp / "zenoh-lease.json5"
        self.timings: dict[str, float] = {}
        self._procs: list[subprocess.Popen[bytes]] = []
        self._logs: list[IO[bytes]] = []
        self._router: subprocess.Popen[bytes] | None = None
        self._server_procs: dict[str, subprocess.Popen[bytes]] = {}
        self._starts: dict[str, int] = {}
        self._marker = MARKER_DIR / f"{self.suffix}.json"
        self._clients = 0
        self._closed = False
        assert BINARY and Path(BINARY).is_file(), f"no quadzen binary ({BINARY!r}); run `make build`"
        self.binary: str = BINARY
        self._pdeathsig = ["setpriv", "--pdeathsig", "KILL"] if shutil.which("setpriv") else []

    # -- building and tearing down --------------------------------------------------------

    def server_ns(self, server_id: str) -> str:
        return self.ns[self._server_role[server_id]]

    def port(self, server_id: str) -> str:
        """The server's bridge port in the router namespace."""
        return f"v{self.suffix}{self._server_role[server_id]}"

    def open(self) -> Fleet:
        t0 = time.monotonic()
        self.tmp.mkdir(parents=True, exist_ok=True)
        MARKER_DIR.mkdir(parents=True, exist_ok=True)
        start = _start_time(os.getpid())
        self._marker.write_text(
            json.dumps({"pid": os.getpid(), "start": start, "namespaces": list(self.ns.values())})
        )
        first = _run(["ip", "netns", "add", self.router_ns], check=False)
        if first.returncode != 0:
            unavailable(f"`ip netns add {self.router_ns}` failed: {first.stderr.strip()}")
        rt = ["ip", "-n", self.router_ns]
        _run([*rt, "link", "set", "lo", "up"])
        _run([*rt, "link", "add", "br0", "type", "bridge"])
        _run([*rt, "addr", "add", f"{ROUTER_IP}/{PREFIX}", "dev", "br0"])
        _run([*rt, "link", "set", "br0", "up"])
        ips = {role: server_ip(int(role[1:])) for role in self._server_role.values()} | {"cl": CLIENT_IP}
        for role, ip in ips.items():
            ns, port = self.ns[role], f"v{self.suffix}{role}"
            assert len(port) <= 15
            _run(["ip", "netns", "add", ns])
            _run([*rt, "link", "add", port, "type", "veth", "peer", "name", "eth0", "netns", ns])
            _run([*rt, "link", "set", port, "master", "br0", "up"])
            _run(["ip", "-n", ns, "link", "set", "lo", "up"])
            _run(["ip", "-n", ns, "addr", "add", f"{ip}/{PREFIX}", "dev", "eth0"])
            _run(["ip", "-n", ns, "link", "set", "eth0", "up"])
        self.timings["namespaces"] = time.monotonic() - t0

        self.zenoh_config.write_text(
            json.dumps({"transport": {"link": {"tx": {"lease": self.lease_ms, "keep_alive": KEEP_ALIVE}}}})
        )
        t1 = time.monotonic()
        self._start_router()
        self.timings["router"] = time.monotonic() - t1
        t2 = time.monotonic()
        for sid in self.servers:
            self._start_server(sid)
        self.timings["servers_listed"] = self.wait_listed(set(self.servers), timeout=30.0)
        self.timings["servers_started"] = time.monotonic() - t2
        self.timings["setup"] = time.monotonic() - t0
        return self

    def close(self) -> None:
        """Kills every process, deletes every namespace. Idempotent; never raises."""
        if self._closed:
            return
        self._closed = True
        for proc in reversed(self._procs):
            with contextlib.suppress(Exception):
                if proc.poll() is None:
                    proc.kill()
                proc.wait(timeout=5)
        for ns in self.ns.values():
            with contextlib.suppress(Exception):
                _delete_namespace(ns)
        for log in self._logs:
            with contextlib.suppress(Exception):
                log.close()
        left = _namespaces() & set(self.ns.values())
        if not left:
            self._marker.unlink(missing_ok=True)
        else:
            print(f"netns: could not delete {sorted(left)}", file=sys.__stderr__)
        _untrack(self)

    def __enter__(self) -> Fleet:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- processes ------------------------------------------------------------------------

    def start(
        self,
        ns: str,
        argv: Sequence[str],
        log_name: str,
        env: Mapping[str, str] | None = None,
        cls: type[subprocess.Popen[bytes]] = subprocess.Popen,
    ) -> subprocess.Popen[bytes]:
        """``argv`` inside namespace ``ns``, its stdout in ``tmp/<log_name>.out`` and stderr in
        ``.err``; killed at cleanup (and with the test process)."""
        assert ns in self.ns.values(), ns
        assert not self._closed
        out = (self.tmp / f"{log_name}.out").open("wb")
        err = (self.tmp / f"{log_name}.err").open("wb")
        self._logs += [out, err]
        proc = cls(
            [*self._pdeathsig, "ip", "netns", "exec", ns, *argv],
            stdin=subprocess.DEVNULL,
            stdout=out,
            stderr=err,
            env={**os.environ, **(env or {})},
        )
        self._procs.append(proc)
        return proc

    def log(self, log_name: str) -> str:
        """A process's stdout and stderr, by the ``log_name`` it was started with."""
        return "".join(
            (self.tmp / f"{log_name}{ext}").read_text(errors="replace")
            for ext in (".out", ".err")
            if (self.tmp / f"{log_name}{ext}").exists()
        )

    def _start_router(self) -> None:
        argv = [self.binary, "router", "--listen", self.router_endpoint]
        argv += ["--zenoh-config", str(self.zenoh_config)]
        self._router = proc = self.start(self.router_ns, argv, "router")

        def listening() -> bool | None:
            if proc.poll() is not None:
                raise AssertionError(f"the router exited {proc.returncode}:\n{self.log('router')}")
            ss = _run(["ip", "netns", "exec", self.router_ns, "ss", "-Hltn", f"sport = :{ROUTER_PORT}"])
            return True if ss.stdout.strip() else None

        poll(listening, 10.0, "the router to listen")

    def _start_server(self, server_id: str) -> subprocess.Popen[bytes]:
        argv = [
            self.binary,
            "serve",
            "--id",
            server_id,
            "--connect",
            self.router_endpoint,
            "--zenoh-config",
            str(self.zenoh_config),
            "--recordings-dir",
            str(self.tmp / server_id / "recordings"),
            *self._server_args[server_id],
        ]
        starts = self._starts[server_id] = self._starts.get(server_id, 0) + 1
        name = server_id if starts == 1 else f"{server_id}.{starts}"
        proc = self.start(self.server_ns(server_id), argv, name)
        self._server_procs[server_id] = proc
        return proc

    def server_log(self, server_id: str) -> str:
        """The log of the server's latest start."""
        starts = self._starts.get(server_id, 0)
        return self.log(server_id if starts <= 1 else f"{server_id}.{starts}")

    def router_log(self) -> str:
        return self.log("router")

    def server_process(self, server_id: str) -> subprocess.Popen[bytes]:
        return self._server_procs[server_id]

    def kill_server(self, server_id: str, sig: int = signal.SIGKILL) -> None:
        """Sends ``sig`` to the server and waits for it to exit."""
        proc = self._server_procs[server_id]
        if proc.poll() is None:
            proc.send_signal(sig)
            proc.wait(timeout=10)

    def restart_server(self, server_id: str, wait: bool = True, timeout: float = 20.0) -> float | None:
        """Kills the server if it runs and starts it again; with ``wait``, returns once a client
        lists it, with how long that took."""
        self.kill_server(server_id)
        t0 = time.monotonic()
        self._start_server(server_id)
        if not wait:
            return None
        expected = {sid for sid, p in self._server_procs.items() if p.poll() is None}
        self.wait_listed(expected, timeout=timeout, via=server_id)
        return time.monotonic() - t0

    # -- links ----------------------------------------------------------------------------

    def link_down(self, server_id: str, side: str = "router") -> None:
        """Cuts the server host's link: its bridge port in the router namespace (``side=
        "router"``, the cable pulled at the switch) or its own eth0 (``"server"``)."""
        self._link(server_id, side, "down")

    def link_up(self, server_id: str, side: str = "router") -> None:
        self._link(server_id, side, "up")

    def _link(self, server_id: str, side: str, state: str) -> None:
        if side == "router":
            _run(["ip", "-n", self.router_ns, "link", "set", self.port(server_id), state])
        elif side == "server":
            _run(["ip", "-n", self.server_ns(server_id), "link", "set", "eth0", state])
        else:
            raise ValueError(f"side {side!r}: expected 'router' or 'server'")

    def exec(self, ns: str, argv: Sequence[str], timeout: float = 10.0) -> subprocess.CompletedProcess[str]:
        """A short command inside ``ns`` (e.g. ``ss -tn``), bounded in time."""
        assert ns in self.ns.values(), ns
        return _run(["ip", "netns", "exec", ns, *argv], timeout=timeout, check=False)

    # -- clients --------------------------------------------------------------------------

    def start_client(
        self, script: str, args: Mapping[str, Any] | None = None, name: str | None = None
    ) -> ClientProcess:
        """``script`` (after the prelude of the module doc) running in the client namespace."""
        self._clients += 1
        name = name or f"client{self._clients}"
        path = self.tmp / f"{name}.py"
        path.write_text(PRELUDE + textwrap.dedent(script))
        env = {
            "QZ_ROUTER": self.router_endpoint,
            "QZ_SERVERS": json.dumps(list(self.servers)),
            "QZ_ARGS": json.dumps(dict(args or {})),
            "QZ_LEASE_CONFIG": str(self.zenoh_config),
            "PYTHONUNBUFFERED": "1",
        }
        proc = self.start(self.client_ns, [PYTHON, str(path)], name, env=env, cls=ClientProcess)
        assert isinstance(proc, ClientProcess)
        proc.name = name
        proc.stdout_path, proc.stderr_path = self.tmp / f"{name}.out", self.tmp / f"{name}.err"
        return proc

    def run_client(
        self,
        script: str,
        timeout: float = 30.0,
        args: Mapping[str, Any] | None = None,
        name: str | None = None,
    ) -> dict[str, Any]:
        """Runs ``script`` in the client namespace to its end; returns the last JSON object it
        printed (AssertionError with its output if it fails or runs over ``timeout`` s)."""
        return self.start_client(script, args, name).result(timeout)

    def start_watcher(
        self, via: str | None = None, interval: float = 0.1, poll_timeout: float = 0.5, timeout: float = 20.0
    ) -> Watcher:
        """A ``Watcher`` connected through the router (``via`` is the server its connection
        says hello to: the first by default)."""
        args = {
            "via": via or self.servers[0],
            "interval": interval,
            "poll_timeout": poll_timeout,
            "timeout": timeout,
        }
        return Watcher(self.start_client(WATCH_SCRIPT, args, name=f"watcher{self._clients + 1}"))

    def wait_listed(self, expected: set[str], timeout: float = 20.0, via: str | None = None) -> float:
        """Waits until a client in the client namespace lists exactly ``expected``; returns how
        long that took from now (including the client's start, about a second)."""
        assert expected, "name at least one server to connect through"
        t0 = time.monotonic()
        args = {"expected": sorted(expected), "via": via or sorted(expected)[0], "timeout": timeout}
        out = self.run_client(WAIT_LISTED_SCRIPT, timeout=timeout + 10, args=args, name=None)
        if not out["ok"]:
            raise AssertionError(
                f"a client lists {out['ids']}, not {sorted(expected)}, after {timeout:g} s\n"
                + "\n".join(f"--- {sid}\n{self.server_log(sid)[-2000:]}" for sid in self.servers)
            )
        return time.monotonic() - t0


WAIT_LISTED_SCRIPT = """\
deadline = time.monotonic() + ARGS["timeout"]
conn = None
while conn is None:
    try:
        conn = quadzen.connect(ROUTER, server_id=ARGS["via"], timeout=1.0)
    except quadzen.ServerUnavailable:
        if time.monotonic() > deadline:
            emit(ok=False, ids=[], error="no hello from " + ARGS["via"])
            sys.exit(0)
        time.sleep(0.1)
while True:
    ids = sorted(s.id for s in quadzen.servers(conn, timeout=1.0))
    if ids == ARGS["expected"] or time.monotonic() > deadline:
        break
    time.sleep(0.05)
conn.close()
emit(ok=ids == ARGS["expected"], ids=ids)
"""


@contextlib.contextmanager
def network(
    tmp: Path,
    servers: Sequence[str] = SERVER_IDS,
    server_args: Mapping[str, Sequence[str]] | None = None,
    lease_ms: int = LEASE_MS,
) -> Iterator[Fleet]:
    """The router, ``servers`` (ids) and the client namespace, up and listed; everything is
    removed on exit, whatever happened. Skips (or fails, see ``must_run``) without netns."""
    if os.geteuid() != 0:
        unavailable(f"not root (euid {os.geteuid()})")
    if shutil.which("ip") is None:
        unavailable("no `ip` command (install iproute2)")
    assert BINARY and Path(BINARY).is_file(), (
        f"no quadzen binary (QUADZEN_SERVER={BINARY!r}); run `make build`"
    )
    stale = clean_stale()
    if stale:
        print(f"netns: deleted the namespaces of a dead earlier run: {stale}", file=sys.__stderr__)
    fleet = Fleet(tmp, servers, server_args, lease_ms)
    _track(fleet)
    try:
        fleet.open()
        yield fleet
    except (Exception, KeyboardInterrupt):
        print(f"netns: the logs of every process are in {fleet.tmp}", file=sys.stderr)
        raise
    finally:
        fleet.close()
