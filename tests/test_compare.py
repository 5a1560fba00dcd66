"""quadzen.compare and the training example against the real server: the smoke run of
issue 6, the zero residual against the baseline, and bad policies."""

from __future__ import annotations

import csv
import importlib.util
import sys
import zipfile
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

import quadzen
from quadzen.compare import PolicyError, compare, from_sb3
from quadzen.compare.__main__ import main as compare_main

EXAMPLE = Path(__file__).resolve().parents[1] / "client_py" / "examples" / "train_residual.py"


def train_example() -> ModuleType:
    spec = importlib.util.spec_from_file_location("train_residual", EXAMPLE)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["train_residual"] = module
    spec.loader.exec_module(module)
    return module


def test_smoke_train_then_compare_writes_table_csv_json_and_plot(
    conn: quadzen.Connection, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    model = train_example().train(2048, 0, 4, tmp_path / "run", connection=conn)
    assert model.is_file() and (tmp_path / "run" / "vecnormalize.pkl").is_file()
    assert (tmp_path / "run" / "config.json").is_file()

    policies = ["no-drag", "drag-aware", f"residual={model}"]
    result = compare(policies, ["train_random"], [3, 4], connection=conn)
    assert result.policies == ["no-drag", "drag-aware", "residual"]
    rows = result.rows()
    assert len(rows) == 3 and all(r.metrics["e_a"].n == 2 for r in rows)
    by = {r.policy: r for r in rows}
    # Drag compensation helps on the training plant (docs/results.md); a seed-paired column
    # compares with it.
    assert by["drag-aware"].metrics["e_a"].mean < by["no-drag"].metrics["e_a"].mean
    assert by["drag-aware"].vs_reference is None and by["no-drag"].vs_reference is not None
    table = result.table()
    assert "E_a [cm]" in table and "residual" in table

    out = tmp_path / "out"
    args = ["--policy", "drag-aware", "--policy", f"residual={model}", "--seeds", "3,4", "--out", str(out)]
    assert compare_main([*args, "--endpoint", conn.endpoint, "--server-id", conn.server_id]) == 0
    printed = capsys.readouterr().out
    assert "E_a vs drag-aware [%]" in printed and "residual" in printed
    with (out / "compare.csv").open() as f:
        table_rows = list(csv.DictReader(f))
    assert [r["policy"] for r in table_rows] == ["drag-aware", "residual"]
    # The same seeds fly the same flights: the CLI's numbers are the API's.
    assert float(table_rows[0]["e_a_mean"]) == by["drag-aware"].metrics["e_a"].mean
    assert (out / "compare.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "compare.json").is_file() and (out / "compare.md").read_text().startswith("| scenario")


def zero(obs: np.ndarray) -> np.ndarray:
    return np.zeros((obs.shape[0], 4), np.float32)


def test_zero_residual_flies_exactly_the_drag_aware_baseline(conn: quadzen.Connection) -> None:
    scenarios = ["circle_gusts", "train_random"]
    result = compare(["drag-aware", ("zero", zero)], scenarios, [0, 1], connection=conn)
    for scenario in result.scenarios:
        base, residual = (result.metrics(p, scenario) for p in ("drag-aware", "zero"))
        assert base == residual
    flights = {(f.policy, f.scenario, f.seed): f for f in result.flights}
    for (policy, scenario, seed), f in flights.items():
        if policy == "zero":
            b = flights[("drag-aware", scenario, seed)]
            assert np.array_equal(f.e_p, b.e_p) and np.array_equal(f.command, b.command)


def test_bad_policy_file_is_named(
    conn: quadzen.Connection, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bogus = tmp_path / "model.zip"
    with zipfile.ZipFile(bogus, "w") as z:
        z.writestr("data", "{}")
    with pytest.raises(PolicyError, match=r"model.zip: stable-baselines3 could not load it"):
        from_sb3(bogus)
    code = compare_main(["--policy", str(tmp_path / "nope.zip"), "--endpoint", conn.endpoint])
    assert code == 2
    assert "nope.zip: no such file" in capsys.readouterr().err


def test_wrong_action_shape_is_named_and_the_server_serves_on(conn: quadzen.Connection) -> None:
    def three(obs: np.ndarray) -> np.ndarray:
        return np.zeros((obs.shape[0], 3), np.float32)

    expected = r"'three' returned actions of shape \(2, 3\) for 2 envs; expected \(2, 4\)"
    with pytest.raises(PolicyError, match=expected):
        compare([("three", three)], ["circle"], [0, 1], connection=conn)
    after = compare(["drag-aware"], ["hover"], [0], connection=conn)
    assert after.rows()[0].metrics["crash_rate"].mean == 0.0


def test_rerun_recording_holds_every_policy_as_a_run(conn: quadzen.Connection, tmp_path: Path) -> None:
    import rerun.experimental as rx

    rrd = tmp_path / "flights.rrd"
    result = compare(["no-drag", ("zero", zero)], ["circle"], [0, 1], connection=conn, rerun=rrd)
    recordings = rx.RrdReader(rrd).recordings()
    assert len(recordings) == 1
    rows: dict[str, int] = {}
    for chunk in rx.RrdReader(rrd).store().stream():
        path = str(chunk.entity_path)
        rows[path] = rows.get(path, 0) + chunk.num_rows
    steps = len(result.flights[0].t)
    # The first seed's flight of each policy: a pose per control step, the error plot from
    # the reset on (docs/viewer.md).
    for run in ("no-drag", "zero"):
        assert rows[f"/world/circle/{run}/vehicle"] == steps, run
        assert rows[f"/plots/circle/error/{run}/norm"] >= steps, run
    assert not any("/env0/" in p for p in rows)


def test_a_merged_recording_carries_the_servers_layout_of_every_scene(
    conn: quadzen.Connection, tmp_path: Path
) -> None:
    """The layout of several scenes comes from `quadzen blueprint`, merged in last."""
    import subprocess
    import sys

    rrd = tmp_path / "two.rrd"
    compare(["no-drag"], ["hover", "circle"], [0], connection=conn, rerun=rrd)
    rerun = Path(sys.executable).with_name("rerun")
    printed = subprocess.run([rerun, "rrd", "print", "-vvv", rrd], capture_output=True, text=True, check=True)
    # Each handle's blueprint shows its own scene; one blueprint (the merged layout) shows both.
    blueprints = printed.stdout.split("BlueprintActivationCommand")
    assert any("3D: hover" in b and "3D: circle" in b for b in blueprints), "no blueprint shows both scenes"


def test_a_tuned_table_flies_alone_and_a_model_list_aggregates(
    conn: quadzen.Connection, tmp_path: Path
) -> None:
    """A [controller] table with the default gains is the drag-aware baseline bit for bit, a
    stiffer one is not; two models of one policy get their rows and one aggregate."""
    same = tmp_path / "same.toml"
    same.write_text("[controller]\ngains = { kp_xy = 10.0, kd_xy = 4.0, kp_z = 15.0, kd_z = 6.0 }\n")
    stiff = tmp_path / "stiff.toml"
    stiff.write_text("[controller]\ngains = { kp_xy = 30.0, kd_xy = 6.0 }\n")
    policies = ["drag-aware", f"same={same}", f"stiff={stiff}", f"pair={same},{stiff}"]
    result = compare(policies, ["train_random"], [5, 6], connection=conn, reference="same")
    flights = {(f.policy, f.seed): f for f in result.flights}
    for seed in (5, 6):
        assert np.array_equal(flights[("same", seed)].e_p, flights[("drag-aware", seed)].e_p)
        assert not np.array_equal(flights[("stiff", seed)].e_p, flights[("drag-aware", seed)].e_p)
        # A model of a list flies as the same file alone.
        assert np.array_equal(flights[("pair.1", seed)].e_p, flights[("stiff", seed)].e_p)
    rows = {r.policy: r for r in result.rows()}
    assert list(rows) == ["drag-aware", "same", "stiff", "pair.0", "pair.1", "pair"]
    pair = rows["pair"]
    assert pair.models is not None and pair.models.members == ["pair.0", "pair.1"]
    stiff_vs, pair_vs = rows["stiff"].vs_reference, pair.vs_reference
    assert stiff_vs is not None and pair_vs is not None and pair.models.vs_range is not None
    # pair.0 is the reference itself (0 %), pair.1 is stiff: the aggregate is their mean.
    assert pair.models.vs_range == pytest.approx((min(0.0, stiff_vs.mean), max(0.0, stiff_vs.mean)))
    assert pair_vs.mean == pytest.approx(stiff_vs.mean / 2)
