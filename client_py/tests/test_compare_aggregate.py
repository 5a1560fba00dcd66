"""Several models of one policy aggregated into one row, on hand-made flights with known
errors: the spread across evaluation seeds and across models, crashes, files."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from quadzen.compare import Comparison, FlightLog
from quadzen.compare.policies import PolicyError, resolve_all


def flight(policy: str, seed: int, e: float, crash: int = 0, rate: float = 5.0) -> FlightLog:
    """A flight of constant |E_p| = e (m), so that its E_a is 100 e cm."""
    command = np.zeros((4, 4), np.float32)
    command[:, 0] = 9.81
    command[:, 3] = rate
    return FlightLog(
        policy=policy,
        scenario="s",
        seed=seed,
        t=np.arange(1, 5, dtype=np.float32) * 0.02,
        e_p=np.full(4, e, np.float32),
        command=command,
        ref_speed=np.ones(4, np.float32),
        crash=crash,
    )


# E_a in cm: the tuned baseline 4 and 2 on seeds 0 and 1; model 0 halves it (2, 1), model 1
# takes a quarter off (3, 1.5).
TUNED = {0: 0.04, 1: 0.02}
MODELS = {"res.0": {0: 0.02, 1: 0.01}, "res.1": {0: 0.03, 1: 0.015}}


def comparison(crash_model_1_seed_1: bool = False) -> Comparison:
    flights = [flight("tuned", s, e) for s, e in TUNED.items()]
    for name, errors in MODELS.items():
        for s, e in errors.items():
            crashed = crash_model_1_seed_1 and name == "res.1" and s == 1
            flights.append(
                flight(name, s, e, crash=3 if crashed else 0, rate=4.0 if name == "res.0" else 6.0)
            )
    return Comparison(flights, [0, 1], "tuned", {"res": ["res.0", "res.1"]})


def test_each_model_has_its_row_and_the_aggregate_follows_them() -> None:
    rows = comparison().rows()
    assert [r.policy for r in rows] == ["tuned", "res.0", "res.1", "res"]
    by = {r.policy: r for r in rows}
    assert by["res.0"].models is None and by["res.0"].vs_reference is not None
    assert by["res.0"].vs_reference.mean == pytest.approx(-50.0)
    assert by["res.1"].vs_reference is not None and by["res.1"].vs_reference.mean == pytest.approx(-25.0)


def test_the_aggregate_is_across_seeds_of_the_model_mean_and_across_models_of_their_means() -> None:
    agg = {r.policy: r for r in comparison().rows()}["res"]
    # Across evaluation seeds: per seed the mean over the models, (2 + 3) / 2 and (1 + 1.5) / 2.
    e_a = agg.metrics["e_a"]
    assert e_a.n == 2 and e_a.mean == pytest.approx((2.5 + 1.25) / 2, rel=1e-6)
    half = 12.7062 * np.std([2.5, 1.25], ddof=1) / math.sqrt(2)
    assert e_a.hi - e_a.mean == pytest.approx(half, rel=1e-5)
    assert agg.vs_reference is not None and agg.vs_reference.mean == pytest.approx(-37.5)
    # Both seeds give -37.5 %: no spread across evaluation seeds ...
    assert agg.vs_reference.hi - agg.vs_reference.lo == pytest.approx(0.0, abs=1e-9)
    # ... but the models differ: -50 and -25 %, so the spread across models is wide.
    m = agg.models
    assert m is not None and m.members == ["res.0", "res.1"]
    assert m.vs_reference is not None and m.vs_range is not None
    assert m.vs_reference.mean == pytest.approx(-37.5) and m.vs_reference.n == 2
    # Student's t with one degree of freedom over -50 and -25 (std 12.5 sqrt 2).
    assert m.vs_reference.hi - m.vs_reference.mean == pytest.approx(12.7062 * 12.5)
    assert m.vs_range == pytest.approx((-50.0, -25.0))
    assert m.e_a.mean == pytest.approx(1.875, rel=1e-6)
    assert m.e_a_range == pytest.approx((1.5, 2.25), rel=1e-6)
    # Effort is averaged over the models too.
    assert agg.metrics["effort_rates"].mean == pytest.approx(5.0, rel=1e-6)
    assert agg.metrics["crash_rate"].mean == 0.0 and agg.metrics["crash_rate"].n == 4


def test_a_crash_counts_in_the_pooled_rate_and_leaves_that_flight_out_of_the_errors() -> None:
    agg = {r.policy: r for r in comparison(crash_model_1_seed_1=True).rows()}["res"]
    assert agg.metrics["crash_rate"].mean == pytest.approx(0.25) and agg.metrics["crash_rate"].n == 4
    # Seed 1 keeps model 0 alone (1 cm); model 1's mean is seed 0's (3 cm).
    assert agg.metrics["e_a"].mean == pytest.approx((2.5 + 1.0) / 2, rel=1e-6)
    assert agg.models is not None and agg.models.e_a_range == pytest.approx((1.5, 3.0), rel=1e-6)
    assert "1/4" in comparison(crash_model_1_seed_1=True).table()


def test_the_table_and_files_carry_both_spreads(tmp_path: Path) -> None:
    c = comparison()
    table = c.table()
    assert "E_a across models [cm]" in table and "E_a vs tuned across models [%]" in table
    assert "-37.5 ± 158.8 (-50.0 to -25.0)" in table
    assert "across the evaluation seeds" in table
    assert "E_a vs tuned across models [%]" in c.markdown()
    c.to_csv(tmp_path / "c.csv")
    with (tmp_path / "c.csv").open() as f:
        rows = {r["policy"]: r for r in csv.DictReader(f)}
    assert rows["res"]["models"] == "2" and rows["res.0"]["models"] == ""
    assert float(rows["res"]["e_a_vs_reference_pct_models_min"]) == pytest.approx(-50.0)
    assert float(rows["res"]["e_a_models_max"]) == pytest.approx(2.25, rel=1e-6)
    c.to_json(tmp_path / "c.json")
    data = json.loads((tmp_path / "c.json").read_text())
    assert data["groups"] == {"res": ["res.0", "res.1"]}
    agg = next(r for r in data["rows"] if r["policy"] == "res")
    assert agg["models"]["e_a_vs_reference_pct_range"] == pytest.approx([-50.0, -25.0])
    assert next(r for r in data["rows"] if r["policy"] == "tuned")["models"] is None


def test_a_comparison_without_groups_keeps_its_columns() -> None:
    plain = Comparison([flight("tuned", 0, 0.04), flight("x", 0, 0.02)], [0], "tuned")
    assert "across models" not in plain.table()


def test_tuned_tables_and_model_lists_resolve(tmp_path: Path) -> None:
    toml = tmp_path / "controller.toml"
    toml.write_text("[controller]\ngains = { kp_xy = 30.0, kd_xy = 7.0 }\n")
    (p,) = resolve_all(f"tuned={toml}")
    assert (p.name, p.action_mode, p.act, p.group) == ("tuned", "none", None, None)
    assert p.overrides == {"controller": {"gains": {"kp_xy": 30.0, "kd_xy": 7.0}}}
    (bare,) = resolve_all(str(toml))
    assert bare.name == "controller"
    (tmp_path / "empty.toml").write_text("[plant]\nlatency = 0.02\n")
    with pytest.raises(PolicyError, match=r"no \[controller\] table"):
        resolve_all(f"x={tmp_path / 'empty.toml'}")
    (tmp_path / "bad.toml").write_text("[controller\n")
    with pytest.raises(PolicyError, match="not TOML"):
        resolve_all(f"x={tmp_path / 'bad.toml'}")
    with pytest.raises(PolicyError, match="no such file"):
        resolve_all(f"x={tmp_path / 'missing.zip'},{tmp_path / 'other.zip'}")
    with pytest.raises(PolicyError, match="empty model path"):
        resolve_all(f"x={toml},")
    # Two tables as two models of one policy: named name.i and grouped.
    both = resolve_all(f"pair={toml},{toml}")
    assert [(q.name, q.group) for q in both] == [("pair.0", "pair"), ("pair.1", "pair")]
