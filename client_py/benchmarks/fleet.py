"""Fleet benchmark of quadzen (issue 13, items 7 and 8): one vector env spread over K servers
behind one ``quadzen router``, all on 127.0.0.1.

    ~/.cache/quadzen/venv/bin/python client_py/benchmarks/fleet.py            # about 2.5 minutes
    ~/.cache/quadzen/venv/bin/python client_py/benchmarks/fleet.py --quick    # about 15 s

It starts one router and 16 servers (``quadzen serve --id fleet-NN --connect ROUTER --threads 1``,
which listen nowhere themselves, so every byte goes through the router), connects one client to
the router, and measures, in one run:

1. Throughput, env-steps/s, of ``TrackVectorEnv(1024, "train_random", servers=[...])`` on K = 1
   and K = 2 servers: plain ``step``; ``step_async`` + ``step_wait`` with nothing in between;
   ``step`` followed by a fixed numpy stand-in for a policy (a 35-256-256-4 tanh MLP on the last
   observations, one BLAS thread); and ``step_async``, the same policy, ``step_wait`` (the
   policy's work overlaps the servers' step: it does not use this step's result, as for a second
   env batch or a learner update). Beside them the in-process Rust rate (example
   ``batch_throughput`` of quadzen-sim, no network) on one rayon thread (= one ``--threads 1``
   server) and on two, and the ratio K = 2 / K = 1 (issue target: at least 1.6).
2. Bytes per env-step: the step request and reply payloads (the encoded request, the reply
   bytes of each shard), and the TCP payload bytes actually moved, from ``ss -tin``
   ``bytes_sent``/``bytes_received`` deltas of the client's and the router's sockets over a
   counted number of steps.
3. The K curve: the latency of one synchronous ``step`` (median, p90) at a fixed total N (512 and
   64) on K = 1, 2, 4, 8, 16 servers, split into sending (encoding and K queries) and gathering
   (waiting for, decoding and concatenating K replies; timed by wrapping the handle's own
   ``send_step`` and ``_gather`` on the instance), with the client-only cost of decoding and
   concatenating K replies measured apart, the CPU time per step of the client, router and
   servers, the time to make the env and its first step. Also: discovery (from spawning the 16
   servers to ``quadzen.servers`` listing them all), the router's open file descriptors, and the
   processes' RSS.

Each configuration makes its own vector env (closed after it). A shared 2-core machine is noisy,
so everything runs in several rounds, with the configurations interleaved within a round (their
order reversed every other round); the tables give the best round and every round. Every loop is
bounded in count and time; the router and servers are always stopped, also on SIGTERM (and, on
Linux, when this process dies: parent-death signal).

The server binary is ``$QUADZEN_SERVER`` or ``~/.cache/quadzen/target/release/quadzen``; the
example is built, if missing and with ``--build``, by
``CARGO_TARGET_DIR=~/.cache/quadzen/target cargo build --release --locked -p quadzen-sim --examples``.
"""

from __future__ import annotations

import os

# Before numpy loads OpenBLAS: the stand-in policy runs on one core, as a policy thread would,
# instead of spreading over both cores the servers need.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import ctypes
import datetime
import json
import math
import re
import resource
import shlex
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import numpy.typing as npt
from throughput import bounded_loop, cpu_seconds, free_port, machine

import quadzen
from quadzen import _wire
from quadzen._handle import PendingBatch
from quadzen._server_link import PendingReply
from quadzen._shards import ShardedHandle
from quadzen.vector import TrackVectorEnv

REPO = Path(__file__).resolve().parents[2]
CACHE = Path.home() / ".cache" / "quadzen"
TARGET_DIR = Path(os.environ.get("CARGO_TARGET_DIR", str(CACHE / "target")))
SERVER = os.environ.get("QUADZEN_SERVER", str(CACHE / "target" / "release" / "quadzen"))
EXAMPLE = TARGET_DIR / "release" / "examples" / "batch_throughput"
BUILD_EXAMPLE = ["cargo", "build", "--release", "--locked", "-p", "quadzen-sim", "--examples"]
SCENARIO = "train_random"
SCENARIO_FILE = REPO / "scenarios" / f"{SCENARIO}.toml"
KS = (1, 2, 4, 8, 16)
START_TIMEOUT_S = 30.0
WARMUP_STEPS = 10
#: Other tenants' CPU (cores) under which a round counts as quiet in the summary.
QUIET_OTHERS = 0.25
Float32s = npt.NDArray[np.float32]


# ---- processes ----------------------------------------------------------------------------


