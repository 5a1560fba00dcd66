"""The protocol's codes as enums: autoreset modes, crash causes, cameras and error codes.

The server's protocol crate owns them; ``protocol.json`` (which it writes) lists them, and
``_wire`` checks these declarations against it on import, so a code cannot drift. ``info["crash"]``
is a ``Crash`` value: ``quadzen.Crash(info["crash"]).name``.
"""

from __future__ import annotations

from enum import IntEnum


class Autoreset(IntEnum):
    """How envs restart after an episode ends (gymnasium's ``AutoresetMode``)."""

    NEXT_STEP = 0
    SAME_STEP = 1
    DISABLED = 2


class Crash(IntEnum):
    """Why a flight ended early."""

    NONE = 0
    GROUND = 1
    OUT_OF_BOUNDS = 2
    POSITION_ERROR = 3
    DIVERGED = 4


class Camera(IntEnum):
    """The viewpoint of a rendered frame."""

    CHASE = 0
    FIXED = 1


class ErrorCode(IntEnum):
    """The server's stable error codes."""

    MALFORMED = 1
    VERSION_MISMATCH = 2
    UNKNOWN_HANDLE = 3
    BAD_ACTION = 4
    BAD_SCENARIO = 5
    TOO_LARGE = 6
    NEEDS_RESET = 7
    LIMIT = 8
    INTERNAL = 9
    BAD_RESET = 10
    BUSY = 11
    FORBIDDEN = 12


#: Every enum by the name the schema gives it.
ALL: dict[str, type[IntEnum]] = {
    "Autoreset": Autoreset,
    "Crash": Crash,
    "Camera": Camera,
    "ErrorCode": ErrorCode,
}
