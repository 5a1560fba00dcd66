"""The comparison's statistics and policy checks, without a server."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from quadzen.compare import PolicyError, from_callable, from_sb3
from quadzen.compare.__main__ import seed_list
from quadzen.compare.stats import mean_interval, rate_interval, t975


def test_t_quantiles_match_the_tables() -> None:
    # Student's t, two-sided 95 %: standard table values.
    table = [
        (1, 12.706),
        (5, 2.571),
        (10, 2.228),
        (11, 2.201),
        (20, 2.086),
        (30, 2.042),
        (40, 2.021),
        (120, 1.98),
    ]
    for df, t in table:
        assert t975(df) == pytest.approx(t, abs=5e-4)


def test_mean_interval_of_known_samples() -> None:
    i = mean_interval([1.0, 2.0, 3.0])
    half = 4.3027 * 1.0 / math.sqrt(3)
    assert (i.mean, i.lo, i.hi, i.n) == pytest.approx((2.0, 2.0 - half, 2.0 + half, 3))
    one = mean_interval([5.0])
    assert (one.lo, one.hi) == (5.0, 5.0)


def test_wilson_interval_of_no_events_is_not_empty() -> None:
    i = rate_interval([False] * 10)
    assert i.mean == 0.0 and i.lo == 0.0
    assert i.hi == pytest.approx(0.2775, abs=1e-4)  # Wilson's upper bound for 0 of 10


@given(st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=40))
def test_mean_interval_contains_the_mean(xs: list[float]) -> None:
    i = mean_interval(xs)
    assert i.lo <= i.mean + 1e-9 and i.mean <= i.hi + 1e-9


@given(st.lists(st.booleans(), min_size=1, max_size=60))
def test_rate_interval_stays_in_unit_range_around_the_rate(events: list[bool]) -> None:
    i = rate_interval(events)
    assert 0.0 <= i.lo <= i.mean + 1e-12 and i.mean <= i.hi + 1e-12 and i.hi <= 1.0


def test_seed_lists() -> None:
    assert seed_list("0-3,10") == [0, 1, 2, 3, 10]
    assert seed_list("7") == [7]


def test_wrong_action_shape_names_the_policy_and_the_shape() -> None:
    p = from_callable("three", lambda obs: np.zeros((obs.shape[0], 3)))
    expected = r"'three' returned actions of shape \(2, 3\) for 2 envs; expected \(2, 4\)"
    with pytest.raises(PolicyError, match=expected):
        p.actions(np.zeros((2, 35), np.float32))


def test_non_finite_action_is_refused() -> None:
    p = from_callable("nan", lambda obs: np.full((obs.shape[0], 4), np.nan))
    with pytest.raises(PolicyError, match="non-finite action for env 0"):
        p.actions(np.zeros((1, 35), np.float32))


def test_not_callable_is_refused() -> None:
    with pytest.raises(PolicyError, match="is not callable"):
        from_callable("x", 3)  # type: ignore[arg-type]


def test_missing_and_foreign_policy_files(tmp_path: Path) -> None:
    with pytest.raises(PolicyError, match="no such file"):
        from_sb3(tmp_path / "absent.zip")
    text = tmp_path / "model.zip"
    text.write_text("not a model")
    with pytest.raises(PolicyError, match="not a stable-baselines3 model"):
        from_sb3(text)


def test_a_policy_name_rerun_cannot_use_is_refused_before_flying(tmp_path: Path) -> None:
    from quadzen.compare import compare

    zero = from_callable("my policy", lambda obs: np.zeros((obs.shape[0], 4)))
    with pytest.raises(PolicyError, match=r"\['my policy'\] cannot name rerun runs"):
        compare([zero], ["circle"], [0], rerun=tmp_path / "c.rrd", endpoint="tcp/127.0.0.1:9")