def _die_with_parent() -> None:
    """In the child, before exec: SIGTERM when this benchmark dies (Linux ``prctl``)."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


@dataclass
class Proc:
    name: str
    popen: subprocess.Popen[bytes]
    log: IO[bytes]

    @property
    def pid(self) -> int:
        return self.popen.pid

    def check_alive(self) -> None:
        if self.popen.poll() is not None:
            raise RuntimeError(f"{self.name} exited with {self.popen.returncode}: {self.log_tail()}")

    def log_tail(self) -> str:
        self.log.flush()
        self.log.seek(0)
        return self.log.read()[-2000:].decode(errors="replace")


@contextmanager
def processes() -> Iterator[list[Proc]]:
    """A list to start processes into (``spawn``); on exit all get SIGTERM at once, then
    SIGKILL after 5 s."""
    procs: list[Proc] = []
    try:
        yield procs
    finally:
        for p in procs:
            if p.popen.poll() is None:
                p.popen.terminate()
        deadline = time.monotonic() + 5.0
        for p in procs:
            try:
                p.popen.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.popen.kill()
                p.popen.wait(timeout=5)
            if p.popen.returncode not in (0, -signal.SIGTERM):
                print(f"# {p.name} exited with {p.popen.returncode}: {p.log_tail()}", file=sys.stderr)
            p.log.close()


def spawn(procs: list[Proc], args: Sequence[str], name: str) -> Proc:
    """Starts ``args`` (output to a temporary file) and records it in ``procs``. Called before
    any Zenoh session exists in this process, so ``preexec_fn`` runs in a single-threaded
    parent."""
    # Closed by ``processes`` when it stops the process.
    log = tempfile.TemporaryFile(prefix=f"quadzen-fleet-{name}-")  # noqa: SIM115
    popen = subprocess.Popen(
        list(args),
        stdin=subprocess.DEVNULL,
        stdout=log,
        stderr=log,
        preexec_fn=_die_with_parent if sys.platform == "linux" else None,
    )
    proc = Proc(name, popen, log)
    procs.append(proc)
    return proc


def wait_listening(port: int, proc: Proc) -> None:
    deadline = time.monotonic() + START_TIMEOUT_S
    while True:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=1.0):
                return
        except OSError:
            proc.check_alive()
            if time.monotonic() > deadline:
                raise RuntimeError(f"{proc.name} did not listen on port {port}") from None
            time.sleep(0.02)


# ---- /proc and ss -------------------------------------------------------------------------


def status_field(pid: int, key: str) -> int:
    """An integer field of ``/proc/<pid>/status`` (``VmRSS`` in kB, ``Threads``); -1 if absent."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith(f"{key}:"):
                return int(line.split()[1])
    except OSError:
        pass
    return -1


def fd_count(pid: int) -> int:
    try:
        return len(os.listdir(f"/proc/{pid}/fd"))
    except OSError:
        return -1


def machine_cpu() -> tuple[float, float]:
    """CPU seconds of the whole machine so far, all cores (``/proc/stat``): busy (user, nice,
    system, irq, softirq) and stolen by the hypervisor; NaN elsewhere."""
    try:
        v = [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:9]]
    except (OSError, ValueError):
        return float("nan"), float("nan")
    hz = os.sysconf("SC_CLK_TCK")
    user, nice, system, _idle, _iowait, irq, softirq, steal = v
    return (user + nice + system + irq + softirq) / hz, steal / hz


@dataclass(frozen=True)
class CpuSnap:
    """CPU seconds so far: this client (all its threads), the router, each server, the machine."""

    wall: float
    client: float
    router: float
    servers: tuple[float, ...]
    machine: float
    steal: float


@dataclass(frozen=True)
class CpuUse:
    """CPU seconds between two snapshots; ``servers`` of the K in use, ``others`` what the rest
    of the machine (other tenants) used, ``steal`` what the hypervisor took."""

    wall: float
    client: float
    router: float
    servers: float
    others: float
    steal: float

    @staticmethod
    def between(a: CpuSnap, b: CpuSnap, k: int) -> CpuUse:
        all_servers = sum(b.servers) - sum(a.servers)
        ours = (b.client - a.client) + (b.router - a.router) + all_servers
        return CpuUse(
            wall=b.wall - a.wall,
            client=b.client - a.client,
            router=b.router - a.router,
            servers=sum(b.servers[i] - a.servers[i] for i in range(k)),
            others=max(0.0, (b.machine - a.machine) - ours),
            steal=b.steal - a.steal,
        )

    def cores(self) -> str:
        """client / router / servers / others, as cores busy."""
        w = self.wall
        return (
            f"{self.client / w:.2f} / {self.router / w:.2f} / {self.servers / w:.2f} / {self.others / w:.2f}"
        )


SocketKey = tuple[int, str, str]


