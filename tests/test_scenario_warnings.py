"""What cannot fly, end to end: the server refuses a start below the ground, and a scenario that is
legal but will not fly reaches the client as warnings in the make reply."""

from __future__ import annotations

import warnings

import pytest

import quadzen
from quadzen.env import TrackEnv
from quadzen.vector import TrackVectorEnv


def test_a_believed_mass_that_cannot_hover_is_warned_about_and_kept_on_the_env(
    conn: quadzen.Connection,
) -> None:
    with pytest.warns(quadzen.ScenarioWarning, match=r"`controller\.mass` = 0\.2: .*cannot hold its height"):
        env = TrackEnv("hover", connection=conn, overrides={"controller": {"mass": 0.2}})
    try:
        assert len(env.scenario_warnings) == 1
        assert env.scenario_warnings[0].startswith("`controller.mass` = 0.2: ")
        assert "0.61 kg" in env.scenario_warnings[0]
    finally:
        env.close()
    with pytest.warns(quadzen.ScenarioWarning, match=r"controller\.mass"):
        envs = TrackVectorEnv(2, "hover", connection=conn, overrides={"controller": {"mass": 0.2}})
    try:
        assert envs.scenario_warnings == [w for w in envs.scenario_warnings if "controller.mass" in w]
        assert len(envs.scenario_warnings) == 1
    finally:
        envs.close()


def test_a_scenario_that_can_fly_has_no_warnings(conn: quadzen.Connection) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error", quadzen.ScenarioWarning)
        env = TrackEnv("hover", connection=conn)
    try:
        assert env.scenario_warnings == []
    finally:
        env.close()


def test_a_start_below_the_ground_is_refused_naming_the_key(conn: quadzen.Connection) -> None:
    below = {"initial": {"position": [0.0, 0.0, -2.5]}, "crash": {"max_position_error": 3.0}}
    refusal = r"initial\.position\[2\]`( \(line \d+\))? = -2\.5: .*below crash\.ground_z = 0 m"
    with pytest.raises(quadzen.BadScenario, match=refusal):
        TrackEnv("hover", connection=conn, overrides=below)
