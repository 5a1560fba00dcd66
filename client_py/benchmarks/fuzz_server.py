"""Network fuzzer of `quadzen serve` (issue 10): hostile queries on the six operation keys.

The fuzzer itself is `tests/fuzzing.py` (the end-to-end suite runs a short round of it in
`tests/test_fuzz.py`); this is its command line, for long runs and for fuzzing a server that is
already running. By default it starts its own server on a free loopback port and stops it at
the end. It prints a one-line JSON summary and exits 1 when the server died, stopped answering,
failed a clean request afterwards, or gave a finding (saved with the messages before it to
`--repro-dir`). `docs/fuzzing.md` says what is sent.

    ~/.cache/quadzen/venv/bin/python client_py/benchmarks/fuzz_server.py --messages 100000 --seed 1
    ~/.cache/quadzen/venv/bin/python client_py/benchmarks/fuzz_server.py --replay out/fuzz/fuzz-repro-...json
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))

import fuzzing  # tests/fuzzing.py, through the path set just above


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--messages", type=int, default=100_000, help="hostile queries to send")
    p.add_argument("--seed", type=int, default=0, help="seeds the message stream")
    p.add_argument("--concurrency", type=int, default=32, help="queries in flight at most")
    p.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for each reply")
    p.add_argument(
        "--endpoint", help="fuzz the server here (e.g. tcp/127.0.0.1:7447) instead of starting one"
    )
    p.add_argument("--server-id", default="local", help="the --id of the server at --endpoint")
    p.add_argument("--pid", type=int, help="process id of the server at --endpoint (for RSS and threads)")
    p.add_argument("--binary", help="the quadzen binary to start (default: $QUADZEN_SERVER or the build)")
    p.add_argument("--repro-dir", type=Path, default=Path("out/fuzz"), help="where findings are saved")
    p.add_argument("--max-thread-growth", type=int, help="fail when the server's threads grew by more")
    p.add_argument("--max-rss-growth-mib", type=float, help="fail when the server's RSS grew by more")
    p.add_argument(
        "--max-rss-growth-after-warmup-mib",
        type=float,
        help="fail when its RSS grew by more after the warm-up",
    )
    p.add_argument("--kinds", help="only these message kinds, comma-separated (random, valid, mutate, ...)")
    p.add_argument("--replay", type=Path, help="send a saved reproducer's messages one by one instead")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    args = p.parse_args(argv)

    def progress(line: str) -> None:
        if not args.quiet:
            print(line, file=sys.stderr, flush=True)

    if args.endpoint:
        return fuzz(args, args.endpoint, args.server_id, args.pid, progress, None)
    args.repro_dir.mkdir(parents=True, exist_ok=True)
    with fuzzing.serve(args.binary, log_dir=args.repro_dir) as server:
        progress(
            f"started {server.endpoint} --id {server.server_id} (pid {server.process.pid}, log {server.log})"
        )
        return fuzz(args, server.endpoint, server.server_id, server.process.pid, progress, server)


def fuzz(
    args: argparse.Namespace,
    endpoint: str,
    server_id: str,
    pid: int | None,
    progress: Callable[[str], None],
    server: fuzzing.ServerProcess | None,
) -> int:
    if args.replay:
        index, what = fuzzing.replay(endpoint, server_id, args.replay, pid=pid, timeout=args.timeout)
        print(f"replay {args.replay}: " + (f"message {index}: {what}" if index is not None else what))
        return 0 if index is None else 1
    s = fuzzing.run_fuzz(
        endpoint,
        server_id,
        args.messages,
        args.seed,
        pid=pid,
        concurrency=args.concurrency,
        timeout=args.timeout,
        repro_dir=args.repro_dir,
        progress=progress,
        kinds=args.kinds.split(",") if args.kinds else None,
    )

    def kib(mib: float | None) -> int | None:
        return None if mib is None else int(mib * 1024)

    s.check_growth(
        args.max_thread_growth, kib(args.max_rss_growth_mib), kib(args.max_rss_growth_after_warmup_mib)
    )
    if server is not None and not s.server_alive:
        progress(f"server log tail:\n{server.stderr_tail()}")
    print(s.to_json(), flush=True)
    return 0 if s.ok else 1


if __name__ == "__main__":
    sys.exit(main())
