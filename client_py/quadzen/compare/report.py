"""A finished comparison: per policy and scenario, each metric's mean and 95 % interval
across seeds, as a table, CSV and JSON."""

from __future__ import annotations

import csv
import itertools
import json
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quadzen.compare.aggregate import AcrossModels, aggregate
from quadzen.compare.metrics import COLUMNS, TRACKING, FlightMetrics
from quadzen.compare.rollout import FlightLog
from quadzen.compare.stats import Interval, mean_interval, rate_interval


@dataclass(frozen=True)
class Row:
    """One policy on one scenario across the seeds. ``vs_reference``: the paired per-seed
    change of E_a against the reference policy, in percent (None for the reference itself).
    ``models``: for the aggregate of several models of one policy, the spread across them
    (``quadzen.compare.aggregate``); its ``metrics`` are then across the evaluation seeds of
    the per-seed mean over the models."""

    policy: str
    scenario: str
    metrics: dict[str, Interval]
    vs_reference: Interval | None
    models: AcrossModels | None = None


@dataclass
class Comparison:
    """Every flight of a comparison, and the summaries drawn from them. ``groups`` maps the
    name of a policy flown as several models to its models' names (``name.0``, ...): each
    model has its row, and the group a row of its own after them."""

    flights: list[FlightLog]
    seeds: list[int]
    reference: str | None = "drag-aware"
    groups: Mapping[str, list[str]] = field(default_factory=dict)

    @property
    def policies(self) -> list[str]:
        return list(dict.fromkeys(f.policy for f in self.flights))

    @property
    def scenarios(self) -> list[str]:
        return list(dict.fromkeys(f.scenario for f in self.flights))

    def metrics(self, policy: str, scenario: str) -> list[FlightMetrics]:
        """Per-seed metrics, in seed order."""
        return [FlightMetrics.of(f) for f in self.flights if f.policy == policy and f.scenario == scenario]

    def rows(self) -> list[Row]:
        rows = []
        for scenario in self.scenarios:
            ref = self.metrics(self.reference, scenario) if self.reference in self.policies else None
            for policy in self.policies:
                ms = self.metrics(policy, scenario)
                # Tracking over the flights that did not crash; crashes have a column of their own.
                summary = {
                    key: rate_interval([m.crashed for m in ms])
                    if key == "crash_rate"
                    else mean_interval(
                        [v for m in ms if np.isfinite(v := getattr(m, key)) or key not in TRACKING]
                    )
                    for key, _, _ in COLUMNS
                }
                vs = None
                if ref is not None and policy != self.reference:
                    pairs = zip(ms, ref, strict=True)
                    vs = mean_interval(
                        [100.0 * (m.e_a / r.e_a - 1.0) for m, r in pairs if np.isfinite(m.e_a + r.e_a)]
                    )
                rows.append(Row(policy, scenario, summary, vs))
                group = next((g for g, ms in self.groups.items() if ms and ms[-1] == policy), None)
                if group is not None:
                    members = self.groups[group]
                    metrics, vs, models = aggregate(
                        members, [self.metrics(m, scenario) for m in members], ref
                    )
                    rows.append(Row(group, scenario, metrics, vs, models))
        return rows

    def _cells(self, row: Row) -> list[str]:
        cells = [row.scenario, row.policy]
        for key, _, _ in COLUMNS:
            m = row.metrics[key]
            # Wilson's interval is lopsided near 0 and 1: show the count; files carry [lo, hi].
            if key == "crash_rate":
                cells.append(f"{round(m.mean * m.n)}/{m.n}")
            else:
                cells.append("—" if m.n == 0 else f"{m:.2f}")
        if self.reference is not None:
            vs = row.vs_reference
            cells.append("" if vs is None else "—" if vs.n == 0 else f"{vs:+.1f}")
        if self.groups:
            across = row.models
            cells.append("" if across is None else _spread_cell(across.e_a, across.e_a_range, ".2f"))
            if self.reference is not None:
                vs_cell = (
                    ""
                    if across is None or across.vs_reference is None or across.vs_range is None
                    else _spread_cell(across.vs_reference, across.vs_range, "+.1f")
                )
                cells.append(vs_cell)
        return cells

    def _headers(self) -> list[str]:
        headers = ["scenario", "policy"] + [f"{h} [{u}]" if u != "-" else h for _, h, u in COLUMNS]
        if self.reference is not None:
            headers.append(f"E_a vs {self.reference} [%]")
        if self.groups:
            headers.append("E_a across models [cm]")
            if self.reference is not None:
                headers.append(f"E_a vs {self.reference} across models [%]")
        return headers

    def table(self) -> str:
        """The table as aligned text: mean ± half-width of the 95 % interval."""
        note = (
            f"({len(self.seeds)} seeds each; ± is the 95 % interval; errors over the flights that did not "
            "crash, after the warm-up; crashes: crashed/flown)"
        )
        if self.groups:
            note += (
                "\n(an aggregate of several models: its columns are across the evaluation seeds of the "
                "per-seed mean over the models; 'across models' is across the models' own means, "
                "with the lowest and highest model in parentheses)"
            )
        return _aligned([self._headers()] + [self._cells(r) for r in self.rows()], note)

    def markdown(self) -> str:
        """The table in Markdown, for docs."""

        def row(cells: list[str]) -> str:
            return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"

        headers = self._headers()
        lines = [row(headers), "|" + "---|" * len(headers)]
        lines += [row(self._cells(r)) for r in self.rows()]
        return "\n".join(lines) + "\n"

    def to_csv(self, path: str | Path) -> None:
        """One row per policy and scenario; each metric as ``_mean``, ``_lo``, ``_hi``."""
        with Path(path).open("w", newline="") as f:
            w = csv.writer(f)
            head = ["scenario", "policy", "seeds"]
            for key, _, _ in (*COLUMNS, ("e_a_vs_reference_pct", "", "")):
                head += [f"{key}_mean", f"{key}_lo", f"{key}_hi"]
            if self.groups:
                head.append("models")
                for key in ("e_a_models", "e_a_vs_reference_pct_models"):
                    head += [f"{key}_{s}" for s in ("mean", "lo", "hi", "min", "max")]
            w.writerow(head)
            for r in self.rows():
                cells: list[Any] = [r.scenario, r.policy, len(self.seeds)]
                for key, _, _ in COLUMNS:
                    i = r.metrics[key]
                    cells += [_cell(i.mean), _cell(i.lo), _cell(i.hi)]
                v = r.vs_reference
                cells += ["", "", ""] if v is None else [_cell(v.mean), _cell(v.lo), _cell(v.hi)]
                if self.groups:
                    m = r.models
                    cells.append("" if m is None else len(m.members))
                    spreads: list[tuple[Interval | None, tuple[float, float] | None]] = (
                        [(None, None), (None, None)]
                        if m is None
                        else [(m.e_a, m.e_a_range), (m.vs_reference, m.vs_range)]
                    )
                    for iv, rng in spreads:
                        if iv is None or rng is None:
                            cells += [""] * 5
                        else:
                            cells += [
                                _cell(iv.mean),
                                _cell(iv.lo),
                                _cell(iv.hi),
                                _cell(rng[0]),
                                _cell(rng[1]),
                            ]
                w.writerow(cells)

    def to_dict(self) -> dict[str, Any]:
        return {
            "seeds": self.seeds,
            "reference": self.reference,
            "groups": {g: list(ms) for g, ms in self.groups.items()},
            "units": {key: unit for key, _, unit in COLUMNS},
            "rows": [
                {
                    "policy": r.policy,
                    "scenario": r.scenario,
                    **{k: _json(asdict(v)) for k, v in r.metrics.items()},
                    "e_a_vs_reference_pct": None if r.vs_reference is None else _json(asdict(r.vs_reference)),
                    "models": None if r.models is None else _models_json(r.models),
                }
                for r in self.rows()
            ],
            "flights": [
                {"policy": f.policy, "scenario": f.scenario, "seed": f.seed, "crash": f.crash}
                | _json(asdict(FlightMetrics.of(f)))
                for f in self.flights
            ],
        }

    def to_json(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")

    def by_speed(self, edges: Sequence[float]) -> str:
        """E_a (cm) per reference-speed bin, pooled over the seeds, as a table: where along a
        speed ramp (P Fig. 6-7) each policy wins. Bins are [edges[i], edges[i+1])."""
        if len(edges) < 2 or any(b <= a for a, b in itertools.pairwise(edges)):
            raise ValueError(f"speed bins {list(edges)}: need at least two increasing edges")
        bins = list(itertools.pairwise(edges))
        headers = ["scenario", "policy"] + [f"{lo:g}-{hi:g} m/s" for lo, hi in bins]
        lines = [headers]
        for scenario in self.scenarios:
            for policy in self.policies:
                # The measured steps of the flights that did not crash, as E_a.
                flights = [
                    f for f in self.flights if f.policy == policy and f.scenario == scenario and f.crash == 0
                ]
                speed = np.concatenate(
                    [f.ref_speed[f.warmup :] for f in flights] or [np.zeros(0, np.float32)]
                )
                e = (
                    np.concatenate([f.e_p[f.warmup :] for f in flights] or [np.zeros(0, np.float32)]).astype(
                        np.float64
                    )
                    * 100.0
                )
                cells = [scenario, policy]
                for lo, hi in bins:
                    inside = (speed >= lo) & (speed < hi)
                    cells.append(f"{np.sqrt((e[inside] ** 2).mean()):.2f}" if inside.any() else "-")
                lines.append(cells)
        return _aligned(lines, "(E_a in cm by reference speed, all seeds pooled)")

    def plot(self, path: str | Path, seed: int | None = None) -> None:
        """|E_p| over time per policy, the reference speed overlaid (P Fig. 6-7), one panel per
        scenario, for ``seed`` (the first by default)."""
        from quadzen.compare.plot import plot_errors

        plot_errors(self, Path(path), self.seeds[0] if seed is None else seed)


def _aligned(lines: list[list[str]], note: str) -> str:
    """Rows as left-aligned text columns, a rule under the header, and a closing note."""
    widths = [max(len(line[i]) for line in lines) for i in range(len(lines[0]))]
    out = ["  ".join(c.ljust(w) for c, w in zip(line, widths, strict=True)).rstrip() for line in lines]
    out.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(out) + "\n" + note + "\n"


def _spread_cell(iv: Interval, rng: tuple[float, float], spec: str) -> str:
    """``mean ± half (lowest to highest)`` of a spread across models."""
    if iv.n == 0:
        return "—"
    return f"{iv:{spec}} ({rng[0]:{spec}} to {rng[1]:{spec}})"


def _models_json(m: AcrossModels) -> dict[str, Any]:
    return {
        "members": m.members,
        "e_a": _json(asdict(m.e_a)),
        "e_a_range": [None if np.isnan(x) else x for x in m.e_a_range],
        "e_a_vs_reference_pct": None if m.vs_reference is None else _json(asdict(m.vs_reference)),
        "e_a_vs_reference_pct_range": None
        if m.vs_range is None
        else [None if np.isnan(x) else x for x in m.vs_range],
    }


def _cell(x: float) -> float | str:
    """A CSV cell: empty where there is no value (no flight finished)."""
    return "" if np.isnan(x) else x


def _json(d: dict[str, Any]) -> dict[str, Any]:
    """NaN (no value: a crashed flight's E_a) as JSON null; JSON has no NaN."""
    return {k: None if isinstance(v, float) and np.isnan(v) else v for k, v in d.items()}
