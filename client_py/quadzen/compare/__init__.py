"""Learned policies against the flatness controller, on the same scenarios and seeds.

```python
from quadzen.compare import compare
result = compare(["no-drag", "drag-aware", "runs/residual/model.zip"],
                 scenarios=["train_random", "circle_gusts"], seeds=range(100, 120))
print(result.table())
result.to_csv("compare.csv"); result.to_json("compare.json"); result.plot("compare.png")
```

Or from a shell: ``python -m quadzen.compare --help``.

A policy is a baseline name (``"no-drag"``, ``"drag-aware"``), the path of a stable-baselines3
model or of a ``.toml`` file with a ``[controller]`` table (a tuned baseline, flown alone)
(``"name=path"`` names it), a ``(name, callable)`` pair whose callable maps observations
(N x D float32) to actions (N x 4), or a ``Policy``. ``"name=a/model.zip,b/model.zip"`` flies
several models of one policy (one per training seed, say) and adds a row that aggregates
them, with the spread across evaluation seeds and across the models
(``quadzen.compare.aggregate``). Every policy flies every scenario once per
seed, with the same seeds, so each sees the same trajectories, gusts and noise. The table
gives, per policy and scenario, the mean and 95 % interval across seeds of E_a, max |E_p| and
std |E_p| (P Table I), the crash rate and the control effort.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from quadzen._transport import DEFAULT_ENDPOINT, DEFAULT_SERVER_ID, Connection, acquire_shared, release_shared
from quadzen.compare.aggregate import AcrossModels
from quadzen.compare.policies import (
    ActFn,
    Policy,
    PolicyError,
    baseline,
    from_callable,
    from_controller,
    from_sb3,
    resolve_all,
)
from quadzen.compare.recording import Recording
from quadzen.compare.report import Comparison, Row
from quadzen.compare.rollout import FlightLog, fly
from quadzen.compare.stats import Interval

# What the server accepts as a viewer run name (docs/viewer.md).
_RUN_NAME = re.compile(r"(?!reference$)[A-Za-z0-9_.-]{1,64}")

__all__ = [
    "AcrossModels",
    "Comparison",
    "FlightLog",
    "Interval",
    "Policy",
    "PolicyError",
    "Row",
    "baseline",
    "compare",
    "from_callable",
    "from_controller",
    "from_sb3",
]


def compare(
    policies: Sequence[str | Policy | tuple[str, ActFn]],
    scenarios: Sequence[str | Path],
    seeds: Iterable[int],
    *,
    overrides: Mapping[str, Any] | None = None,
    reference: str | None = "drag-aware",
    rerun: str | Path | None = None,
    endpoint: str | None = None,
    server_id: str = DEFAULT_SERVER_ID,
    connection: Connection | None = None,
    timeout: float = 10.0,
) -> Comparison:
    """Flies every policy on every scenario once per seed.

    ``overrides`` apply to every scenario (as in ``gymnasium.make``). ``reference`` is the
    policy the ``E_a vs`` column compares with, seed by seed. ``rerun`` saves one .rrd file
    with the first seed's flight of every policy, each policy a ``<run>`` (docs/viewer.md).
    Without ``endpoint`` or ``connection`` a local server is used, started if none answers.
    """
    resolved = [p for spec in policies for p in resolve_all(spec)]
    groups: dict[str, list[str]] = {}
    for p in resolved:
        if p.group is not None:
            groups.setdefault(p.group, []).append(p.name)
    names = [p.name for p in resolved]
    if len(set(names + list(groups))) != len(names) + len(groups):
        raise PolicyError(
            f"policy names must differ; got {names + list(groups)} (name them with 'name=path')"
        )
    if rerun is not None and (bad := [n for n in names if not _RUN_NAME.fullmatch(n)]):
        raise PolicyError(f"policy names {bad} cannot name rerun runs: use 1 to 64 of A-Z a-z 0-9 _ . -")
    seed_list = [int(s) for s in seeds]
    if not seed_list:
        raise ValueError("compare needs at least one seed")
    if not scenarios:
        raise ValueError("compare needs at least one scenario")
    conn = connection
    if conn is None:
        conn = acquire_shared(endpoint or DEFAULT_ENDPOINT, server_id, timeout, spawn=endpoint is None)
    recording = Recording(Path(rerun)) if rerun is not None else None
    flights: list[FlightLog] = []
    try:
        for scenario in scenarios:
            for policy in resolved:
                flights += fly(
                    policy,
                    str(scenario),
                    seed_list,
                    connection=conn,
                    overrides=overrides,
                    recording=recording,
                )
        result = Comparison(flights, seed_list, reference if reference in names else None, groups)
        if recording is not None:
            recording.finish(result.scenarios)
    finally:
        if connection is None:
            release_shared(conn)
    return result
