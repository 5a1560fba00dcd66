"""The first hello of a link asks again while Zenoh ends it for want of a route (a fresh
session's declarations still on their way), and gives up at once when the id is wrong."""

from __future__ import annotations

import time
from types import SimpleNamespace
from typing import Any

import pytest

from quadzen import _server_link, _transport
from quadzen.errors import ServerUnavailable


def no_route() -> ServerUnavailable:
    e = ServerUnavailable("hello: no server to route to")
    e.no_route = True
    return e


def link(monkeypatch: pytest.MonkeyPatch, replies: list[Any], seen: set[str], timeout: float = 10.0) -> Any:
    """A ``ServerLink`` of server ``s`` whose hello gives ``replies`` in turn (an exception is
    raised), on a session that sees the servers ``seen``."""
    fake = object.__new__(_server_link.ServerLink)
    fake.conn = SimpleNamespace(timeout=timeout)
    fake.server_id = "s"
    fake.asked = 0

    def request(op: str, payload: bytes) -> bytes:
        assert op == "hello"
        reply = replies[min(fake.asked, len(replies) - 1)]
        fake.asked += 1
        if isinstance(reply, BaseException):
            raise reply
        return bytes(reply)

    fake.request = request
    monkeypatch.setattr(_transport, "_servers_seen", lambda session, timeout: seen)
    return fake


@pytest.mark.parametrize("seen", [set(), {"s"}, {"s", "other"}], ids=["nothing", "this", "this-and-another"])
def test_a_hello_without_a_route_is_asked_again_until_the_route_is_there(
    monkeypatch: pytest.MonkeyPatch, seen: set[str]
) -> None:
    fake = link(monkeypatch, [no_route(), no_route(), b"hello reply"], seen)
    assert fake._hello_once_routed(None) == b"hello reply"
    assert fake.asked == 3


def test_only_other_servers_visible_fails_at_once(monkeypatch: pytest.MonkeyPatch) -> None:
    fake = link(monkeypatch, [no_route(), b"never"], {"other"})
    with pytest.raises(ServerUnavailable):
        fake._hello_once_routed(None)
    assert fake.asked == 1


def test_a_timeout_is_not_asked_again(monkeypatch: pytest.MonkeyPatch) -> None:
    # No reply within the timeout is not the missing route: asking again would double the wait.
    fake = link(monkeypatch, [ServerUnavailable("no reply within 10 s"), b"never"], set())
    with pytest.raises(ServerUnavailable):
        fake._hello_once_routed(None)
    assert fake.asked == 1


def test_asking_again_stops_within_its_bound(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(_server_link, "_ROUTE_WAIT_S", 0.2)
    fake = link(monkeypatch, [no_route()], set())
    start = time.monotonic()
    with pytest.raises(ServerUnavailable) as caught:
        fake._hello_once_routed(None)
    assert caught.value.no_route
    assert 0.1 < time.monotonic() - start < 1.0
    assert 2 < fake.asked < 20
