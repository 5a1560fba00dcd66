#!/usr/bin/env python3
"""Instructions per bare control step and per env batch step, from callgrind (docs/benchmarks.md,
"Issue 15: a leaner core").

Runs the example `step_cost` under `valgrind --tool=callgrind` once per scenario and batch
size, reads the inclusive cost of its two measured functions with `callgrind_annotate`, and
prints instructions per call: per bare step (`Flight::step`) and per env of a batch step
(`TrackEnvBatch::step` / N). Instruction counts do not depend on the machine's load.

    python3 server/sim/step_cost.py [--steps 2000] [--ns 1,16] [--bin PATH] [--baseline PATH] \
        scenarios/circle.toml scenarios/train_random.toml

`--baseline` names a second build of the example (e.g. one of an older commit): both are
measured in the same run and the table gains their ratio.
"""

import argparse
import os
import re
import subprocess
import sys
import tempfile

TARGET = os.environ.get("CARGO_TARGET_DIR", os.path.expanduser("~/.cache/quadzen/target"))
LINE = re.compile(r"^\s*([\d,]+)\s.*?:step_cost::(bare_step|batch_step)\b")


def measure(binary: str, scenario: str, steps: int, n: int) -> tuple[float, float]:
    """(instructions per bare step, instructions per env of a batch step of n envs)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "callgrind.out")
        subprocess.run(
            ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", binary, scenario, str(steps), str(n)],
            check=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        text = subprocess.run(
            ["callgrind_annotate", "--inclusive=yes", out], check=True, capture_output=True, text=True
        ).stdout
    cost = {"bare_step": 0, "batch_step": 0}
    for line in text.splitlines():
        m = LINE.match(line)
        if m:
            # A function appears once per source file its inlined code came from; the entry of
            # its own file is the largest and holds the whole inclusive cost.
            cost[m.group(2)] = max(cost[m.group(2)], int(m.group(1).replace(",", "")))
    if not all(cost.values()):
        sys.exit(f"{binary}: measured functions not found in the profile (built with debug info?)")
    return cost["bare_step"] / steps, cost["batch_step"] / (steps * n)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="+")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--ns", default="1,16", help="batch sizes, comma-separated (below 32: one thread)")
    ap.add_argument("--bin", default=os.path.join(TARGET, "release", "examples", "step_cost"))
    ap.add_argument("--baseline", help="a second build of the example, measured alongside")
    args = ap.parse_args()
    builds = [("this build", args.bin)] + ([("baseline", args.baseline)] if args.baseline else [])
    ns = [int(n) for n in args.ns.split(",")]
    print("| scenario | build | bare step | " + " | ".join(f"batch step per env, N = {n} | ratio" for n in ns) + " |")
    print("|---|---|---:|" + "---:|---:|" * len(ns))
    results = {}
    for scenario in args.scenarios:
        for name, binary in builds:
            row = [measure(binary, scenario, args.steps, n) for n in ns]
            bare = row[0][0]
            results[(scenario, name)] = (bare, [b for _, b in row])
            cells = " | ".join(f"{b:,.0f} | {b / bare:.3f}" for _, b in row)
            print(f"| {os.path.basename(scenario)} | {name} | {bare:,.0f} | {cells} |", flush=True)
    if args.baseline:
        print("\nthis build / baseline:")
        for scenario in args.scenarios:
            new, old = results[(scenario, "this build")], results[(scenario, "baseline")]
            per_n = ", ".join(f"batch N = {n} {a / b:.3f}" for n, a, b in zip(ns, new[1], old[1]))
            print(f"  {os.path.basename(scenario)}: bare {new[0] / old[0]:.3f}, {per_n}")


if __name__ == "__main__":
    main()
