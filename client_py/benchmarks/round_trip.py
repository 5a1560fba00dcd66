"""One env step over Zenoh against the bare Zenoh echo, as ratios measured in one run (issue 15).

For each N, one round measures, back to back and interleaved in short slices:

- the floor: a Zenoh query from Python to the Rust echo (``quadzen echo --sized``) whose request
  is as long as a step request of N envs and whose reply is as long as its step reply, through a
  querier with the real client's settings (client mode, one connect endpoint, multicast scouting
  off, express, no consolidation);
- ``TrackVectorEnv.step`` of N envs (scenario ``train_random``, zero actions, next-step
  autoreset) against ``quadzen serve``.

The ratio of the two medians is the figure. Each build (a server binary and the client package
it is run with) is measured in its own worker process, one after the other in every round, so
builds are compared within the same minutes of a shared machine:

    ~/.cache/quadzen/venv/bin/python client_py/benchmarks/round_trip.py \\
        --build before=/path/to/old/quadzen:/path/to/old/client_py \\
        --build after=/root/.cache/quadzen/target/release/quadzen:client_py --rounds 7

Without ``--build`` it measures ``$QUADZEN_SERVER`` (or the default target's binary) with the
client it is run with. The echo is the ``--echo`` binary (default: the last build's server), so
every build is measured against the same floor.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from throughput import free_port, process

REPO = Path(__file__).resolve().parents[2]
DEFAULT_SERVER = os.environ.get("QUADZEN_SERVER", "/root/.cache/quadzen/target/release/quadzen")
SCENARIO = "train_random"
ECHO_KEY = "quadzen/bench/echo"
SERVER_ID = "bench"
TIMEOUT_S = 10.0
START_TIMEOUT_S = 15.0
#: Calls per slice: echo and step alternate slice by slice, so that both see the same load.
SLICE = 50


def interleaved(fns: Sequence[Callable[[], object]], seconds: float, max_calls: int) -> list[list[float]]:
    """Times each of ``fns`` one call at a time (µs), in alternating slices of ``SLICE`` calls,
    for at most ``seconds`` or ``max_calls`` calls of each; ``SLICE`` untimed calls first."""
    for fn in fns:
        for _ in range(SLICE):
            fn()
    clock = time.perf_counter
    out: list[list[float]] = [[] for _ in fns]
    end = clock() + seconds
    while len(out[0]) < max_calls and clock() < end:
        for fn, samples in zip(fns, out, strict=True):
            for _ in range(SLICE):
                t0 = clock()
                fn()
                samples.append((clock() - t0) * 1e6)
    return out


def worker(args: argparse.Namespace) -> int:
    """Measures one build: prints one JSON line per N."""
    import numpy as np
    import zenoh

    import quadzen
    from quadzen import _wire
    from quadzen._transport import _client_config
    from quadzen.vector import TrackVectorEnv

    ns = [int(x) for x in args.ns.split(",")]
    echo_ep, serve_ep = f"tcp/127.0.0.1:{free_port()}", f"tcp/127.0.0.1:{free_port()}"
    with (
        process([args.server, "serve", "--listen", serve_ep, "--id", SERVER_ID], "serve"),
        process([args.echo, "echo", "--sized", "--listen", echo_ep, "--key", ECHO_KEY], "echo"),
    ):
        deadline = time.monotonic() + START_TIMEOUT_S
        while True:
            try:
                conn = quadzen.connect(serve_ep, server_id=SERVER_ID, timeout=TIMEOUT_S, spawn=False)
                break
            except quadzen.QuadzenError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        session = zenoh.open(_client_config(echo_ep))
        querier = session.declare_querier(
            ECHO_KEY, timeout=TIMEOUT_S, consolidation=zenoh.ConsolidationMode.NONE, express=True
        )
        while not any(r.ok is not None for r in session.get(ECHO_KEY, payload=b"ping", timeout=1.0)):
            if time.monotonic() > deadline:
                raise RuntimeError("quadzen echo did not answer")
            time.sleep(0.05)
        try:
            for n in ns:
                env = TrackVectorEnv(n, SCENARIO, connection=conn, server_id=SERVER_ID, seed=0)
                try:
                    env.reset(seed=0)
                    a = np.zeros((n, 4), np.float32)
                    request = _wire.encode_step(env._handle.spec.handle, a)
                    reply_len = len(conn.request("step", request))
                    # The echo's reply length first, then padding to the step request's length.
                    ask = reply_len.to_bytes(8, "little") + bytes(len(request) - 8)

                    def echo(ask: bytes = ask) -> bytes:
                        for reply in querier.get(payload=ask):
                            ok = reply.ok
                            if ok is not None:
                                return bytes(ok.payload.to_bytes())
                        raise RuntimeError("echo: no reply")

                    got = len(echo())
                    if got != reply_len:
                        raise RuntimeError(f"the echo replied {got} bytes, not {reply_len}: not --sized?")
                    step = env.step
                    e, s = interleaved([echo, lambda a=a, step=step: step(a)], args.seconds, args.max_calls)
                    row = {
                        "n": n,
                        "request_bytes": len(request),
                        "reply_bytes": reply_len,
                        "echo_us": statistics.median(e),
                        "step_us": statistics.median(s),
                        "calls": len(s),
                    }
                    print(json.dumps(row), flush=True)
                finally:
                    env.close()
        finally:
            conn.close()
            querier.undeclare()
            session.close()
    return 0


def run_worker(
    server: str, pythonpath: str, echo: str, ns: str, seconds: float, max_calls: int
) -> list[dict[str, Any]]:
    env = {**os.environ, "PYTHONPATH": pythonpath, "QUADZEN_SERVER": server}
    cmd = [sys.executable, __file__, "--worker", "--server", server, "--echo", echo, "--ns", ns]
    cmd += ["--seconds", str(seconds), "--max-calls", str(max_calls)]
    out = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True, timeout=600)
    return [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--build", action="append", default=[], metavar="LABEL=SERVER:PYTHONPATH")
    p.add_argument("--echo", help="the quadzen binary that runs the echo (default: the last build's)")
    p.add_argument("--ns", default="1,64,1024")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--seconds", type=float, default=2.0, help="time per N per round, s")
    p.add_argument("--max-calls", type=int, default=5000)
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--server", default=DEFAULT_SERVER, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.worker:
        return worker(args)

    builds: list[tuple[str, str, str]] = []
    for spec in args.build or [f"this={DEFAULT_SERVER}:{REPO / 'client_py'}"]:
        label, _, rest = spec.partition("=")
        server, _, pythonpath = rest.partition(":")
        builds.append((label, server, str(Path(pythonpath or REPO / "client_py").resolve())))
    echo = args.echo or builds[-1][1]
    rounds = max(1, min(args.rounds, 50))
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"# load average before the run: {load}; {rounds} rounds; echo {echo}")
    results: dict[str, list[list[dict[str, Any]]]] = {label: [] for label, _, _ in builds}
    for r in range(rounds):
        # Alternate the order, so that neither build always runs first in a round.
        order = builds if r % 2 == 0 else builds[::-1]
        for label, server, pythonpath in order:
            rows = run_worker(server, pythonpath, echo, args.ns, args.seconds, args.max_calls)
            results[label].append(rows)
            summary = ", ".join(f"N={x['n']} {x['step_us'] / x['echo_us']:.2f}" for x in rows)
            print(f"# round {r + 1} {label}: {summary}", file=sys.stderr, flush=True)
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"# load average after the run: {load}")
    print()
    print(
        "| build | N | request, reply bytes | echo µs | step µs | step / echo: median | range over rounds |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|")
    for label, _, _ in builds:
        for i, n in enumerate(int(x) for x in args.ns.split(",")):
            rows = [rs[i] for rs in results[label]]
            ratios = [x["step_us"] / x["echo_us"] for x in rows]
            print(
                f"| {label} | {n} | {rows[0]['request_bytes']}, {rows[0]['reply_bytes']} | "
                f"{statistics.median(x['echo_us'] for x in rows):.0f} | "
                f"{statistics.median(x['step_us'] for x in rows):.0f} | "
                f"**{statistics.median(ratios):.2f}** | {min(ratios):.2f} to {max(ratios):.2f} |"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
