"""Server memory per env (issue 15, target 5): bytes of ``quadzen serve`` memory per env at
N = 1, 1024 and 16384, scenario ``train_random``, on 127.0.0.1 only.

    ~/.cache/quadzen/venv/bin/python client_py/benchmarks/memory.py              # about 30 s
    ~/.cache/quadzen/venv/bin/python client_py/benchmarks/memory.py --repeats 3

For each N and each repeat, a fresh server is started (so that no allocator state is carried
over from a larger N) with its env limits raised (``--max-envs-per-handle``, ``--max-envs`` and
``--max-step-cost``: the defaults, 4096 envs per handle and 262,144 physics steps per request,
refuse one handle of 16384 envs of 18 physics steps each). Then:

1. warm-up: one env is made, reset, stepped 10 times and closed, so that the server's one-time
   allocations (the parsed scenario, the step threads, Zenoh's buffers for a reply) are in the
   baseline;
2. ``base``: the server's memory;
3. ``made``: after ``TrackVectorEnv(N, "train_random")`` and ``reset``;
4. ``stepped``: after 20 steps of zero actions (the batch's output columns, the reply buffer);
5. ``closed``: after ``close``, to show what is given back.

Memory is read from ``/proc/<pid>/status`` (``VmRSS``, ``VmHWM``) and ``/proc/<pid>/smaps_rollup``
(``Pss``), in kB. Bytes per env = (stepped - base) / N. At N = 1 the difference is within the
granularity of pages and allocator arenas, so only N = 1024 and 16384 say much per env.

Besides the measurement, the server's own estimate of an env's bytes, the figure it checks
against its 256 MiB limit per handle at ``make``, is read from the refusal of a make too large
for that limit (the error names the bytes per env).

The server binary is ``$QUADZEN_SERVER`` or ``~/.cache/quadzen/target/release/quadzen``.
"""

from __future__ import annotations

import argparse
import re
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from throughput import SERVER, SERVER_ID, connect_when_up, free_port, machine, process

import quadzen
from quadzen.vector import TrackVectorEnv

SCENARIO = "train_random"
NS = (1, 1024, 16384)
LIMIT = 1 << 20  # envs per handle and over all handles, for every run here
STEP_COST = 1 << 26  # physics steps per request
STEPS = 20


@dataclass(frozen=True)
class Mem:
    """Memory of a process, kB."""

    rss: int
    hwm: int
    pss: int

    @staticmethod
    def of(pid: int) -> Mem:
        status: dict[str, int] = {}
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            key, _, rest = line.partition(":")
            if key in ("VmRSS", "VmHWM"):
                status[key] = int(rest.split()[0])
        pss = -1
        try:
            for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
                if line.startswith("Pss:"):
                    pss = int(line.split()[1])
                    break
        except OSError:
            pass
        return Mem(status.get("VmRSS", -1), status.get("VmHWM", -1), pss)


@dataclass(frozen=True)
class Run:
    n: int
    base: Mem
    made: Mem
    stepped: Mem
    closed: Mem

    def per_env(self, field: str, at: str = "stepped") -> float:
        """Bytes per env of ``field`` (rss, pss) between the baseline and ``at``."""
        after: Mem = getattr(self, at)
        grown: int = getattr(after, field) - getattr(self.base, field)
        return grown * 1024 / self.n


def settle() -> None:
    """Lets the server finish a reply it is still sending before memory is read."""
    time.sleep(0.3)


