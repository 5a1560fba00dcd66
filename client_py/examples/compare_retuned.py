"""The learned residuals against a retuned flatness controller (docs/results.md, "Earlier
results"; ``python -m quadzen.compare --policy tuned=FILE.toml`` now does this for any table).

    python client_py/examples/compare_retuned.py --policy residual=issue6/model.zip \
        --policy residual-k35=runs/residual_k35/model.zip --out docs/results/retuned

``issue6/`` is the issue-6 model, ``git show f7c277c:docs/results/residual/model.zip`` (with
its ``config.json`` and ``vecnormalize.pkl``).

A baseline is any ``quadzen.compare.Policy``: here the drag-aware controller with stiffer
position gains, (k_p, k_d) = (35, 6) on every axis, the best stable pair of a sweep on the
training seeds 0-15. It is the reference of the ``E_a vs`` column.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from quadzen.compare import Policy, compare

GAINS = {"kp_xy": 35.0, "kd_xy": 6.0, "kp_z": 35.0, "kd_z": 6.0}
RETUNED = Policy(name="drag-aware-k35", action_mode="none", overrides={"controller": {"gains": GAINS}})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", action="append", default=[], help="NAME=model.zip (repeat)")
    parser.add_argument("--seeds", default="1000-1019", help="first-last")
    parser.add_argument("--out", type=Path, default=Path("retuned"))
    args = parser.parse_args()
    first, last = (int(s) for s in args.seeds.split("-"))
    scenarios = ["train_random", "circle_gusts", "lemniscate_gusts"]
    result = compare(
        ["drag-aware", RETUNED, *args.policy], scenarios, range(first, last + 1), reference=RETUNED.name
    )
    args.out.mkdir(parents=True, exist_ok=True)
    result.to_csv(args.out / "compare.csv")
    result.to_json(args.out / "compare.json")
    (args.out / "compare.md").write_text(result.markdown())
    print(result.table())


if __name__ == "__main__":
    main()
