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
servers are started here and always stopped at the end.

    /root/.cache/quadzen/venv/bin/python client_py/benchmarks/throughput.py

The server binary is ``$QUADZEN_SERVER`` or ``/root/.cache/quadzen/target/release/quadzen``; the
example binary is built with
``cargo build --release -p quadzen -p quadzen-sim --examples`` (``--build`` does it).
"""

from __future__ import annotations

import argparse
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


def throughput(fn: Callable[[], object], n: int, *, warmup: int, max_calls: int, seconds: float) -> float:
    """Env-steps per second of ``fn`` stepping ``n`` envs, over a bounded loop."""
    for _ in range(warmup):
        fn()
    clock = time.perf_counter
    t0 = clock()
    end = t0 + seconds
    calls = 0
    while calls < max_calls:
        fn()
        calls += 1
        if clock() > end:
            break
    return calls * n / (clock() - t0)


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


def rust_in_process(ns: Sequence[int], seconds: float, build: bool) -> dict[int, float]:
    if build or not EXAMPLE.is_file():
        subprocess.run(
            ["cargo", "build", "--release", "-p", "quadzen", "-p", "quadzen-sim", "--examples"],
            cwd=REPO,
            env={**os.environ, "CARGO_TARGET_DIR": str(TARGET_DIR)},
            check=True,
            timeout=1800,
        )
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
    zenoh_version = getattr(zenoh, "__version__", "?")
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    return (
        f"{cpu}, {os.cpu_count()} logical cores, {platform.system()} {platform.release()}, "
        f"Python {platform.python_version()}, eclipse-zenoh {zenoh_version}, "
        f"numpy {np.__version__}; load average before the run {load}"
    )


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ns", default="1,16,256,1024", help="comma-separated N list for (c) and (d)")
    p.add_argument("--seconds", type=float, default=3.0, help="time budget of each measurement, s")
    p.add_argument("--max-calls", type=int, default=20000, help="most timed calls of each measurement")
    p.add_argument("--build", action="store_true", help="build the Rust binaries first")
    args = p.parse_args()
    ns = [int(x) for x in args.ns.split(",")]
    seconds: float = args.seconds
    max_calls: int = args.max_calls
    if not Path(SERVER).is_file():
        print(f"no server binary at {SERVER}: set $QUADZEN_SERVER or build it", file=sys.stderr)
        return 2

    print(f"# machine: {machine()}")
    print(f"# server: {SERVER}")

    # (d) first, alone on the machine (no server running).
    rust = rust_in_process(ns, seconds, args.build)

    echo_port, serve_port = free_port(), free_port()
    echo_ep, serve_ep = f"tcp/127.0.0.1:{echo_port}", f"tcp/127.0.0.1:{serve_port}"
    step_request_len = len(_wire.encode_step(0, np.zeros(4, dtype=np.float32)))
    results_c: dict[int, float] = {}
    with process([SERVER, "serve", "--listen", serve_ep, "--id", SERVER_ID], "quadzen serve") as serve:
        # (b) and (c) through the real client.
        conn = connect_when_up(serve_ep, serve)
        try:
            env1 = TrackVectorEnv(1, SCENARIO, connection=conn, server_id=SERVER_ID, seed=0)
            try:
                env1.reset(seed=0)
                a1 = np.zeros((1, 4), dtype=np.float32)
                step_reply_len = len(conn.request("step", _wire.encode_step(env1._handle.spec.handle, a1)))
                lat_b = time_calls(lambda: env1.step(a1), warmup=200, max_calls=max_calls, seconds=seconds)
                handle = env1._handle
                lat_handle = time_calls(
                    lambda: handle.step(a1), warmup=50, max_calls=max_calls, seconds=seconds
                )
                # Client-side cost alone: encode a request and decode a captured reply.
                reply = conn.request("step", _wire.encode_step(handle.spec.handle, a1))
                hid = handle.spec.handle
                lat_codec = time_calls(
                    lambda: _wire.decode_batch_reply(reply) and _wire.encode_step(hid, a1),
                    warmup=100,
                    max_calls=max_calls,
                    seconds=min(seconds, 1.0),
                )
            finally:
                env1.close()
            for n in ns:
                env = TrackVectorEnv(n, SCENARIO, connection=conn, server_id=SERVER_ID, seed=0)
                try:
                    env.reset(seed=0)
                    a = np.zeros((n, 4), dtype=np.float32)
                    results_c[n] = throughput(
                        lambda env=env, a=a: env.step(a),  # type: ignore[misc]
                        n,
                        warmup=max(3, 200 // n),
                        max_calls=max_calls,
                        seconds=seconds,
                    )
                finally:
                    env.close()
        finally:
            conn.close()

    with process([SERVER, "echo", "--listen", echo_ep, "--key", ECHO_KEY], "quadzen echo") as echo:
        session, querier = echo_session(echo_ep, echo)
        try:
            lat_a = time_calls(
                echo_round_trip(querier, bytes(step_request_len)),
                warmup=200,
                max_calls=max_calls,
                seconds=seconds,
            )
            lat_a_reply = time_calls(
                echo_round_trip(querier, bytes(step_reply_len)),
                warmup=50,
                max_calls=max_calls,
                seconds=seconds,
            )
        finally:
            querier.undeclare()
            session.close()

    report(
        ns,
        seconds,
        lat_a,
        lat_a_reply,
        lat_b,
        lat_handle,
        lat_codec,
        results_c,
        rust,
        step_request_len,
        step_reply_len,
    )
    return 0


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
    seconds: float,
    lat_a: Latency,
    lat_a_reply: Latency,
    lat_b: Latency,
    lat_handle: Latency,
    lat_codec: Latency,
    c: dict[int, float],
    d: dict[int, float],
    req_len: int,
    reply_len: int,
) -> None:
    def lat_row(name: str, lat: Latency) -> str:
        return (
            f"| {name} | {lat.median:.0f} | {lat.mean:.0f} | {lat.pct(10):.0f} | {lat.pct(90):.0f} | "
            f"{lat.count} | {1e6 / lat.median:,.0f} |"
        )

    print()
    print(f"Round trips (µs; each measurement ≤ {seconds:g} s):")
    print()
    print("| measurement | median | mean | p10 | p90 | calls | env-steps/s at median |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    print(lat_row(f"(a) raw Zenoh echo, {req_len} B payload (= step request)", lat_a))
    print(lat_row(f"(a') raw Zenoh echo, {reply_len} B payload (= step reply)", lat_a_reply))
    print(lat_row("(b) env step, N = 1, `TrackVectorEnv.step`", lat_b))
    print(lat_row("(b') env step, N = 1, `EnvHandle.step`", lat_handle))
    print(lat_row("client codec only (encode request + decode reply)", lat_codec))
    print()
    print("Throughput (env-steps/s):")
    print()
    print("| N | (c) vector env over Zenoh | (d) in-process Rust | (c)/(d) | µs per batch step (c) | (d) |")
    print("|---:|---:|---:|---:|---:|---:|")
    for n in ns:
        cn, dn = c.get(n, float("nan")), d.get(n, float("nan"))
        print(f"| {n} | {cn:,.0f} | {dn:,.0f} | {cn / dn:.2f} | {n / cn * 1e6:,.0f} | {n / dn * 1e6:,.0f} |")
    print()
    rb = lat_b.median / lat_a.median
    rb_reply = lat_b.median / lat_a_reply.median
    verdict_b = "met" if rb <= 1.2 else f"MISSED by {(rb / 1.2 - 1) * 100:.0f} %"
    print(f"(b)/(a) = {rb:.2f} (target ≤ 1.2: {verdict_b}); against the reply-size echo (a'): {rb_reply:.2f}")
    big = max(ns)
    if big in c and big in d:
        rc = c[big] / d[big]
        verdict_c = "met" if rc >= 0.8 else f"MISSED by {(0.8 - rc) * 100:.0f} points"
        print(f"(c)/(d) at N = {big} = {rc:.2f} (target ≥ 0.8: {verdict_c})")


if __name__ == "__main__":
    sys.exit(main())
