"""The tuned flatness baseline against the default gains and the (35, 6) hand sweep, on the
held-out sets of docs/results.md (docs/results/tuned/README.md).

    python docs/results/tuned/compare_tuned.py --out docs/results/tuned

Each baseline is a ``quadzen.compare.Policy`` flying with ``action_mode="none"``; the tuned
one takes its gains from ``controller.toml`` (``quadzen tune --out``) as scenario overrides.
"""

from __future__ import annotations

import argparse
import tomllib
from pathlib import Path

from quadzen.compare import Policy, compare

HERE = Path(__file__).resolve().parent
K35 = {"kp_xy": 35.0, "kd_xy": 6.0, "kp_z": 35.0, "kd_z": 6.0}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--controller", type=Path, default=HERE / "controller.toml")
    parser.add_argument("--seeds", default="1000-1019", help="first-last")
    parser.add_argument("--out", type=Path, default=Path("tuned"))
    args = parser.parse_args()
    tuned = tomllib.loads(args.controller.read_text())
    first, last = (int(s) for s in args.seeds.split("-"))
    policies = [
        Policy(name="drag-aware", action_mode="none"),
        Policy(name="drag-aware-k35", action_mode="none", overrides={"controller": {"gains": K35}}),
        Policy(name="tuned", action_mode="none", overrides=tuned),
    ]
    scenarios = ["train_random", "circle_gusts", "lemniscate_gusts"]
    result = compare(policies, scenarios, range(first, last + 1), reference="drag-aware-k35")
    args.out.mkdir(parents=True, exist_ok=True)
    result.to_csv(args.out / "compare.csv")
    result.to_json(args.out / "compare.json")
    (args.out / "compare.md").write_text(result.markdown())
    print(result.table())


if __name__ == "__main__":
    main()
