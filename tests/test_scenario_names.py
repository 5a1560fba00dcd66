"""Scenario names holding NUL, newline, escape or bidirectional characters are refused, naming
the character, and never echoed raw (issue 29, item 6)."""

from __future__ import annotations

import pytest

import quadzen
from quadzen.env import TrackEnv

from conftest import Server

GOOD = """
name = "NAME"
[episode]
duration = 1.0
[trajectory]
kind = "circle"
radius = 1.8
speed = 4.0
"""


@pytest.mark.parametrize(
    ("name", "what"),
    [
        ("a\\u0000b", "U+0000 (NUL)"),
        ("a\\nb", "U+000A (newline)"),
        ("a\\u001b[2J", "U+001B (escape)"),
        ("x\\u202Ey", "U+202E"),
    ],
)
def test_inline_scenario_names_with_unprintable_characters_are_refused(
    server: Server, name: str, what: str
) -> None:
    conn = server.connect()
    try:
        with pytest.raises(quadzen.BadScenario) as caught:
            TrackEnv(GOOD.replace("NAME", name), connection=conn)
        message = str(caught.value)
        assert "key `name`" in message and what in message, message
        assert not any(c in message for c in "\0\x1b\u202e"), repr(message)
    finally:
        conn.close()


def test_a_builtin_name_with_an_escape_is_refused_without_echoing_it(server: Server) -> None:
    conn = server.connect()
    try:
        with pytest.raises(quadzen.BadScenario, match=r"U\+001B \(escape\)") as caught:
            TrackEnv("circle\x1b[2J", connection=conn)
        assert "\x1b" not in str(caught.value)
    finally:
        conn.close()
