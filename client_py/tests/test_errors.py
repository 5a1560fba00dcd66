"""Server error codes map to typed exceptions that carry the server's message."""

from __future__ import annotations

import pytest

from quadzen import errors
from quadzen.codes import ErrorCode


@pytest.mark.parametrize("code", list(ErrorCode), ids=lambda c: c.name.lower())
def test_every_code_of_the_protocol_has_its_own_exception(code: ErrorCode) -> None:
    e = errors.from_code(int(code), "the message")
    assert type(e) is not errors.ServerError, f"{code!r} has no exception class"
    assert e.code == code and e.name == code.name.lower() and str(e) == "the message"


def test_unknown_codes_still_carry_the_message() -> None:
    e = errors.from_code(999, "from a newer server")
    assert type(e) is errors.ServerError and e.code == 999 and e.message == "from a newer server"


def test_value_errors_are_catchable_as_value_error() -> None:
    for code in (ErrorCode.BAD_ACTION, ErrorCode.BAD_SCENARIO, ErrorCode.BAD_RESET):
        assert isinstance(errors.from_code(code, "x"), ValueError)
