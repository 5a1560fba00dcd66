"""Flights saved to .rrd from the CLI and from the Python env, read back with rerun-sdk's own
reader: the logged data matches the simulator's CSV log, the entity tree is the documented one,
named runs of several handles merge into one recording, and an unreachable viewer is a
message, not a failure."""

from __future__ import annotations

import csv
import os
import re
import subprocess
import sys
import uuid
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pytest
import rerun.experimental as rx

import quadzen
from quadzen.env import TrackEnv
from quadzen.vector import TrackVectorEnv

from conftest import BINARY

DOC = Path(__file__).resolve().parents[1] / "docs" / "viewer.md"


def read_rrd(path: Path) -> dict[str, list[pa.RecordBatch]]:
    """Non-static record batches by entity path."""
    out: dict[str, list[pa.RecordBatch]] = {}
    for chunk in rx.RrdReader(path).store().stream():
        out.setdefault(str(chunk.entity_path), []).append(chunk.to_record_batch())
    return out


def column(batches: list[pa.RecordBatch], suffix: str) -> np.ndarray[Any, Any]:
    """One component column over all chunks, rows in sim_time order."""
    rows: list[tuple[float, Any]] = []
    for b in batches:
        names = b.schema.names
        time_name = next((n for n in names if n.endswith("sim_time")), None)
        comp = next((n for n in names if n.endswith(suffix)), None)
        if time_name is None or comp is None:
            continue
        times = b.column(time_name).cast(pa.int64()).to_numpy(zero_copy_only=False)
        values = b.column(comp).to_pylist()
        rows.extend(zip(times.tolist(), values, strict=True))
    rows.sort(key=lambda r: r[0])
    return np.array([np.asarray(v, dtype=np.float64).reshape(-1) for _, v in rows])


def read_csv(path: Path) -> dict[str, np.ndarray[Any, Any]]:
    with path.open() as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def documented_patterns() -> list[str]:
    text = DOC.read_text()
    section = text.split("## Entity tree", 1)[1].split("##", 1)[0]
    return [line.split("`")[1] for line in section.splitlines() if line.startswith("| `")]


def pattern_regex(pattern: str, scene: str, run: str) -> re.Pattern[str]:
    """A documented entity pattern as a regex: `<scene>`, `<run>` filled in, `<k>` any number,
    `{a,b}` any of the options."""
    p = re.escape(pattern.replace("<scene>", scene).replace("<run>", run).lstrip("/"))
    p = p.replace(re.escape("<k>"), r"\d+")
    p = re.sub(r"\\\{([^}]*)\\\}", lambda m: "(" + m.group(1).replace(",", "|") + ")", p)
    return re.compile(f"/?{p}")


def test_cli_flight_saved_to_rrd_matches_its_csv_and_the_documented_tree(tmp_path: Path) -> None:
    rrd, log = tmp_path / "flight.rrd", tmp_path / "flight.csv"
    out = subprocess.run(
        [str(BINARY), "fly", "--scenario", "circle", "--csv", str(log), "--rerun", f"save={rrd}"],
        capture_output=True,
        timeout=120,
        check=True,
    )
    assert b"E_a" in out.stdout
    data, table = read_rrd(rrd), read_csv(log)
    vehicle = data["/world/circle/drag-aware/vehicle"]
    p = column(vehicle, "translation")
    assert p.shape == (len(table["t"]), 3)
    np.testing.assert_allclose(
        p, np.stack([table["px"], table["py"], table["pz"]], axis=1), rtol=0, atol=1e-5
    )
    e_p = column(data["/plots/circle/error/drag-aware/norm"], "scalars")[:, 0]
    np.testing.assert_allclose(e_p, table["e_p"], rtol=1e-12, atol=0)
    e_x = column(data["/plots/circle/error/drag-aware/x"], "scalars")[:, 0]
    np.testing.assert_allclose(e_x, table["px"] - table["px_ref"], rtol=1e-9, atol=1e-12)

    regexes = [pattern_regex(p, "circle", "drag-aware") for p in documented_patterns()]
    assert len(regexes) >= 15, "docs/viewer.md lists the entity tree"
    logged = [p for p in data if not p.startswith("/__")]
    for path in logged:
        assert any(r.fullmatch(path) for r in regexes), f"{path} is not documented"
    for r in regexes:
        assert any(r.fullmatch(path) for path in logged), f"documented {r.pattern} was not logged"


def test_python_env_saved_to_rrd_matches_the_cli_flight(conn: quadzen.Connection, tmp_path: Path) -> None:
    rrd, log = tmp_path / "env.rrd", tmp_path / "cli.csv"
    subprocess.run(
        [str(BINARY), "fly", "--scenario", "circle", "--csv", str(log)], capture_output=True, check=True
    )
    env = TrackEnv("circle", connection=conn, rerun=f"save={rrd}")
    env.reset(seed=0)
    steps = 200
    for _ in range(steps):
        env.step(np.zeros(4, np.float32))
    env.close()
    table = read_csv(log)
    data = read_rrd(rrd)
    p = column(data["/world/circle/env0/vehicle"], "translation")
    assert p.shape == (steps, 3)
    np.testing.assert_allclose(
        p, np.stack([table["px"], table["py"], table["pz"]], axis=1)[:steps], rtol=0, atol=1e-5
    )
    reward = column(data["/plots/circle/reward/env0/reward"], "scalars")[:, 0]
    assert np.all(reward < 0) and reward.shape == (steps,)


