"""Server error codes map to typed exceptions that carry the server's message."""

from __future__ import annotations

import pytest

from quadzen import errors


@pytest.mark.parametrize(
    ("code", "cls"),
    [
        (1, errors.MalformedRequest),
        (2, errors.VersionMismatch),
        (3, errors.UnknownHandle),
        (4, errors.BadAction),
        (5, errors.BadScenario),
        (6, errors.PayloadTooLarge),
        (7, errors.NeedsReset),
        (8, errors.LimitExceeded),
        (9, errors.InternalServerError),
        (10, errors.BadReset),
    ],
)
def test_codes_map_to_exception_types(code: int, cls: type[errors.ServerError]) -> None:
    e = errors.from_code(code, "the message")
    assert type(e) is cls and e.code == code and str(e) == "the message"


def test_unknown_codes_still_carry_the_message() -> None:
    e = errors.from_code(999, "from a newer server")
    assert type(e) is errors.ServerError and e.code == 999 and e.message == "from a newer server"


def test_value_errors_are_catchable_as_value_error() -> None:
    assert isinstance(errors.from_code(4, "x"), ValueError)
    assert isinstance(errors.from_code(5, "x"), ValueError)
