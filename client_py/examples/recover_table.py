"""The recover task (scenarios/recover.toml) as one table: crashes and time to 2 cm.

    python client_py/examples/recover_table.py --policy tuned=docs/results/tuned/controller.toml \
        --policy residual=docs/results/residual/model.zip --seeds 1000-1019 --out docs/results/recover

Every episode starts off a hover reference (position, velocity, tilt and rates drawn per
seed) on a vehicle whose mass the controller knows only within 20 %. The time to 2 cm is the
first time after which |E_p| stays under 2 cm to the episode's end (a settling time; a
flight that never settles, or crashes, has none). Policies are written as for
``python -m quadzen.compare``; each model of a list has its row, and the list a pooled one.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from quadzen.compare import FlightLog, compare
from quadzen.compare.__main__ import seed_list
from quadzen.compare.stats import mean_interval

SCENARIO = "recover"
THRESHOLD = 0.02  # m


def settle_time(f: FlightLog, threshold: float = THRESHOLD) -> float:
    """The first time after which |E_p| stays under ``threshold``; NaN if it never does (or
    the flight crashed). The time is that of the first sample of the final run under it."""
    if f.crash != 0 or f.e_p.size == 0:
        return math.nan
    above = np.flatnonzero(f.e_p >= threshold)
    if above.size == 0:
        return 0.0
    last = int(above[-1])
    return math.nan if last + 1 >= f.e_p.size else float(f.t[last + 1])


def table(flights: list[FlightLog], policies: list[str], groups: dict[str, list[str]]) -> str:
    lines = [
        "| policy | crashes | settled to 2 cm | time to 2 cm [s] | RMS \\|w_cmd\\| [rad/s] |",
        "|---|---|---|---|---|",
    ]
    rows = [(p, [p]) for p in policies]
    rows += list(groups.items())
    for name, members in rows:
        fs = [f for f in flights if f.policy in members]
        times = [settle_time(f) for f in fs]
        settled = [t for t in times if np.isfinite(t)]
        crashes = sum(f.crash != 0 for f in fs)
        t = mean_interval(settled)
        rates = mean_interval([float(np.sqrt((f.command[:, 1:] ** 2).sum(axis=1).mean())) for f in fs])
        t_cell = "—" if t.n == 0 else f"{t:.2f}"
        lines.append(f"| {name} | {crashes}/{len(fs)} | {len(settled)}/{len(fs)} | {t_cell} | {rates:.2f} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", action="append", required=True, help="as quadzen.compare's (repeat)")
    parser.add_argument("--seeds", type=seed_list, default=list(range(1000, 1020)), help="default 1000-1019")
    parser.add_argument("--scenario", default=SCENARIO, help=f"default {SCENARIO}")
    parser.add_argument("--out", type=Path, default=None, help="write recover.md and compare files here")
    args = parser.parse_args()
    result = compare(args.policy, [args.scenario], args.seeds, reference=None)
    text = table(result.flights, result.policies, dict(result.groups))
    print(text)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "recover.md").write_text(text)
        result.to_csv(args.out / "compare.csv")
        result.to_json(args.out / "compare.json")


if __name__ == "__main__":
    main()