def test_cli_with_no_viewer_says_so_and_still_flies() -> None:
    out = subprocess.run(
        [str(BINARY), "fly", "--scenario", "hover", "--rerun", "connect=rerun+http://127.0.0.1:9/proxy"],
        capture_output=True,
        timeout=60,
        check=False,
    )
    assert out.returncode == 0, out.stderr.decode()
    assert b"no rerun viewer answers" in out.stderr
    assert b"E_a" in out.stdout


def test_cli_spawn_without_a_viewer_binary_says_so_and_still_flies() -> None:
    env = dict(os.environ, PATH="/usr/bin:/bin")
    out = subprocess.run(
        [str(BINARY), "fly", "--scenario", "hover", "--rerun", "spawn"],
        capture_output=True,
        timeout=60,
        check=False,
        env=env,
    )
    assert out.returncode == 0, out.stderr.decode()
    assert b"could not start a rerun viewer" in out.stderr
    assert b"E_a" in out.stdout


def test_python_env_with_no_viewer_warns_and_still_steps(conn: quadzen.Connection) -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = TrackEnv("hover", connection=conn, rerun="connect=rerun+http://127.0.0.1:9/proxy")
    assert any("no rerun viewer reachable" in str(w.message) for w in caught)
    env.reset(seed=0)
    _, _, term, _, _ = env.step(np.zeros(4, np.float32))
    assert not term
    env.close()


def test_cli_logging_rate_is_configurable(tmp_path: Path) -> None:
    rrd, log = tmp_path / "every5.rrd", tmp_path / "every5.csv"
    cmd = [str(BINARY), "fly", "--scenario", "hover", "--csv", str(log), "--rerun", f"save={rrd}"]
    subprocess.run([*cmd, "--rerun-every", "5"], capture_output=True, timeout=60, check=True)
    table = read_csv(log)
    p = column(read_rrd(rrd)["/world/hover/drag-aware/vehicle"], "translation")
    stride = np.stack([table["px"], table["py"], table["pz"]], axis=1)[::5]
    np.testing.assert_allclose(p, stride, rtol=0, atol=1e-5)


# The viewer CLI that rerun-sdk installs beside the interpreter.
RERUN_CLI = Path(sys.executable).parent / "rerun"


def fly_named(conn: quadzen.Connection, rrd: Path, run: str, recording_id: str, steps: int) -> None:
    envs = TrackVectorEnv(
        2, "circle", connection=conn, rerun=f"save={rrd}", view_run=run, recording_id=recording_id
    )
    envs.reset(seed=0)
    for _ in range(steps):
        envs.step(np.zeros((2, 4), np.float32))
    envs.close()


def test_named_runs_of_two_handles_merge_into_one_recording(conn: quadzen.Connection, tmp_path: Path) -> None:
    a, b, merged = tmp_path / "a.rrd", tmp_path / "b.rrd", tmp_path / "m.rrd"
    recording_id = f"compare-{uuid.uuid4()}"
    steps = 40
    fly_named(conn, a, "alpha", recording_id, steps)
    fly_named(conn, b, "beta", recording_id, steps)
    assert RERUN_CLI.is_file(), f"rerun-sdk's CLI is not at {RERUN_CLI}"
    with merged.open("wb") as out:
        subprocess.run([str(RERUN_CLI), "rrd", "merge", str(a), str(b)], stdout=out, timeout=120, check=True)

    recordings = rx.RrdReader(merged).recordings()
    assert [r.recording_id for r in recordings] == [recording_id]
    data = read_rrd(merged)
    for run in ("alpha", "beta"):
        p = column(data[f"/world/circle/{run}/vehicle"], "translation")
        assert p.shape == (steps, 3), run
    e_p = column(data["/plots/circle/error/alpha/norm"], "scalars")[:, 0]
    assert e_p.shape == (steps,) and np.all(np.isfinite(e_p))
    assert not any("/env0/" in path for path in data), "a named run replaces env<i>"


def test_an_invalid_view_run_is_refused_naming_it(conn: quadzen.Connection, tmp_path: Path) -> None:
    rrd = tmp_path / "never.rrd"
    with pytest.raises(quadzen.MalformedRequest, match="view_run") as err:
        TrackVectorEnv(2, "circle", connection=conn, rerun=f"save={rrd}", view_run="a/b")
    assert "A-Z, a-z, 0-9" in err.value.message
    assert not rrd.exists(), "refused before the recording was opened"
    # The server still serves.
    env = TrackEnv("circle", connection=conn)
    env.reset(seed=0)
    _, _, term, _, _ = env.step(np.zeros(4, np.float32))
    assert not term
    env.close()
