"""Throughput benchmark of quadzen (issue 3, section 7 "Speed").

Measures, in one run, on 127.0.0.1 only:

- (a) the floor: a raw Zenoh query round trip from Python to the Rust echo queryable
  (``quadzen echo``), with a payload the size of one env step request (and of its reply), through
  a declared querier configured as the real client's (client mode, one connect endpoint,
  multicast scouting off, express, no consolidation);
- (b) one env step over Zenoh (N = 1) through ``quadzen.vector.TrackVectorEnv`` against
  ``quadzen serve``;
- (c) vector-env throughput, env-steps per second, for N = 1, 16, 256, 1024;
- (d) in-process Rust throughput of ``TrackEnvBatch`` for the same N (example
  ``batch_throughput`` of quadzen-sim, no network).

(b)-(d) use the scenario ``train_random``. Every loop is bounded in count and in time; the
servers are started here and always stopped at the end. A shared machine is noisy, so
everything is measured in several rounds (each (c) right before its (d)); the tables give the
best round (lowest median round trip, highest throughput) and every round. Besides (a) and (b),
the round-trip table splits the time: a ``hello`` query (server dispatch, no env), a step
query whose reply is not decoded, ``EnvHandle.step`` (adds the client's decode), and the
client's decode alone; with the client's and the server's CPU time per call.

    /root/.cache/quadzen/venv/bin/python client_py/benchmarks/throughput.py

The server binary is ``$QUADZEN_SERVER`` or ``/root/.cache/quadzen/target/release/quadzen``; the
example binary is built with
``cargo build --release -p quadzen -p quadzen-sim --examples`` (``--build`` does it).
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import os
import platform
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

import quadzen
from quadzen import _wire
from quadzen._transport import _client_config
from quadzen.vector import TrackVectorEnv

REPO = Path(__file__).resolve().parents[2]
TARGET_DIR = Path(os.environ.get("CARGO_TARGET_DIR", "/root/.cache/quadzen/target"))
SERVER = os.environ.get("QUADZEN_SERVER", "/root/.cache/quadzen/target/release/quadzen")
EXAMPLE = TARGET_DIR / "release" / "examples" / "batch_throughput"
SCENARIO = "train_random"
SCENARIO_FILE = REPO / "scenarios" / f"{SCENARIO}.toml"
ECHO_KEY = "quadzen/bench/echo"
SERVER_ID = "bench"
TIMEOUT_S = 10.0
START_TIMEOUT_S = 15.0


# ---- helpers ------------------------------------------------------------------------------


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextmanager
def process(args: Sequence[str], name: str) -> Iterator[subprocess.Popen[bytes]]:
    """Runs ``args`` for the duration of the block; always stops it (SIGTERM, then SIGKILL)."""
    with tempfile.TemporaryFile(prefix=f"quadzen-bench-{name}-") as log:
        proc = subprocess.Popen(list(args), stdin=subprocess.DEVNULL, stdout=log, stderr=log)
        try:
            yield proc
        finally:
            if proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait(timeout=5)
            if proc.returncode not in (0, -15, None):
                log.seek(0)
                tail = log.read()[-2000:].decode(errors="replace")
                print(f"# {name} exited with {proc.returncode}: {tail}", file=sys.stderr)


def check_alive(proc: subprocess.Popen[bytes], name: str) -> None:
    if proc.poll() is not None:
        raise RuntimeError(f"{name} exited with {proc.returncode} before it answered")


@dataclass(frozen=True)
class Latency:
    """Round-trip times of one measurement, in microseconds."""

    samples_us: list[float]

    @property
    def median(self) -> float:
        return statistics.median(self.samples_us)

    @property
    def mean(self) -> float:
        return statistics.fmean(self.samples_us)

    def pct(self, q: float) -> float:
        return float(np.percentile(np.asarray(self.samples_us), q))

    @property
    def count(self) -> int:
        return len(self.samples_us)


def time_calls(fn: Callable[[], object], *, warmup: int, max_calls: int, seconds: float) -> Latency:
    """Times ``fn`` one call at a time: ``warmup`` untimed calls, then at most ``max_calls``
    calls or ``seconds``, whichever ends first."""
    for _ in range(warmup):
        fn()
    samples: list[float] = []
    clock = time.perf_counter
    end = clock() + seconds
    for _ in range(max_calls):
        t0 = clock()
        fn()
        t1 = clock()
        samples.append((t1 - t0) * 1e6)
        if t1 > end:
            break
    return Latency(samples)


def bounded_loop(fn: Callable[[], object], *, max_calls: int, seconds: float) -> tuple[int, float]:
    """Calls ``fn`` until ``max_calls`` or ``seconds`` have passed: (calls, elapsed s)."""
    clock = time.perf_counter
    t0 = clock()
    end = t0 + seconds
    calls = 0
    while calls < max_calls:
        fn()
        calls += 1
        if clock() > end:
            break
    return calls, clock() - t0


def throughput(fn: Callable[[], object], n: int, *, warmup: int, max_calls: int, seconds: float) -> float:
    """Env-steps per second of ``fn`` stepping ``n`` envs, over a bounded loop."""
    for _ in range(warmup):
        fn()
    calls, elapsed = bounded_loop(fn, max_calls=max_calls, seconds=seconds)
    return calls * n / elapsed


# ---- (a) the floor: raw Zenoh to the Rust echo --------------------------------------------


def echo_session(endpoint: str, proc: subprocess.Popen[bytes]) -> tuple[Any, Any]:
    """A client session and a querier on the echo key, once the echo answers."""
    deadline = time.monotonic() + START_TIMEOUT_S
    session: Any = None
    while session is None:
        try:
            session = zenoh.open(_client_config(endpoint))
        except Exception:
            check_alive(proc, "quadzen echo")
            if time.monotonic() > deadline:
                raise
            time.sleep(0.05)
    querier = session.declare_querier(
        ECHO_KEY, timeout=TIMEOUT_S, consolidation=zenoh.ConsolidationMode.NONE, express=True
    )
    while True:
        if any(r.ok is not None for r in session.get(ECHO_KEY, payload=b"ping", timeout=1.0)):
            return session, querier
        check_alive(proc, "quadzen echo")
        if time.monotonic() > deadline:
            raise RuntimeError("quadzen echo did not answer")
        time.sleep(0.05)


def echo_round_trip(querier: Any, payload: bytes) -> Callable[[], bytes]:
    """One query as ``Connection.request`` makes it: get, first ok reply, its bytes."""

    def call() -> bytes:
        for reply in querier.get(payload=payload):
            ok = reply.ok
            if ok is not None:
                return bytes(ok.payload.to_bytes())
        raise RuntimeError("echo: no reply")

    return call


# ---- (d) in-process Rust -------------------------------------------------------------------


def rust_in_process(ns: Sequence[int], seconds: float) -> dict[int, float]:
    """Env-steps/s of ``TrackEnvBatch`` for each N, from the ``batch_throughput`` example."""
    out = subprocess.run(
        [str(EXAMPLE), str(SCENARIO_FILE), ",".join(map(str, ns)), str(seconds), "200000"],
        check=True,
        capture_output=True,
        text=True,
        timeout=60 + 3 * seconds * len(ns),
    )
    rates: dict[int, float] = {}
    for line in out.stdout.splitlines():
        if line.startswith("{"):
            row = json.loads(line)
            rates[int(row["n"])] = float(row["steps_per_s"])
    return rates


# ---- main ----------------------------------------------------------------------------------


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        zenoh_version = importlib.metadata.version("eclipse-zenoh")
    except importlib.metadata.PackageNotFoundError:
        zenoh_version = "?"
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    return (
        f"{cpu}, {os.cpu_count()} logical cores, {platform.system()} {platform.release()}, "
        f"Python {platform.python_version()}, eclipse-zenoh {zenoh_version}, "
        f"numpy {np.__version__}; load average before the run {load}"
    )


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of process ``pid`` so far (Linux ``/proc``), s; NaN elsewhere."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return float("nan")
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@dataclass
class Series:
    """One latency measurement over the rounds: medians (µs) and CPU per call (µs)."""

    label: str
    medians: list[float]
    p90s: list[float]
    client_cpu: list[float]
    server_cpu: list[float]

    @property
    def best(self) -> float:
        return min(self.medians)


def measure_latency(
    series: Series, fn: Callable[[], object], server_pid: int, *, max_calls: int, seconds: float
) -> None:
    c0, s0 = time.process_time(), cpu_seconds(server_pid)
    lat = time_calls(fn, warmup=100, max_calls=max_calls, seconds=seconds)
    c1, s1 = time.process_time(), cpu_seconds(server_pid)
    calls = lat.count + 100
    series.medians.append(lat.median)
    series.p90s.append(lat.pct(90))
    series.client_cpu.append((c1 - c0) / calls * 1e6)
    series.server_cpu.append((s1 - s0) / calls * 1e6)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ns", default="1,16,256,1024", help="comma-separated N list for (c) and (d)")
    p.add_argument("--rounds", type=int, default=3, help="rounds; each measures everything once")
    p.add_argument("--seconds", type=float, default=1.5, help="time budget of each measurement, s")
    p.add_argument("--max-calls", type=int, default=20000, help="most timed calls of each measurement")
    p.add_argument("--build", action="store_true", help="build the Rust binaries first")
    args = p.parse_args()
    ns = [int(x) for x in args.ns.split(",")]
    rounds: int = max(1, min(args.rounds, 20))
    seconds: float = max(0.1, min(args.seconds, 30.0))
    max_calls: int = args.max_calls
    if not Path(SERVER).is_file():
        print(f"no server binary at {SERVER}: set $QUADZEN_SERVER or build it", file=sys.stderr)
        return 2
    build_example(args.build)

    print(f"# machine: {machine()}")
    print(f"# server: {SERVER}; scenario {SCENARIO}; {rounds} rounds of {seconds:g} s per measurement")

    echo_ep, serve_ep = f"tcp/127.0.0.1:{free_port()}", f"tcp/127.0.0.1:{free_port()}"
    a1 = np.zeros((1, 4), dtype=np.float32)
    req_len = len(_wire.encode_step(0, a1))
    c: dict[int, list[float]] = {n: [] for n in ns}
    d: dict[int, list[float]] = {n: [] for n in ns}
    with (
        process([SERVER, "serve", "--listen", serve_ep, "--id", SERVER_ID], "quadzen serve") as serve,
        process([SERVER, "echo", "--listen", echo_ep, "--key", ECHO_KEY], "quadzen echo") as echo,
    ):
        conn = connect_when_up(serve_ep, serve)
        session, querier = echo_session(echo_ep, echo)
        envs: dict[int, TrackVectorEnv] = {}
        try:
            env1 = TrackVectorEnv(1, SCENARIO, connection=conn, server_id=SERVER_ID, seed=0)
            envs[0] = env1
            env1.reset(seed=0)
            handle = env1._handle
            step_req = _wire.encode_step(handle.spec.handle, a1)
            reply = conn.request("step", step_req)
            decoder = _wire.BatchDecoder()
            hello_req = _wire.encode_hello()
            for n in ns:
                envs[n] = TrackVectorEnv(n, SCENARIO, connection=conn, server_id=SERVER_ID, seed=0)
                envs[n].reset(seed=0)
            actions = {n: np.zeros((n, 4), dtype=np.float32) for n in ns}

            echo_req, echo_rep = (
                echo_round_trip(querier, bytes(req_len)),
                echo_round_trip(querier, bytes(len(reply))),
            )
            plan: list[tuple[Series, Callable[[], object], int]] = [
                (
                    Series(f"(a) raw Zenoh echo, {req_len} B (= step request)", [], [], [], []),
                    echo_req,
                    echo.pid,
                ),
                (
                    Series(f"(a') raw Zenoh echo, {len(reply)} B (= step reply)", [], [], [], []),
                    echo_rep,
                    echo.pid,
                ),
                (
                    Series("server dispatch only: `hello` query, no decode", [], [], [], []),
                    lambda: conn.request("hello", hello_req),
                    serve.pid,
                ),
                (
                    Series("step query, N = 1, reply not decoded", [], [], [], []),
                    lambda: conn.request("step", step_req),
                    serve.pid,
                ),
                (Series("step, N = 1, `EnvHandle.step`", [], [], [], []), lambda: handle.step(a1), serve.pid),
                (
                    Series("(b) step, N = 1, `TrackVectorEnv.step`", [], [], [], []),
                    lambda: env1.step(a1),
                    serve.pid,
                ),
                (
                    Series("client only: decode a step reply + encode a request", [], [], [], []),
                    lambda: (decoder.decode(reply), _wire.encode_step(1, a1)),
                    serve.pid,
                ),
            ]
            for r in range(rounds):
                print(f"# round {r + 1}/{rounds}", file=sys.stderr)
                for series, fn, pid in plan:
                    measure_latency(series, fn, pid, max_calls=max_calls, seconds=seconds)
                # (c) then (d) for each N, back to back, so that both see the same machine load.
                for n in ns:
                    env, a = envs[n], actions[n]
                    c[n].append(
                        throughput(
                            lambda env=env, a=a: env.step(a),  # type: ignore[misc]
                            n,
                            warmup=max(3, 100 // n),
                            max_calls=max_calls,
                            seconds=seconds,
                        )
                    )
                    d[n].append(rust_in_process([n], seconds)[n])
        finally:
            for env in envs.values():
                env.close()
            conn.close()
            querier.undeclare()
            session.close()

    report(ns, rounds, seconds, [s for s, _, _ in plan], c, d)
    return 0


def build_example(force: bool) -> None:
    if force or not EXAMPLE.is_file():
        subprocess.run(
            ["cargo", "build", "--release", "-p", "quadzen", "-p", "quadzen-sim", "--examples"],
            cwd=REPO,
            env={**os.environ, "CARGO_TARGET_DIR": str(TARGET_DIR)},
            check=True,
            timeout=1800,
        )


def connect_when_up(endpoint: str, proc: subprocess.Popen[bytes]) -> quadzen.Connection:
    deadline = time.monotonic() + START_TIMEOUT_S
    while True:
        try:
            return quadzen.connect(endpoint, server_id=SERVER_ID, timeout=TIMEOUT_S, spawn=False)
        except quadzen.QuadzenError:
            check_alive(proc, "quadzen serve")
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


def report(
    ns: Sequence[int],
    rounds: int,
    seconds: float,
    lat: list[Series],
    c: dict[int, list[float]],
    d: dict[int, list[float]],
) -> None:
    def span(xs: list[float]) -> str:
        return f"{min(xs):,.0f} to {max(xs):,.0f}"

    print()
    print(
        f"Round trips, µs: the best of {rounds} rounds' medians, the medians of all rounds, and CPU time "
        "per call (client process, server process; means over the rounds)"
    )
    print()
    print("| measurement | median (best) | medians, all rounds | p90 | client CPU | server CPU |")
    print("|---|---:|---:|---:|---:|---:|")
    for s in lat:
        k = s.medians.index(s.best)
        print(
            f"| {s.label} | {s.best:.0f} | {span(s.medians)} | {s.p90s[k]:.0f} | "
            f"{statistics.fmean(s.client_cpu):.0f} | {statistics.fmean(s.server_cpu):.0f} |"
        )
    print()
    print(f"Throughput, env-steps/s: the best of {rounds} rounds, and all rounds")
    print()
    print("| N | (c) vector env over Zenoh | all rounds | (d) in-process Rust | all rounds | (c)/(d) |")
    print("|---:|---:|---:|---:|---:|---:|")
    for n in ns:
        cn, dn = max(c[n]), max(d[n])
        print(f"| {n} | {cn:,.0f} | {span(c[n])} | {dn:,.0f} | {span(d[n])} | {cn / dn:.2f} |")
    print()
    a, a_reply = lat[0], lat[1]
    b = next(s for s in lat if s.label.startswith("(b)"))
    big = max(ns)
    print("Each round (the machine is shared: a disturbed round shows up here)")
    print()
    print(f"| round | (a) µs | (b) µs | (b)/(a) | (c) N = {big} | (d) N = {big} | (c)/(d) |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for r in range(rounds):
        ar, br, cr, dr = a.medians[r], b.medians[r], c[big][r], d[big][r]
        print(f"| {r + 1} | {ar:.0f} | {br:.0f} | {br / ar:.2f} | {cr:,.0f} | {dr:,.0f} | {cr / dr:.2f} |")
    print()
    rb = b.best / a.best
    per_round = statistics.median(bb / aa for aa, bb in zip(a.medians, b.medians, strict=True))
    verdict_b = "met" if rb <= 1.2 else f"MISSED: {(rb / 1.2 - 1) * 100:.0f} % over the target"
    print(f"(b)/(a) = {b.best:.0f} / {a.best:.0f} µs = {rb:.2f} (target ≤ 1.2: {verdict_b})")
    print(
        f"  median of the per-round ratios {per_round:.2f}; "
        f"against the reply-size echo {b.best / a_reply.best:.2f}"
    )
    rc = max(c[big]) / max(d[big])
    paired = statistics.median(cc / dd for cc, dd in zip(c[big], d[big], strict=True))
    verdict_c = "met" if rc >= 0.8 else f"MISSED by {(0.8 - rc) * 100:.0f} points"
    print(f"(c)/(d) at N = {big} = {rc:.2f} (target ≥ 0.8: {verdict_c})")
    print(f"  median of the per-round ratios (each (c) run right before its (d) run) {paired:.2f}")


if __name__ == "__main__":
    sys.exit(main())