def measure(n: int) -> Run:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    args = [
        SERVER,
        "serve",
        "--listen",
        endpoint,
        "--id",
        SERVER_ID,
        "--max-envs-per-handle",
        str(LIMIT),
        "--max-envs",
        str(LIMIT),
        "--max-step-cost",
        str(STEP_COST),
        "--exit-when-idle",
        "120",
    ]
    with process(args, "quadzen serve") as serve:
        conn = connect_when_up(endpoint, serve)
        try:
            warm = TrackVectorEnv(1, SCENARIO, connection=conn, server_id=SERVER_ID, seed=0)
            warm.reset(seed=0)
            a1 = np.zeros((1, 4), dtype=np.float32)
            for _ in range(10):
                warm.step(a1)
            warm.close()
            settle()
            base = Mem.of(serve.pid)
            env = TrackVectorEnv(n, SCENARIO, connection=conn, server_id=SERVER_ID, seed=0)
            env.reset(seed=0)
            settle()
            made = Mem.of(serve.pid)
            a = np.zeros((n, 4), dtype=np.float32)
            for _ in range(STEPS):
                env.step(a)
            settle()
            stepped = Mem.of(serve.pid)
            env.close()
            settle()
            closed = Mem.of(serve.pid)
        finally:
            conn.close()
    return Run(n, base, made, stepped, closed)


def server_estimate() -> int | None:
    """The server's own bytes per env of ``SCENARIO``, from the refusal of a make over its
    256 MiB limit per handle (the error names the bytes each); None if it does not say."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    args = [SERVER, "serve", "--listen", endpoint, "--id", SERVER_ID]
    args += ["--max-envs-per-handle", str(LIMIT), "--max-envs", str(LIMIT), "--max-step-cost", str(1 << 40)]
    with process(args, "quadzen serve") as serve:
        conn = connect_when_up(endpoint, serve)
        try:
            TrackVectorEnv(LIMIT, SCENARIO, connection=conn, server_id=SERVER_ID, seed=0).close()
        except quadzen.QuadzenError as e:
            m = re.search(r"x (\d+) bytes each", str(e))
            return int(m.group(1)) if m else None
        finally:
            conn.close()
    return None


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ns", default=",".join(map(str, NS)), help="comma-separated N list")
    p.add_argument("--repeats", type=int, default=2, help="fresh servers per N")
    args = p.parse_args()
    ns = [int(x) for x in args.ns.split(",")]
    repeats = max(1, min(args.repeats, 10))
    if not Path(SERVER).is_file():
        print(f"no server binary at {SERVER}: set $QUADZEN_SERVER or build it", file=sys.stderr)
        return 2
    print(f"# machine: {machine()}")
    print(f"# server: {SERVER}; scenario {SCENARIO}; {repeats} fresh servers per N")
    runs: dict[int, list[Run]] = {n: [] for n in ns}
    for r in range(repeats):
        for n in ns if r % 2 == 0 else reversed(ns):
            print(f"# repeat {r + 1}/{repeats}, N = {n}", file=sys.stderr)
            runs[n].append(measure(n))
    estimate = server_estimate()

    print()
    print("Server memory, kB (VmRSS / Pss), each run; per env = (stepped - base) / N")
    print()
    print("| N | base | made + reset | after 20 steps | closed | peak (VmHWM) | B/env RSS | B/env Pss |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for n in ns:
        for run in runs[n]:
            print(
                f"| {n} | {run.base.rss:,} / {run.base.pss:,} | {run.made.rss:,} / {run.made.pss:,} | "
                f"{run.stepped.rss:,} / {run.stepped.pss:,} | {run.closed.rss:,} / {run.closed.pss:,} | "
                f"{run.stepped.hwm:,} | {run.per_env('rss'):,.0f} | {run.per_env('pss'):,.0f} |"
            )
    print()
    print("Bytes of server memory per env (median over the runs; made = after make + reset only)")
    print()
    print("| N | per env, RSS | per env, Pss | of which at make + reset (RSS) |")
    print("|---:|---:|---:|---:|")
    for n in ns:
        rss = statistics.median(r.per_env("rss") for r in runs[n])
        pss = statistics.median(r.per_env("pss") for r in runs[n])
        made = statistics.median(r.per_env("rss", "made") for r in runs[n])
        print(f"| {n} | {rss:,.0f} | {pss:,.0f} | {made:,.0f} |")
    print()
    said = f"{estimate:,} B" if estimate is not None else "not found in the refusal"
    print(f"The server's own estimate per env (its 256 MiB per-handle check at make): {said}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
