"""``python -m quadzen.compare``: fly policies on the same scenarios and seeds, and write the
table (printed, and as compare.md), compare.csv, compare.json and compare.png into ``--out``."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from quadzen.compare import PolicyError, compare
from quadzen.errors import QuadzenError


def seed_list(text: str) -> list[int]:
    """``0-9``, ``1,5,7`` or a mix: ``0-4,10``."""
    seeds: list[int] = []
    try:
        for part in text.split(","):
            lo, sep, hi = part.partition("-")
            seeds += list(range(int(lo), int(hi) + 1)) if sep else [int(lo)]
    except ValueError:
        raise argparse.ArgumentTypeError(f"seeds {text!r}: expected e.g. 0-9 or 1,5,7") from None
    if not seeds:
        raise argparse.ArgumentTypeError(f"seeds {text!r}: no seed")
    return seeds


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m quadzen.compare", description=__doc__)
    parser.add_argument(
        "--policy",
        action="append",
        help="no-drag, drag-aware, an SB3 model file, a .toml file with a [controller] table (flown "
        "alone), or NAME=FILE; NAME=A.zip,B.zip,... aggregates several models of one policy "
        "(repeat; default: the two baselines)",
    )
    parser.add_argument(
        "--scenario", action="append", help="a built-in name or a .toml file (repeat; default: train_random)"
    )
    parser.add_argument("--seeds", type=seed_list, default=list(range(10)), help="default 0-9")
    parser.add_argument(
        "--overrides", type=json.loads, default=None, help="JSON tables merged over every scenario"
    )
    parser.add_argument(
        "--reference", default="drag-aware", help="the policy the 'E_a vs' column compares with"
    )
    parser.add_argument("--out", type=Path, default=Path("compare"), help="output folder (default ./compare)")
    parser.add_argument(
        "--rerun", type=Path, default=None, help="also save every policy's first flight to this .rrd"
    )
    parser.add_argument(
        "--endpoint", default=None, help="a running server (default: local, started if needed)"
    )
    parser.add_argument(
        "--speed-bins",
        type=lambda text: [float(x) for x in text.split(",")],
        default=None,
        help="also print E_a by reference speed, e.g. 0,1,2,3,4,5 (m/s), for speed ramps",
    )
    parser.add_argument("--server-id", default="local", help="the server's --id (default: local)")
    args = parser.parse_args(argv)
    started = time.monotonic()
    try:
        result = compare(
            args.policy or ["no-drag", "drag-aware"],
            args.scenario or ["train_random"],
            args.seeds,
            overrides=args.overrides,
            reference=args.reference,
            rerun=args.rerun,
            endpoint=args.endpoint,
            server_id=args.server_id,
        )
        args.out.mkdir(parents=True, exist_ok=True)
        result.to_csv(args.out / "compare.csv")
        result.to_json(args.out / "compare.json")
        (args.out / "compare.md").write_text(result.markdown())
        result.plot(args.out / "compare.png")
    except (PolicyError, QuadzenError, ValueError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(result.table())
    if args.speed_bins is not None:
        try:
            by_speed = result.by_speed(args.speed_bins)
        except ValueError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        print(by_speed)
        (args.out / "by_speed.txt").write_text(by_speed)
    written = ", ".join(
        str(args.out / f) for f in ("compare.csv", "compare.json", "compare.md", "compare.png")
    )
    print(f"wrote {written}" + (f", {args.rerun}" if args.rerun else ""))
    print(f"({time.monotonic() - started:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
