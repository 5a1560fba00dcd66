"""The comparison's report on hand-made flights: metrics, table, files and speed bins."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from quadzen.compare import Comparison, FlightLog
from quadzen.compare.metrics import FlightMetrics


def flight(
    policy: str, seed: int, e_p: list[float], speed: list[float], crash: int = 0, warmup: int = 0
) -> FlightLog:
    n = len(e_p)
    command = np.zeros((n, 4), np.float32)
    command[:, 0] = 9.81 + 1.0  # c_cmd - g = 1
    command[:, 1:] = [0.0, 3.0, 4.0]  # |w_cmd| = 5
    return FlightLog(
        policy=policy,
        scenario="s",
        seed=seed,
        t=np.arange(1, n + 1, dtype=np.float32) * 0.02,
        e_p=np.asarray(e_p, np.float32),
        command=command,
        ref_speed=np.asarray(speed, np.float32),
        crash=crash,
        warmup=warmup,
    )


@pytest.fixture
def comparison() -> Comparison:
    flights = [
        flight("drag-aware", 0, [0.03, 0.04], [0.5, 1.5]),
        flight("drag-aware", 1, [0.06, 0.08], [0.5, 1.5]),
        flight("mine", 0, [0.015, 0.02], [0.5, 1.5]),
        flight("mine", 1, [0.03, 0.04], [0.5, 1.5], crash=3),
    ]
    return Comparison(flights, [0, 1], "drag-aware")


def test_flight_metrics_follow_p_39_and_table_i() -> None:
    m = FlightMetrics.of(flight("p", 0, [0.03, 0.04], [1.0, 1.0]))
    assert m.e_a == pytest.approx(100 * math.sqrt((0.03**2 + 0.04**2) / 2), rel=1e-6)  # P (39), cm
    assert m.e_max == pytest.approx(4.0, rel=1e-6)
    assert m.e_std == pytest.approx(0.5, rel=1e-5)
    assert (m.effort_rates, m.effort_thrust) == pytest.approx((5.0, 1.0), rel=1e-6)
    assert not m.crashed


def test_e_a_leaves_the_warm_up_out_as_eval_does() -> None:
    m = FlightMetrics.of(flight("p", 0, [0.9, 0.03, 0.04], [1.0, 1.0, 1.0], warmup=1))
    assert m.e_a == pytest.approx(100 * math.sqrt((0.03**2 + 0.04**2) / 2), rel=1e-6)
    assert m.e_max == pytest.approx(4.0, rel=1e-6)
    # The effort counts every step flown.
    assert m.effort_rates == pytest.approx(5.0, rel=1e-6)


def test_a_crashed_flight_has_no_error_and_never_ranks_first(comparison: Comparison, tmp_path: Path) -> None:
    crashed = FlightMetrics.of(flight("p", 0, [0.001], [1.0], crash=3))
    assert crashed.crashed and all(math.isnan(x) for x in (crashed.e_a, crashed.e_max, crashed.e_std))
    # Crashed in its warm-up: nothing measured, nothing scored.
    early = FlightMetrics.of(flight("p", 0, [0.001, 0.001], [1.0, 1.0], warmup=5))
    assert math.isnan(early.e_a)
    rows = {r.policy: r for r in comparison.rows()}
    # "mine" crashed on seed 1: its E_a is seed 0's alone, and the pairing skips seed 1.
    assert rows["mine"].metrics["e_a"].n == 1 and rows["mine"].vs_reference is not None
    assert rows["mine"].vs_reference.n == 1
    all_crashed = Comparison([flight("x", 0, [0.01], [1.0], crash=1)], [0], None)
    assert "—" in all_crashed.table()
    all_crashed.to_json(tmp_path / "c.json")
    text = (tmp_path / "c.json").read_text()
    assert "NaN" not in text and json.loads(text)["flights"][0]["e_a"] is None


def test_rows_pair_seeds_against_the_reference(comparison: Comparison) -> None:
    rows = {r.policy: r for r in comparison.rows()}
    assert rows["drag-aware"].vs_reference is None
    vs = rows["mine"].vs_reference
    assert vs is not None and vs.mean == pytest.approx(-50.0) and vs.lo == pytest.approx(-50.0)
    assert rows["mine"].metrics["crash_rate"].mean == 0.5
    assert rows["drag-aware"].metrics["e_a"].n == 2


def test_table_markdown_and_files(comparison: Comparison, tmp_path: Path) -> None:
    table = comparison.table()
    assert "E_a vs drag-aware [%]" in table and "1/2" in table and "-50.0 ± 0.0" in table
    assert "max \\|E_p\\| [cm]" in comparison.markdown()
    comparison.to_csv(tmp_path / "c.csv")
    with (tmp_path / "c.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["policy"] for r in rows] == ["drag-aware", "mine"]
    assert float(rows[1]["e_a_vs_reference_pct_mean"]) == pytest.approx(-50.0)
    comparison.to_json(tmp_path / "c.json")
    data = json.loads((tmp_path / "c.json").read_text())
    assert data["seeds"] == [0, 1] and len(data["flights"]) == 4 and data["flights"][3]["crash"] == 3
    comparison.plot(tmp_path / "c.png")
    assert (tmp_path / "c.png").read_bytes()[:4] == b"\x89PNG"


def test_speed_bins_pool_the_seeds(comparison: Comparison) -> None:
    text = comparison.by_speed([0.0, 1.0, 2.0, 3.0])
    line = next(row for row in text.splitlines() if row.startswith("s ") and "drag-aware" in row)
    slow = 100 * math.sqrt((0.03**2 + 0.06**2) / 2)
    fast = 100 * math.sqrt((0.04**2 + 0.08**2) / 2)
    assert line.split()[2:] == [f"{slow:.2f}", f"{fast:.2f}", "-"]
    # The crashed flight (mine, seed 1) is left out, as from E_a.
    line = next(row for row in text.splitlines() if row.startswith("s ") and "mine" in row)
    assert line.split()[2:] == ["1.50", "2.00", "-"]
    with pytest.raises(ValueError, match="increasing"):
        comparison.by_speed([1.0, 1.0])
