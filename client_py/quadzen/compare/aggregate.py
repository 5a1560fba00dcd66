"""Several models of one policy (one per training seed) as one row: the spread across the
evaluation seeds and the spread across the models, which are two different questions.

- Across evaluation seeds (the row's usual columns): per seed, the mean over the models of
  that seed's flight, then the mean and Student's t interval over the seeds. It says how
  much the result depends on the trajectories, gusts and noise drawn.
- Across models (the extra columns): per model, its mean over the seeds, then the mean and
  Student's t interval over the models, and the worst and best model. It says how much the
  result depends on the training run; a claim "for each training seed" is about the worst.

A crashed flight has no tracking error (``FlightMetrics``): the per-seed mean takes the models
that did not crash, a model's mean the seeds it did not crash on; crashes are pooled over
every flight of every model.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from quadzen.compare.metrics import COLUMNS, FlightMetrics
from quadzen.compare.stats import Interval, mean_interval, rate_interval


@dataclass(frozen=True)
class AcrossModels:
    """A policy's spread across its models: ``e_a`` (cm) and ``vs_reference`` (%, paired seed
    by seed with the reference policy) over the models' own means, with the lowest and
    highest model mean in ``*_range``."""

    members: list[str]
    e_a: Interval
    e_a_range: tuple[float, float]
    vs_reference: Interval | None
    vs_range: tuple[float, float] | None


def _finite_mean(values: Sequence[float]) -> float:
    x = np.asarray([v for v in values if np.isfinite(v)], dtype=np.float64)
    return float(x.mean()) if x.size else float("nan")


def _spread(values: Sequence[float]) -> tuple[Interval, tuple[float, float]]:
    finite = [v for v in values if np.isfinite(v)]
    nan = float("nan")
    return mean_interval(finite), (min(finite), max(finite)) if finite else (nan, nan)


def _vs(m: FlightMetrics, r: FlightMetrics) -> float:
    return 100.0 * (m.e_a / r.e_a - 1.0) if np.isfinite(m.e_a + r.e_a) else float("nan")


def aggregate(
    members: Sequence[str],
    per_member: Sequence[Sequence[FlightMetrics]],
    reference: Sequence[FlightMetrics] | None,
) -> tuple[dict[str, Interval], Interval | None, AcrossModels]:
    """The row's metrics across evaluation seeds, its ``vs_reference`` across them, and its
    spread across models. ``per_member[i][j]`` is model i on seed j, the same seeds in the
    same order for every model and for ``reference``."""
    if len(members) < 2 or len(per_member) != len(members):
        raise ValueError(f"an aggregate needs two or more models with their flights; got {list(members)}")
    seeds = len(per_member[0])
    if any(len(ms) != seeds for ms in per_member) or (reference is not None and len(reference) != seeds):
        raise ValueError("every model of an aggregate must have flown the same seeds")
    metrics: dict[str, Interval] = {}
    for key, _, _ in COLUMNS:
        if key == "crash_rate":
            metrics[key] = rate_interval([m.crashed for ms in per_member for m in ms])
            continue
        by_seed = [_finite_mean([getattr(ms[j], key) for ms in per_member]) for j in range(seeds)]
        metrics[key] = mean_interval([v for v in by_seed if np.isfinite(v)])
    e_a, e_a_range = _spread([_finite_mean([m.e_a for m in ms]) for ms in per_member])
    vs_seeds: Interval | None = None
    vs_models: Interval | None = None
    vs_range: tuple[float, float] | None = None
    if reference is not None:
        by_seed = [_finite_mean([_vs(ms[j], reference[j]) for ms in per_member]) for j in range(seeds)]
        vs_seeds = mean_interval([v for v in by_seed if np.isfinite(v)])
        by_model = [
            _finite_mean([_vs(m, r) for m, r in zip(ms, reference, strict=True)]) for ms in per_member
        ]
        vs_models, vs_range = _spread(by_model)
    return metrics, vs_seeds, AcrossModels(list(members), e_a, e_a_range, vs_models, vs_range)