def tcp_counters(port: int) -> dict[SocketKey, tuple[int, int]] | None:
    """(pid, local, peer) -> (bytes_sent, bytes_received) of every established TCP socket to or
    from ``port`` (``ss -tinp``; the pids need the right to see the sockets' owners). None when
    ``ss`` is missing or shows no owners."""
    try:
        out = subprocess.run(
            ["ss", "-tinpH", "state", "established", f"( sport = :{port} or dport = :{port} )"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    entries: list[str] = []
    for line in out.splitlines():
        if line[:1].isspace() and entries:
            entries[-1] += " " + line
        elif line.strip():
            entries.append(line)
    counters: dict[SocketKey, tuple[int, int]] = {}
    for e in entries:
        pid = re.search(r"pid=(\d+)", e)
        if pid is None:
            continue
        addrs = re.findall(r"\d+\.\d+\.\d+\.\d+:\d+", e)
        sent = re.search(r"bytes_sent:(\d+)", e)
        recv = re.search(r"bytes_received:(\d+)", e)
        key = (int(pid.group(1)), addrs[0] if addrs else "?", addrs[1] if len(addrs) > 1 else "?")
        counters[key] = (int(sent.group(1)) if sent else 0, int(recv.group(1)) if recv else 0)
    return counters or None


def tcp_delta(
    before: dict[SocketKey, tuple[int, int]], after: dict[SocketKey, tuple[int, int]], pid: int
) -> tuple[int, int]:
    """Bytes sent and received by ``pid``'s sockets between two ``tcp_counters``."""
    sent = recv = 0
    for key, (s1, r1) in after.items():
        if key[0] == pid:
            s0, r0 = before.get(key, (0, 0))
            sent, recv = sent + s1 - s0, recv + r1 - r0
    return sent, recv


# ---- the fleet ----------------------------------------------------------------------------


@dataclass
class Fleet:
    """A router, the servers behind it, and the client's connection."""

    endpoint: str
    port: int
    router: Proc
    servers: list[Proc]
    ids: list[str]
    conn: quadzen.Connection
    discovery: dict[str, float] = field(default_factory=dict)

    def server_pids(self, k: int) -> list[int]:
        return [p.pid for p in self.servers[:k]]

    def cpu(self) -> CpuSnap:
        machine, steal = machine_cpu()
        return CpuSnap(
            wall=time.perf_counter(),
            client=time.process_time(),
            router=cpu_seconds(self.router.pid),
            servers=tuple(cpu_seconds(p.pid) for p in self.servers),
            machine=machine,
            steal=steal,
        )

    def check_alive(self) -> None:
        self.router.check_alive()
        for s in self.servers:
            s.check_alive()


@contextmanager
def fleet(count: int) -> Iterator[Fleet]:
    """Starts the router and ``count`` servers, connects, and times discovery; always stops
    them."""
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    ids = [f"fleet-{i:02d}" for i in range(count)]
    with processes() as procs:
        router = spawn(procs, [SERVER, "router", "--listen", endpoint], "router")
        wait_listening(port, router)
        t0 = time.monotonic()
        servers = [
            spawn(procs, [SERVER, "serve", "--id", sid, "--connect", endpoint, "--threads", "1"], sid)
            for sid in ids
        ]
        spawned = time.monotonic() - t0
        conn = connect_when_up(endpoint, [router, *servers])
        try:
            connected = time.monotonic() - t0
            first = float("nan")
            while True:
                listed = quadzen.servers(conn, timeout=2.0)
                if listed and math.isnan(first):
                    first = time.monotonic() - t0
                if len(listed) >= count:
                    break
                for p in (router, *servers):
                    p.check_alive()
                if time.monotonic() - t0 > START_TIMEOUT_S:
                    raise RuntimeError(
                        f"only {len(listed)} of {count} servers listed: {[s.id for s in listed]}"
                    )
                time.sleep(0.05)
            all_listed = time.monotonic() - t0
            calls = []
            for _ in range(7):
                c0 = time.perf_counter()
                quadzen.servers(conn, timeout=2.0)
                calls.append(time.perf_counter() - c0)
            l0 = time.perf_counter()
            for sid in ids:
                conn.link(sid)  # hello to each: the links every configuration below reuses
            links = time.perf_counter() - l0
            f = Fleet(endpoint, port, router, servers, ids, conn)
            f.discovery = {
                "spawn": spawned,
                "connected": connected,
                "first_listed": first,
                "all_listed": all_listed,
                "servers_call": statistics.median(calls),
                "links": links,
            }
            yield f
        finally:
            conn.close()


def connect_when_up(endpoint: str, procs: Sequence[Proc]) -> quadzen.Connection:
    deadline = time.monotonic() + START_TIMEOUT_S
    while True:
        try:
            return quadzen.connect(endpoint, timeout=10.0)
        except quadzen.QuadzenError:
            for p in procs:
                p.check_alive()
            if time.monotonic() > deadline:
                raise
            time.sleep(0.05)


def make_env(f: Fleet, n: int, k: int) -> tuple[TrackVectorEnv, ShardedHandle]:
    env = TrackVectorEnv(n, SCENARIO, connection=f.conn, servers=f.ids[:k], seed=0)
    sh = env._handle
    if not isinstance(sh, ShardedHandle):
        env.close()
        raise TypeError("servers= should have made a ShardedHandle")
    return env, sh


# ---- the stand-in policy ------------------------------------------------------------------


class Policy:
    """A fixed 35-H-H-4 tanh MLP over a batch of observations: client work of a known size."""

    def __init__(self, obs_len: int, hidden: int) -> None:
        rng = np.random.default_rng(0)
        self.w1 = (rng.standard_normal((obs_len, hidden)) / np.sqrt(obs_len)).astype(np.float32)
        self.w2 = (rng.standard_normal((hidden, hidden)) / np.sqrt(hidden)).astype(np.float32)
        self.w3 = (rng.standard_normal((hidden, 4)) / np.sqrt(hidden)).astype(np.float32)

    def __call__(self, obs: Float32s) -> Float32s:
        h = np.tanh(obs @ self.w1)
        h = np.tanh(h @ self.w2)
        out: Float32s = np.tanh(h @ self.w3)
        return out


# ---- 1. throughput ------------------------------------------------------------------------


@dataclass
class Rate:
    """One throughput configuration over the rounds."""

    label: str
    k: int  # servers; 0 for a measurement without them
    rates: list[float] = field(default_factory=list)
    cpu: list[CpuUse] = field(default_factory=list)  # during each round's timed loop
    envs_per_server: str = ""

    @property
    def best(self) -> float:
        return max(self.rates)


Body = Callable[[TrackVectorEnv, Float32s, Policy, list[Float32s]], object]


def body_step(env: TrackVectorEnv, a: Float32s, p: Policy, last: list[Float32s]) -> object:
    return env.step(a)


def body_async(env: TrackVectorEnv, a: Float32s, p: Policy, last: list[Float32s]) -> object:
    env.step_async(a)
    return env.step_wait()


def body_step_policy(env: TrackVectorEnv, a: Float32s, p: Policy, last: list[Float32s]) -> object:
    last[0] = env.step(a)[0]
    return p(last[0])


def body_async_policy(env: TrackVectorEnv, a: Float32s, p: Policy, last: list[Float32s]) -> object:
    env.step_async(a)
    out = p(last[0])  # overlaps the servers' step: it does not use this step's result
    last[0] = env.step_wait()[0]
    return out


MODES: list[tuple[str, Body]] = [
    ("`step`", body_step),
    ("`step_async` + `step_wait`, nothing between", body_async),
    ("`step`, then the policy", body_step_policy),
    ("`step_async`, the policy, `step_wait` (overlap)", body_async_policy),
]


def measure_rate(
    f: Fleet, rate: Rate, body: Body, n: int, policy: Policy, *, seconds: float, max_calls: int
) -> None:
    env, sh = make_env(f, n, rate.k)
    try:
        rate.envs_per_server = "/".join(str(h.num_envs) for h in sh.shards)
        a = np.zeros((n, 4), dtype=np.float32)
        last = [env.reset(seed=0)[0]]
        for _ in range(WARMUP_STEPS):
            body(env, a, policy, last)
        before = f.cpu()
        calls, elapsed = bounded_loop(
            lambda: body(env, a, policy, last), max_calls=max_calls, seconds=seconds
        )
        rate.cpu.append(CpuUse.between(before, f.cpu(), rate.k))
        rate.rates.append(calls * n / elapsed)
    finally:
        env.close()


def children_cpu() -> float:
    """CPU seconds of this process's waited-for children so far."""
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def rust_in_process(n: int, seconds: float, threads: int) -> tuple[float, float]:
    """Env-steps/s of ``TrackEnvBatch`` at ``n`` envs on ``threads`` rayon threads, and the
    cores the rest of the machine kept busy meanwhile."""
    m0, c0, w0 = machine_cpu()[0], children_cpu(), time.perf_counter()
    out = subprocess.run(
        [str(EXAMPLE), str(SCENARIO_FILE), str(n), str(seconds), "200000"],
        check=True,
        capture_output=True,
        text=True,
        timeout=60 + 3 * seconds,
        env={**os.environ, "RAYON_NUM_THREADS": str(threads)},
    )
    others = max(0.0, machine_cpu()[0] - m0 - (children_cpu() - c0)) / (time.perf_counter() - w0)
    for line in out.stdout.splitlines():
        if line.startswith("{"):
            return float(json.loads(line)["steps_per_s"]), others
    raise RuntimeError(f"batch_throughput printed no result: {out.stdout!r} {out.stderr!r}")


def policy_ms(policy: Policy, n: int, obs_len: int, seconds: float) -> float:
    obs = np.zeros((n, obs_len), dtype=np.float32)
    for _ in range(5):
        policy(obs)
    calls, elapsed = bounded_loop(lambda: policy(obs), max_calls=10_000, seconds=seconds)
    return elapsed / calls * 1e3


# ---- 2. bytes on the wire -----------------------------------------------------------------


@dataclass
class Wire:
    n: int
    k: int
    request: int  # payload bytes of one step request, over all shards
    reply: int
    steps: int = 0
    client_sent: int = -1  # TCP payload bytes per batch step, client -> router
    client_recv: int = -1
    router_total: int = -1  # sent + received over all the router's sockets, per batch step


def raw_step(sh: ShardedHandle, a: Float32s) -> tuple[list[bytes], list[bytes]]:
    """One step of every shard sent through its link as the handle sends it: the requests and
    the raw replies (the server steps; the handle does not see it)."""
    reqs = [
        _wire.encode_step(h.spec.handle, a[lo:hi]) for h, (lo, hi) in zip(sh.shards, sh._bounds, strict=True)
    ]
    pending = [h.link.send("step", r) for h, r in zip(sh.shards, reqs, strict=True)]
    return reqs, [p.wait() for p in pending]


def measure_wire(f: Fleet, n: int, k: int, *, seconds: float, max_steps: int) -> Wire:
    env, sh = make_env(f, n, k)
    try:
        env.reset(seed=0)
        a = np.zeros((n, 4), dtype=np.float32)
        for _ in range(WARMUP_STEPS):
            env.step(a)
        reqs, replies = raw_step(sh, a)
        w = Wire(n, k, sum(map(len, reqs)), sum(map(len, replies)))
        before = tcp_counters(f.port)
        steps, _ = bounded_loop(lambda: env.step(a), max_calls=max_steps, seconds=seconds)
        after = tcp_counters(f.port)
        if before is not None and after is not None:
            w.steps = steps
            sent, recv = tcp_delta(before, after, os.getpid())
            w.client_sent, w.client_recv = sent // steps, recv // steps
            rs, rr = tcp_delta(before, after, f.router.pid)
            w.router_total = (rs + rr) // steps
        return w
    finally:
        env.close()


def background_bytes(f: Fleet, seconds: float) -> float:
    """TCP bytes per second through the router with nothing stepping (keep-alives); NaN
    without ``ss``."""
    before = tcp_counters(f.port)
    time.sleep(seconds)
    after = tcp_counters(f.port)
    if before is None or after is None:
        return float("nan")
    return sum(tcp_delta(before, after, f.router.pid)) / seconds


# ---- 3. the K curve -----------------------------------------------------------------------


@dataclass
class Curve:
    """One (N, K) configuration of the latency curve over the rounds (times in s)."""

    n: int
    k: int
    medians: list[float] = field(default_factory=list)
    p90s: list[float] = field(default_factory=list)
    send: list[float] = field(default_factory=list)  # median of send_step per round
    gather: list[float] = field(default_factory=list)  # median of _gather per round
    decode: list[float] = field(default_factory=list)  # offline: decoding the K replies
    concat: list[float] = field(default_factory=list)  # offline: the rest of _gather
    cpu: list[CpuUse] = field(default_factory=list)  # during each round's timed steps
    steps: list[int] = field(default_factory=list)
    make: list[float] = field(default_factory=list)
    first_step: list[float] = field(default_factory=list)
    rss_kib: list[int] = field(default_factory=list)  # the K servers' mean, envs made

    def best(self) -> int:
        return self.medians.index(min(self.medians))


@contextmanager
def instrumented(sh: ShardedHandle, timings: dict[str, list[float]]) -> Iterator[None]:
    """Times every call of ``sh.send_step`` and ``sh._gather`` (instance attributes that
    shadow the methods, removed on exit); nothing in the library is changed."""
    names = ("send_step", "_gather")
    for name in names:
        original: Callable[..., Any] = getattr(sh, name)
        bucket = timings.setdefault(name, [])

        def timed(*args: Any, _f: Callable[..., Any] = original, _b: list[float] = bucket) -> Any:
            t0 = time.perf_counter()
            try:
                return _f(*args)
            finally:
                _b.append(time.perf_counter() - t0)

        setattr(sh, name, timed)
    try:
        yield
    finally:
        for name in names:
            delattr(sh, name)


def offline_gather(sh: ShardedHandle, replies: list[bytes], reps: int) -> tuple[float, float]:
    """The client's own cost of a gather, replies already in hand: (decoding the K replies,
    the rest of ``_gather``: concatenating the columns), s, medians over ``reps``."""
    decode, total = [], []
    for _ in range(reps):
        t0 = time.perf_counter()
        for h, raw in zip(sh.shards, replies, strict=True):
            h.decoder.decode(raw)
        t1 = time.perf_counter()
        sh._gather(
            [
                PendingBatch(h, "step", PendingReply.done(raw))
                for h, raw in zip(sh.shards, replies, strict=True)
            ]
        )
        t2 = time.perf_counter()
        decode.append(t1 - t0)
        total.append(t2 - t1)
    d = statistics.median(decode)
    return d, max(0.0, statistics.median(total) - d)


def measure_curve(f: Fleet, c: Curve, *, seconds: float, max_calls: int) -> None:
    t0 = time.perf_counter()
    env, sh = make_env(f, c.n, c.k)
    try:
        c.make.append(time.perf_counter() - t0)
        a = np.zeros((c.n, 4), dtype=np.float32)
        env.reset(seed=0)
        t0 = time.perf_counter()
        env.step(a)
        c.first_step.append(time.perf_counter() - t0)
        timings: dict[str, list[float]] = {}
        with instrumented(sh, timings):
            for _ in range(WARMUP_STEPS):
                env.step(a)
            for bucket in timings.values():
                bucket.clear()
            samples: list[float] = []
            clock = time.perf_counter
            before = f.cpu()
            end = clock() + seconds
            for _ in range(max_calls):
                t0 = clock()
                env.step(a)
                t1 = clock()
                samples.append(t1 - t0)
                if t1 > end:
                    break
            c.cpu.append(CpuUse.between(before, f.cpu(), c.k))
        c.steps.append(len(samples))
        c.medians.append(statistics.median(samples))
        c.p90s.append(float(np.percentile(samples, 90)))
        c.send.append(statistics.median(timings["send_step"]))
        c.gather.append(statistics.median(timings["_gather"]))
        _, replies = raw_step(sh, a)
        d, cat = offline_gather(sh, replies, reps=20)
        c.decode.append(d)
        c.concat.append(cat)
        c.rss_kib.append(round(statistics.fmean(status_field(pid, "VmRSS") for pid in f.server_pids(c.k))))
    finally:
        env.close()


# ---- report -------------------------------------------------------------------------------


def span(xs: Sequence[float], fmt: str = "{:,.0f}") -> str:
    return ", ".join(fmt.format(x) for x in xs)


def report_throughput(
    n: int,
    rates: list[Rate],
    rust: dict[int, list[tuple[float, float]]],
    policy_times: list[float],
    loads: list[float],
    rounds: int,
) -> None:
    by = {(r.label, r.k): r for r in rates}
    print(f"### 1. Throughput at N = {n}, env-steps/s (best of {rounds} rounds; every round)")
    print()
    print(
        f"Policy stand-in alone (35-256-256-4 tanh MLP on {n} observations, one BLAS thread): "
        f"{min(policy_times):.2f} ms a call (rounds: {span(policy_times, '{:.2f}')})."
    )
    print()
    print(
        "| configuration | K | envs per server | best | all rounds | vs in-process "
        "| cores busy in the best round: client / router / servers / others |"
    )
    print("|---|---:|---|---:|---:|---:|---|")
    r1, r2 = max(x for x, _ in rust[1]), max(x for x, _ in rust[2])
    for label, _ in MODES:
        for k in (1, 2):
            r = by[(label, k)]
            base = r1 if k == 1 else r2
            cores = r.cpu[r.rates.index(r.best)].cores()
            print(
                f"| {label} | {k} | {r.envs_per_server} | {r.best:,.0f} | {span(r.rates)} | "
                f"{r.best / base:.2f} of {k}-thread | {cores} |"
            )
    for t in (1, 2):
        xs = [x for x, _ in rust[t]]
        others = rust[t][xs.index(max(xs))][1]
        print(
            f"| in-process Rust `batch_throughput`, RAYON_NUM_THREADS={t} | | {n} | {max(xs):,.0f} | "
            f"{span(xs)} | 1 | others {others:.2f} |"
        )
    print()
    print("K = 2 / K = 1 (issue 13 item 8, target ≥ 1.6): best over best; each round's own ratio")
    print()
    print("| configuration | K=2 / K=1, best | per round | median of per-round |")
    print("|---|---:|---:|---:|")
    for label, _ in MODES:
        one, two = by[(label, 1)], by[(label, 2)]
        per = [b / a for a, b in zip(one.rates, two.rates, strict=True)]
        print(
            f"| {label} | **{two.best / one.best:.2f}** | {span(per, '{:.2f}')} | "
            f"{statistics.median(per):.2f} |"
        )
    per_rust = [b / a for (a, _), (b, _) in zip(rust[1], rust[2], strict=True)]
    print(
        f"| in-process Rust, 2 threads / 1 thread (the machine's own ceiling) | {r2 / r1:.2f} | "
        f"{span(per_rust, '{:.2f}')} | {statistics.median(per_rust):.2f} |"
    )
    print()
    print("Overlap: what `step_async` saves over `step` + the policy, same K, best rounds")
    print()
    print("| K | `step` then policy, ms/batch | overlapped, ms/batch | saved | policy alone |")
    print("|---:|---:|---:|---:|---:|")
    for k in (1, 2):
        serial, over = by[(MODES[2][0], k)].best, by[(MODES[3][0], k)].best
        s_ms, o_ms = n / serial * 1e3, n / over * 1e3
        print(f"| {k} | {s_ms:.2f} | {o_ms:.2f} | {s_ms - o_ms:.2f} ms | {min(policy_times):.2f} ms |")
    print()
    print(
        "Each round, plain `step`. others: cores the rest of the machine (other tenants) kept busy during "
        "the K = 1 and the K = 2 loop; steal: cores the hypervisor reported taking (it may not report "
        "all contention on the host)"
    )
    print()
    print(
        "| round | load avg (1 min) | K = 1 | K = 2 | K=2 / K=1 | Rust 1 thread | Rust 2 threads "
        "| K=1 / Rust 1 | K=2 / Rust 2 | others, K = 1 / K = 2 | steal |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    one, two = by[(MODES[0][0], 1)], by[(MODES[0][0], 2)]
    quiet: list[int] = []
    for i in range(rounds):
        u1, u2 = one.cpu[i], two.cpu[i]
        o1, o2 = u1.others / u1.wall, u2.others / u2.wall
        if max(o1, o2) < QUIET_OTHERS:
            quiet.append(i)
        print(
            f"| {i + 1} | {loads[i]:.2f} | {one.rates[i]:,.0f} | {two.rates[i]:,.0f} | "
            f"{two.rates[i] / one.rates[i]:.2f} | {rust[1][i][0]:,.0f} | {rust[2][i][0]:,.0f} | "
            f"{one.rates[i] / rust[1][i][0]:.2f} | {two.rates[i] / rust[2][i][0]:.2f} | "
            f"{o1:.2f} / {o2:.2f} | {(u1.steal + u2.steal) / (u1.wall + u2.wall):.2f} |"
        )
    print()
    per = [two.rates[i] / one.rates[i] for i in range(rounds)]
    q = [per[i] for i in quiet]
    print(
        f"K=2 / K=1 with plain `step`: best over best **{two.best / one.best:.2f}**, median of the per-round "
        f"ratios {statistics.median(per):.2f}; over the {len(q)} round(s) where other tenants kept under "
        f"{QUIET_OTHERS:g} cores busy during both loops: "
        + (f"{span(q, '{:.2f}')} (median {statistics.median(q):.2f})." if q else "none.")
    )
    print()


def report_wire(wires: list[Wire], background: float) -> None:
    print("### 2. Bytes per env-step (step request + reply)")
    print()
    print(
        "Payload: `len(_wire.encode_step(handle, actions))` and the reply bytes of each shard, summed. "
        "TCP: payload bytes of the TCP sockets (`ss -tin` bytes_sent / bytes_received deltas over the "
        "counted steps; no IP/TCP headers), of the client's one socket to the router and of all the "
        "router's sockets (client and servers). Per env-step = per batch step / N."
    )
    print()
    print(
        "| N | K | request B/env | reply B/env | TCP client→router B/env | TCP router→client B/env "
        "| TCP / payload, client link | router, all sockets, B/env | steps counted |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for w in wires:
        if w.client_sent < 0:
            tcp = "n/a | n/a | n/a | n/a | 0"
        else:
            ratio = (w.client_sent + w.client_recv) / (w.request + w.reply)
            tcp = (
                f"{w.client_sent / w.n:.1f} | {w.client_recv / w.n:.1f} | {ratio:.3f} | "
                f"{w.router_total / w.n:.1f} | {w.steps}"
            )
        print(f"| {w.n} | {w.k} | {w.request / w.n:.1f} | {w.reply / w.n:.1f} | {tcp} |")
    if wires:
        w = wires[0]
        print()
        print(
            f"Per batch step at N = {w.n}, K = {w.k}: request {w.request:,} B, reply {w.reply:,} B. "
            f"Background through the router with nothing stepping: {background:,.0f} B/s (not subtracted)."
        )
    print()


def report_curve(curves: list[Curve], rounds: int) -> None:
    print(f"### 3. The K curve: one synchronous `step`, ms (best round of {rounds} by median)")
    print()
    print(
        "send = `send_step` (check, encode, K queries issued); gather = `_gather` (wait for, decode and "
        "concatenate K replies), medians over the round's steps. decode / concat: the client's own "
        "cost of a gather with the K replies in hand (µs, median over rounds). CPU: ms per step of the "
        "client process (all threads), the router, the K servers together; others: cores the rest of "
        "the machine kept busy meanwhile (other tenants). make env and first step: medians over rounds."
    )
    print()
    print(
        "| N | K | envs/server | median | all rounds | p90 | send | gather | decode µs | concat µs "
        "| client CPU | router CPU | servers CPU | others, cores | make env | first step |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for c in curves:
        b = c.best()
        ms = 1e3
        u, steps = c.cpu[b], c.steps[b]
        print(
            f"| {c.n} | {c.k} | {c.n // c.k} | **{c.medians[b] * ms:.2f}** | "
            f"{span([x * ms for x in c.medians], '{:.2f}')} | {c.p90s[b] * ms:.2f} | {c.send[b] * ms:.2f} | "
            f"{c.gather[b] * ms:.2f} | {statistics.median(c.decode) * 1e6:.0f} | "
            f"{statistics.median(c.concat) * 1e6:.0f} | {u.client / steps * ms:.2f} | "
            f"{u.router / steps * ms:.2f} | {u.servers / steps * ms:.2f} | {u.others / u.wall:.2f} | "
            f"{statistics.median(c.make) * ms:.0f} | {statistics.median(c.first_step) * ms:.2f} |"
        )
    print()


def report_fleet(f: Fleet, res: dict[str, Any], curves: list[Curve]) -> None:
    d = f.discovery
    k_max = max(c.k for c in curves) if curves else 0
    rss_envs = [c.rss_kib for c in curves if c.k == k_max]
    print(f"### 4. The fleet: {len(f.servers)} servers (`--threads 1`) behind one router, one client")
    print()
    print("| measure | value |")
    print("|---|---:|")
    rows = [
        (f"spawning the servers ({len(f.servers)} `Popen` calls)", f"{d['spawn'] * 1e3:.0f} ms"),
        ("spawn → `quadzen.connect(router)` returns (a first server seen)", f"{d['connected']:.2f} s"),
        ("spawn → `quadzen.servers` lists a first server", f"{d['first_listed']:.2f} s"),
        (
            f"spawn → `quadzen.servers` lists all {len(f.servers)} (discovery time)",
            f"{d['all_listed']:.2f} s",
        ),
        (
            f"one `quadzen.servers(conn)` call, all {len(f.servers)} up (median of 7)",
            f"{d['servers_call'] * 1e3:.1f} ms",
        ),
        (f"`conn.link(id)` (hello) to all {len(f.servers)}, in turn", f"{d['links'] * 1e3:.0f} ms"),
        ("router open fds: servers up, client linked to all", str(res["router_fds_idle"])),
        (f"router open fds: during a K = {k_max} env", str(res["router_fds_busy"])),
        (f"client open fds (this process), during a K = {k_max} env", str(res["client_fds"])),
        ("server open fds (one, idle)", str(res["server_fds"])),
        ("fd limit (`ulimit -n`) here", str(res["fd_limit"])),
        ("threads per server process (idle)", str(res["server_threads"])),
        ("router threads", str(res["router_threads"])),
        ("server RSS, idle, min / median / max", res["rss_idle"]),
        (
            f"server RSS with its envs of a K = {k_max} env, mean over rounds",
            "n/a" if not rss_envs else f"{statistics.fmean(x for r in rss_envs for x in r) / 1024:.1f} MiB",
        ),
        ("router RSS at the end", f"{res['router_rss'] / 1024:.1f} MiB"),
        ("client RSS at the end", f"{res['client_rss'] / 1024:.1f} MiB"),
        (
            f"idle fleet CPU ({len(f.servers)} servers + router, nothing stepping); other tenants meanwhile",
            f"{res['idle_cpu'] * 100:.1f} % of a core; {res['idle_others']:.2f} cores",
        ),
    ]
    for k, v in rows:
        print(f"| {k} | {v} |")
    print()


def nproc() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 0


def loadavg() -> str:
    return ", ".join(f"{x:.2f}" for x in os.getloadavg())


# ---- main ---------------------------------------------------------------------------------


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--rounds", type=int, default=5, help="rounds; each measures every configuration once")
    p.add_argument("--seconds", type=float, default=1.0, help="time budget of each measurement, s")
    p.add_argument("--max-calls", type=int, default=5000, help="most timed steps of each measurement")
    p.add_argument("--n", type=int, default=1024, help="envs of the throughput measurements")
    p.add_argument("--curve-ns", default="512,64", help="comma-separated total N of the K curve")
    p.add_argument("--servers", type=int, default=16, help="servers started (the K curve's largest K)")
    p.add_argument("--hidden", type=int, default=256, help="hidden width of the stand-in policy")
    p.add_argument("--quick", action="store_true", help="one round of 0.4 s, K curve at N = 512 only")
    p.add_argument("--build", action="store_true", help="build the example batch_throughput if missing")
    args = p.parse_args()
    rounds = max(1, min(args.rounds, 20))
    seconds = max(0.1, min(args.seconds, 30.0))
    curve_ns = [int(x) for x in args.curve_ns.split(",") if x]
    if args.quick:
        rounds, seconds, curve_ns = 1, 0.4, curve_ns[:1]
    count = max(2, min(args.servers, 64))
    ks = [k for k in KS if k <= count]
    if not Path(SERVER).is_file():
        print(f"no server binary at {SERVER}: set $QUADZEN_SERVER or build it", file=sys.stderr)
        return 2
    if not EXAMPLE.is_file():
        command = f"CARGO_TARGET_DIR={TARGET_DIR} {shlex.join(BUILD_EXAMPLE)}"
        if not args.build:
            print(f"no example at {EXAMPLE}: build it with `{command}` (or pass --build)", file=sys.stderr)
            return 2
        subprocess.run(
            BUILD_EXAMPLE,
            cwd=REPO,
            env={**os.environ, "CARGO_TARGET_DIR": str(TARGET_DIR)},
            check=True,
            timeout=1800,
        )
    # SIGTERM unwinds like Ctrl-C, so that the router and the servers are stopped.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))

    started = datetime.datetime.now().astimezone()
    load_before = loadavg()
    command = shlex.join([sys.executable, *sys.argv])
    n = args.n
    rates = [Rate(label, k) for label, _ in MODES for k in (1, 2)]
    bodies = {label: body for label, body in MODES}
    rust: dict[int, list[tuple[float, float]]] = {1: [], 2: []}
    policy_times: list[float] = []
    loads: list[float] = []
    curves = [Curve(cn, k) for cn in curve_ns for k in ks]
    wires: list[Wire] = []
    res: dict[str, Any] = {}

    with ExitStack() as stack:
        f = stack.enter_context(fleet(count))
        print(
            f"# fleet up: all {count} servers listed {f.discovery['all_listed']:.2f} s after spawn",
            file=sys.stderr,
        )
        res["router_fds_idle"] = fd_count(f.router.pid)
        res["server_fds"] = fd_count(f.servers[0].pid)
        res["server_threads"] = status_field(f.servers[0].pid, "Threads")
        res["router_threads"] = status_field(f.router.pid, "Threads")
        idle = [status_field(pid, "VmRSS") / 1024 for pid in f.server_pids(count)]
        res["rss_idle"] = f"{min(idle):.1f} / {statistics.median(idle):.1f} / {max(idle):.1f} MiB"
        before = f.cpu()
        background = background_bytes(f, 1.0 if args.quick else 2.5)
        quiet = CpuUse.between(before, f.cpu(), count)
        res["idle_cpu"] = (quiet.router + quiet.servers) / quiet.wall
        res["idle_others"] = quiet.others / quiet.wall

        probe = TrackVectorEnv(1, SCENARIO, connection=f.conn, server_id=f.ids[0])
        shape = probe.single_observation_space.shape
        assert shape is not None
        obs_len = int(shape[0])
        probe.close()
        policy = Policy(obs_len, args.hidden)

        # 2. bytes: deterministic sizes, measured once (also the first warm-up of every link).
        wire_cases = [(n, 1), (n, 2), *((cn, k) for cn in curve_ns for k in (1, ks[-1]))]
        for wn, wk in dict.fromkeys(wire_cases):
            wires.append(measure_wire(f, wn, wk, seconds=min(seconds, 1.0), max_steps=200))
        f.check_alive()

        for r in range(rounds):
            print(f"# round {r + 1}/{rounds}, load average {loadavg()}", file=sys.stderr)
            loads.append(os.getloadavg()[0])
            forward = r % 2 == 0
            # 1. throughput, the K = 1 and K = 2 of each mode back to back; the Rust baselines.
            order = rates if forward else rates[::-1]
            for rate in order:
                measure_rate(
                    f, rate, bodies[rate.label], n, policy, seconds=seconds, max_calls=args.max_calls
                )
            for t in (1, 2) if forward else (2, 1):
                rust[t].append(rust_in_process(n, seconds, t))
            policy_times.append(policy_ms(policy, n, obs_len, min(seconds, 0.5)))
            # 3. the K curve.
            for c in curves if forward else curves[::-1]:
                measure_curve(f, c, seconds=seconds, max_calls=args.max_calls)
                if c.k == ks[-1]:
                    res["router_fds_busy"] = fd_count(f.router.pid)
                    res["client_fds"] = fd_count(os.getpid())
            f.check_alive()
        res["router_rss"] = status_field(f.router.pid, "VmRSS")
        res["client_rss"] = status_field(os.getpid(), "VmRSS")
        res["fd_limit"] = resource.getrlimit(resource.RLIMIT_NOFILE)[0]
        res.setdefault("router_fds_busy", "n/a")
        res.setdefault("client_fds", "n/a")

        finished = datetime.datetime.now().astimezone()
        print()
        print(
            f"## Fleet benchmark ({started:%Y-%m-%d %H:%M %Z}, {(finished - started).total_seconds():.0f} s)"
        )
        print()
        print("```sh")
        print(command)
        print("```")
        print()
        print(
            f"Machine: {machine()}; `nproc` {nproc()}. Load average (1, 5, 15 min) before the run "
            f"{load_before}, after {loadavg()}. Scenario `{SCENARIO}`, zero actions, autoreset next-step; "
            f"{rounds} rounds of {seconds:g} s per measurement, configurations interleaved "
            f"(order reversed every other round); servers `--threads 1`, all traffic through the router."
        )
        print()
        report_throughput(n, rates, rust, policy_times, loads, rounds)
        report_wire(wires, background)
        report_curve(curves, rounds)
        report_fleet(f, res, curves)
    return 0


if __name__ == "__main__":
    sys.exit(main())
