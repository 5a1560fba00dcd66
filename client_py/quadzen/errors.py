"""Exceptions. Server errors carry the server's message and its stable code."""

from __future__ import annotations

from gymnasium.error import ClosedEnvironmentError

from quadzen.codes import ErrorCode


class QuadzenError(Exception):
    """Base of every quadzen error."""


class ServerUnavailable(QuadzenError):
    """No server answered at the endpoint within the timeout (not running, unreachable, or dead)."""

    #: Whether the query found no server to route to at all (it is gone), rather than no reply
    #: within the timeout (it may be only slow, or behind a slow link).
    no_route: bool = False


class AuthenticationFailed(ServerUnavailable):
    """The endpoint answers, but refused this client's session: wrong user/password, or a TLS
    certificate it does not accept."""


class AccessDenied(ServerUnavailable):
    """The session is open and the server is alive, but its requests go unanswered: an
    access-control rule on the server (or a router) denies this client's queries."""


class ServerLost(ServerUnavailable):
    """A server went away while it held envs of an env (killed, restarted, or its link down
    past the timeout). ``server_id`` names it and ``env_indices`` the envs it held, as indices
    of the (vector) env. Those envs are gone; on a vector env spread over several servers the
    other servers' envs are closed too, and the env takes no further calls."""

    def __init__(self, message: str, server_id: str = "", env_indices: range = range(0)) -> None:
        super().__init__(message)
        self.server_id = server_id
        self.env_indices = env_indices


class EnvClosed(QuadzenError, ClosedEnvironmentError):
    """A call on an env (or vector env) after its ``close()``: make a new one. Also
    gymnasium's ``ClosedEnvironmentError``, which its own vector envs raise."""


class ForeignReply(QuadzenError):
    """A reply came from a Zenoh participant other than the server met at ``hello``: a
    restarted server (reconnect) or someone answering in its place."""


class ServerBuildMismatch(QuadzenError):
    """The server on the default local endpoint is of another build than the binary this
    client would start (a stale server after a rebuild, or another checkout's): refused rather
    than silently used. The message names its process and how to stop it."""


class ViewerStartFailed(QuadzenError, RuntimeError):
    """The local rerun viewer for ``render_mode="human"`` could not be started; the message
    names its log."""


class InvalidArgument(QuadzenError, ValueError):
    """A client-side argument is out of its range; the message names it."""


class InvalidArgumentType(QuadzenError, TypeError):
    """A client-side argument has the wrong type; the message names it."""


class ServerError(QuadzenError):
    """The server refused a request; ``code`` is the protocol's stable error code."""

    code: int = 0
    name = "server_error"

    def __init__(self, message: str, code: int | None = None) -> None:
        super().__init__(message)
        self.message = message
        if code is not None:
            self.code = code


class MalformedRequest(ServerError):
    code, name = ErrorCode.MALFORMED, "malformed"


class VersionMismatch(ServerError):
    code, name = ErrorCode.VERSION_MISMATCH, "version_mismatch"


class UnknownHandle(ServerError):
    code, name = ErrorCode.UNKNOWN_HANDLE, "unknown_handle"


class BadAction(ServerError, ValueError):
    code, name = ErrorCode.BAD_ACTION, "bad_action"


class BadScenario(ServerError, ValueError):
    code, name = ErrorCode.BAD_SCENARIO, "bad_scenario"


class PayloadTooLarge(ServerError):
    code, name = ErrorCode.TOO_LARGE, "too_large"


class NeedsReset(ServerError):
    code, name = ErrorCode.NEEDS_RESET, "needs_reset"


class LimitExceeded(ServerError):
    code, name = ErrorCode.LIMIT, "limit"


class InternalServerError(ServerError):
    code, name = ErrorCode.INTERNAL, "internal"


class BadReset(ServerError, ValueError):
    code, name = ErrorCode.BAD_RESET, "bad_reset"


class ServerBusy(ServerError):
    """The server has as many requests in flight as it allows; retry shortly."""

    code, name = ErrorCode.BUSY, "busy"


class Forbidden(ServerError):
    """The server's policy does not allow what was asked (e.g. a viewer sink from the network)."""

    code, name = ErrorCode.FORBIDDEN, "forbidden"


_BY_CODE: dict[int, type[ServerError]] = {
    cls.code: cls
    for cls in (
        MalformedRequest,
        VersionMismatch,
        UnknownHandle,
        BadAction,
        BadScenario,
        PayloadTooLarge,
        NeedsReset,
        LimitExceeded,
        InternalServerError,
        BadReset,
        ServerBusy,
        Forbidden,
    )
}


def from_code(code: int, message: str) -> ServerError:
    """The exception for a server error code (``ServerError`` for codes this client predates)."""
    return _BY_CODE.get(code, ServerError)(message, code)


class ScenarioWarning(UserWarning):
    """The scenario is legal but will not fly as asked (a believed mass that cannot hover, a
    reference beyond the rotors): the server's make reply says why, naming the key and its value
    (``docs/scenarios.md#what-cannot-fly``). The envs are made regardless."""
