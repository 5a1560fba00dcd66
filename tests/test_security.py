"""Sharing a server over a network with Zenoh's own layers (docs/security.md): mutual TLS,
user/password and access control, end to end with the real binary.

Each server runs on a config of docs/security/ with only its port and file paths changed, so
the documented configuration is the tested one. All traffic stays on 127.0.0.1."""

from __future__ import annotations

import json
import subprocess
import time
import uuid
import warnings
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import zenoh

import quadzen
from quadzen import _wire, security
from quadzen.env import TrackEnv

from conftest import BINARY, forged_batch_reply, free_port
from tls import ATTEMPTS, Authority, CertKey, connect_retrying, openssl_version

CONFIGS = Path(__file__).resolve().parents[1] / "docs" / "security"
#: What docs/security/*.json5 listen on; the tests swap in a free port.
DOC_PORT = "127.0.0.1:7447"
#: The dictionary path of the usrpwd configs.
DOC_USERS = "/etc/quadzen/users.txt"
#: The certificate paths of mtls.json5 and mtls-usrpwd-acl.json5.
DOC_SERVER_CERT, DOC_SERVER_KEY, DOC_CA = (
    "/etc/quadzen/tls/server.pem",
    "/etc/quadzen/tls/server.key",
    "/etc/quadzen/tls/ca.pem",
)
#: Everyone in the tests' dictionary. In usrpwd-acl-roles.json5 alice and bob are trainers,
#: carol a monitor, mallory in no role. bob plays the rogue: an authenticated user, even a
#: trainer, who declares a queryable on the server's keys.
PASSWORDS = {
    "alice": "alice-pw-7f3a",
    "bob": "bob-pw-91c2",
    "carol": "carol-pw-44d0",
    "mallory": "mallory-pw-0b5e",
}


# -- quadzen.security: the client-side builders ------------------------------------------------


def test_usrpwd_builds_the_nested_keys_and_refuses_what_no_dictionary_can_hold() -> None:
    assert security.usrpwd("alice", "pw") == {
        "transport": {"auth": {"usrpwd": {"user": "alice", "password": "pw"}}}
    }
    for user, password, named in [("a:b", "pw", "user"), ("", "pw", "user"), ("alice", " pw", "password")]:
        with pytest.raises(quadzen.InvalidArgument, match=named):
            security.usrpwd(user, password)
    with pytest.raises(quadzen.InvalidArgumentType, match="password"):
        security.usrpwd("alice", 1234)  # type: ignore[arg-type]


def test_tls_makes_paths_absolute_and_names_a_missing_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    for name in ("ca.pem", "me.pem", "me.key"):
        (tmp_path / name).write_text("-----BEGIN CERTIFICATE-----\n")
    monkeypatch.chdir(tmp_path)
    section = security.tls("ca.pem", certificate="me.pem", private_key=Path("me.key"))["transport"]["link"][
        "tls"
    ]
    assert section == {
        "root_ca_certificate": str(tmp_path.resolve() / "ca.pem"),
        "connect_certificate": str(tmp_path.resolve() / "me.pem"),
        "connect_private_key": str(tmp_path.resolve() / "me.key"),
        "enable_mtls": True,
        "verify_name_on_connect": True,
    }
    assert security.tls("ca.pem", verify_name=False)["transport"]["link"]["tls"] == {
        "root_ca_certificate": str(tmp_path.resolve() / "ca.pem"),
        "verify_name_on_connect": False,
    }
    with pytest.raises(quadzen.InvalidArgument, match=r"root_ca='nope.pem'.*no such file"):
        security.tls("nope.pem")
    with pytest.raises(quadzen.InvalidArgument, match=r"private_key='nope.key'"):
        security.tls("ca.pem", certificate="me.pem", private_key="nope.key")
    with pytest.raises(quadzen.InvalidArgument, match="needs private_key"):
        security.tls("ca.pem", certificate="me.pem")


def test_merge_is_deep_later_wins_and_leaves_its_inputs_alone() -> None:
    a = {"transport": {"auth": {"usrpwd": {"user": "a", "password": "1"}}}, "x": [1]}
    b = {
        "transport": {"auth": {"usrpwd": {"password": "2"}}, "link": {"tls": {"enable_mtls": True}}},
        "x": [2],
    }
    merged = security.merge(a, b)
    assert merged == {
        "transport": {
            "auth": {"usrpwd": {"user": "a", "password": "2"}},
            "link": {"tls": {"enable_mtls": True}},
        },
        "x": [2],
    }
    merged["transport"]["auth"]["usrpwd"]["user"] = "changed"
    assert a["transport"]["auth"]["usrpwd"]["user"] == "a"  # type: ignore[index]
    assert security.merge() == {}
    with pytest.raises(quadzen.InvalidArgumentType, match="argument 1"):
        security.merge(a, ["not", "a", "mapping"])  # type: ignore[arg-type]


# -- servers on the documented configs ----------------------------------------------------------


def render(name: str, directory: Path, replacements: Mapping[str, str]) -> Path:
    """docs/security/<name> with each ``old`` replaced by ``new``; every ``old`` must be in it,
    so the file and the test cannot drift apart unnoticed."""
    text = (CONFIGS / name).read_text()
    for old, new in replacements.items():
        assert old in text, f"docs/security/{name} no longer contains {old!r}: update tests/test_security.py"
        text = text.replace(old, new)
    out = directory / name
    out.write_text(text)
    return out


def flat(tree: Mapping[str, Any], prefix: str = "") -> Iterator[tuple[str, Any]]:
    for key, value in tree.items():
        if isinstance(value, Mapping):
            yield from flat(value, f"{prefix}{key}/")
        else:
            yield f"{prefix}{key}", value


def raw_session(endpoint: str, config: Mapping[str, Any] | None = None) -> Any:
    """A bare Zenoh client session with the same extra keys a quadzen client would get: what
    a rogue user with a few lines of Python has."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    for key, value in flat(config or {}):
        conf.insert_json5(key, json.dumps(value))
    return zenoh.open(conf)


@dataclass
class Served:
    endpoint: str
    server_id: str
    process: subprocess.Popen[bytes]
    log: Path

    def log_tail(self, lines: int = 15) -> str:
        return "\n".join(self.log.read_text(errors="replace").splitlines()[-lines:])

    def connect(
        self, config: Mapping[str, Any] | None, timeout: float = 5.0, attempts: int | None = None
    ) -> quadzen.Connection:
        """A connection; over TLS, one whose link Zenoh lost just after opening is tried again,
        ``attempts`` times in all (default `tls.ATTEMPTS`). A refused login or access is raised
        at once."""
        if attempts is None:
            attempts = ATTEMPTS if self.endpoint.startswith("tls/") else 1
        return connect_retrying(
            lambda: quadzen.connect(
                self.endpoint, server_id=self.server_id, timeout=timeout, zenoh_config=config
            ),
            self.server_id,
            attempts,
        )

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=10)


Launch = Callable[[Path, str, "Mapping[str, Any] | None"], Served]


@pytest.fixture
def launch(tmp_path: Path) -> Iterator[Launch]:
    """Starts ``quadzen serve --zenoh-config FILE`` and waits until a client with ``probe``
    (its zenoh_config) gets a hello; every server started is stopped at the end."""
    started: list[Served] = []

    def start(config: Path, endpoint: str, probe: Mapping[str, Any] | None) -> Served:
        assert BINARY and Path(BINARY).is_file(), f"no quadzen binary (QUADZEN_SERVER={BINARY!r})"
        server_id = f"sec-{uuid.uuid4().hex[:8]}"
        log = tmp_path / f"serve-{server_id}.log"
        for attempt in range(3):
            try:
                with log.open("wb") as out:
                    proc = subprocess.Popen(
                        [BINARY, "serve", "--zenoh-config", str(config), "--id", server_id],
                        stdin=subprocess.DEVNULL,
                        stdout=out,
                        stderr=out,
                    )
                break
            except OSError:  # the binary is being rebuilt
                if attempt == 2:
                    raise
                time.sleep(5)
        served = Served(endpoint, server_id, proc, log)
        started.append(served)
        deadline = time.monotonic() + 30
        while True:
            try:
                served.connect(probe, timeout=2, attempts=1).close()
                return served
            except quadzen.ServerUnavailable as e:
                if proc.poll() is not None or time.monotonic() > deadline:
                    served.stop()
                    raise AssertionError(
                        f"server on {config.name} did not answer ({e}); its log:\n{served.log_tail()}"
                    ) from None
                time.sleep(0.1)

    yield start
    for s in started:
        s.stop()


def flies(conn: quadzen.Connection, steps: int = 10) -> None:
    """An env made through ``conn`` resets and steps normally."""
    env = TrackEnv("circle", connection=conn)
    try:
        obs, _ = env.reset(seed=0)
        for _ in range(steps):
            obs, _, term, _, info = env.step(np.zeros(4, np.float32))
            assert not term and np.isfinite(info["e_p"]) and np.all(np.isfinite(obs))
    finally:
        env.close()


# -- mutual TLS -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Pki:
    ca: Authority
    server: CertKey
    alice: CertKey
    bob: CertKey
    other_ca: Authority
    mallory: CertKey  # a client certificate of another CA
    impostor: CertKey  # a server certificate of another CA


@pytest.fixture(scope="module")
def pki(tmp_path_factory: pytest.TempPathFactory) -> Pki:
    # The TLS tests must run wherever the suite does: a missing tool fails them loudly.
    assert openssl_version() is not None, "the openssl command-line tool is needed to make test certificates"
    d = tmp_path_factory.mktemp("pki")
    ca, other = Authority.create(d, "quadzen-ca"), Authority.create(d, "other-ca")
    return Pki(
        ca=ca,
        server=ca.issue("quadzen-server", server=True),
        alice=ca.issue("alice", server=False),
        bob=ca.issue("bob", server=False),
        other_ca=other,
        mallory=other.issue("mallory", server=False),
        impostor=other.issue("quadzen-server", server=True),
    )


def tls_paths(pki: Pki, server: CertKey | None = None) -> dict[str, str]:
    """The documented certificate paths -> the test's files (the CA's server certificate by
    default)."""
    server = server or pki.server
    return {
        DOC_SERVER_CERT: str(server.certificate),
        DOC_SERVER_KEY: str(server.private_key),
        DOC_CA: str(pki.ca.certificate),
    }


def mtls_server(
    launch: Launch,
    tmp_path: Path,
    pki: Pki,
    server: CertKey | None = None,
    probe: dict[str, Any] | None = None,
) -> Served:
    """A server on mtls.json5 with ``server``'s certificate (the CA's server one by default),
    ready once a client with ``probe`` (alice's certificate by default) gets a hello."""
    port = free_port()
    config = render("mtls.json5", tmp_path, {DOC_PORT: f"127.0.0.1:{port}", **tls_paths(pki, server)})
    probe = probe or security.tls(
        pki.ca.certificate, certificate=pki.alice.certificate, private_key=pki.alice.private_key
    )
    return launch(config, f"tls/127.0.0.1:{port}", probe)


def test_mtls_a_client_with_a_certificate_of_the_ca_makes_and_steps_an_env(
    launch: Launch, tmp_path: Path, pki: Pki
) -> None:
    srv = mtls_server(launch, tmp_path, pki)
    conn = srv.connect(
        security.tls(pki.ca.certificate, certificate=pki.alice.certificate, private_key=pki.alice.private_key)
    )
    try:
        flies(conn)
    finally:
        conn.close()


def test_mtls_refuses_clients_without_a_certificate_of_the_ca(
    launch: Launch, tmp_path: Path, pki: Pki
) -> None:
    srv = mtls_server(launch, tmp_path, pki)
    refused = {
        "no certificate": security.tls(pki.ca.certificate),
        "another CA's certificate": security.tls(
            pki.ca.certificate, certificate=pki.mallory.certificate, private_key=pki.mallory.private_key
        ),
        "no TLS at all": None,
    }
    for what, config in refused.items():
        endpoint = srv.endpoint if config is not None else srv.endpoint.replace("tls/", "tcp/")
        with pytest.raises(quadzen.AuthenticationFailed, match="refused this client's Zenoh session"):
            quadzen.connect(endpoint, server_id=srv.server_id, timeout=3, zenoh_config=config).close()
        assert srv.process.poll() is None, f"the server died on a client with {what}"
    # And the raw Zenoh layer agrees: no session opens at all, whatever quadzen reports.
    with pytest.raises(zenoh.ZError):
        raw_session(srv.endpoint, security.tls(pki.ca.certificate)).close()


def test_mtls_the_client_refuses_a_server_of_another_ca(launch: Launch, tmp_path: Path, pki: Pki) -> None:
    """Server authentication: a server whose certificate the client's CA did not sign (an
    impostor listening where the real server should be) gets no session."""
    impostor_ok = security.tls(
        pki.other_ca.certificate, certificate=pki.alice.certificate, private_key=pki.alice.private_key
    )
    srv = mtls_server(launch, tmp_path, pki, server=pki.impostor, probe=impostor_ok)
    config = security.tls(
        pki.ca.certificate, certificate=pki.alice.certificate, private_key=pki.alice.private_key
    )
    with pytest.raises(quadzen.AuthenticationFailed):
        srv.connect(config, timeout=3).close()


def test_mtls_the_client_checks_the_servers_name(launch: Launch, tmp_path: Path, pki: Pki) -> None:
    """A certificate of the right CA issued for another host is refused while the name is
    checked (the default), and accepted with ``verify_name=False``."""
    elsewhere = pki.ca.issue("elsewhere", server=True, san="DNS:elsewhere.example.org")
    cert, key = pki.alice.certificate, pki.alice.private_key
    unchecked = security.tls(pki.ca.certificate, certificate=cert, private_key=key, verify_name=False)
    srv = mtls_server(launch, tmp_path, pki, server=elsewhere, probe=unchecked)
    with pytest.raises(quadzen.AuthenticationFailed):
        srv.connect(security.tls(pki.ca.certificate, certificate=cert, private_key=key), timeout=3).close()
    conn = srv.connect(unchecked)
    conn.close()


def test_mtls_an_added_tcp_listener_fails_instead_of_opening_a_plain_way_in(tmp_path: Path, pki: Pki) -> None:
    """mtls.json5 allows only TLS links (transport/link/protocols), so `--listen tcp/...` on top
    of it stops the server at start rather than serving unauthenticated clients."""
    config = render("mtls.json5", tmp_path, {DOC_PORT: f"127.0.0.1:{free_port()}", **tls_paths(pki)})
    assert BINARY
    proc = subprocess.run(
        [
            BINARY,
            "serve",
            "--zenoh-config",
            str(config),
            "--id",
            f"sec-{uuid.uuid4().hex[:8]}",
            "--listen",
            f"tcp/127.0.0.1:{free_port()}",
        ],
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert proc.returncode != 0 and "Unsupported protocol: tcp" in proc.stderr, proc.stderr[-2000:]


# -- user and password ------------------------------------------------------------------------------


@pytest.fixture
def users(tmp_path: Path) -> Path:
    path = tmp_path / "users.txt"
    path.write_text("".join(f"{u}:{p}\n" for u, p in PASSWORDS.items()))
    path.chmod(0o600)
    return path


def login(user: str, password: str | None = None) -> dict[str, Any]:
    return security.usrpwd(user, PASSWORDS[user] if password is None else password)


def usrpwd_server(
    launch: Launch, tmp_path: Path, users: Path, name: str, probe_user: str = "alice"
) -> Served:
    port = free_port()
    config = render(name, tmp_path, {DOC_PORT: f"127.0.0.1:{port}", DOC_USERS: str(users)})
    return launch(config, f"tcp/127.0.0.1:{port}", login(probe_user))


def test_usrpwd_the_right_password_makes_and_steps_an_env(
    launch: Launch, tmp_path: Path, users: Path
) -> None:
    srv = usrpwd_server(launch, tmp_path, users, "usrpwd.json5")
    conn = srv.connect(login("alice"))
    try:
        flies(conn)
    finally:
        conn.close()


REFUSED_LOGINS: dict[str, dict[str, Any] | None] = {
    "wrong-password": security.usrpwd("alice", "not-her-password"),
    "unknown-user": security.usrpwd("nobody", "whatever"),
    "no-credentials": None,
}


@pytest.mark.parametrize("case", sorted(REFUSED_LOGINS))
def test_usrpwd_a_refused_login_raises_authentication_failed_naming_what_to_check(
    launch: Launch, tmp_path: Path, users: Path, case: str
) -> None:
    srv = usrpwd_server(launch, tmp_path, users, "usrpwd.json5")
    with pytest.raises(quadzen.AuthenticationFailed) as err:
        srv.connect(REFUSED_LOGINS[case], timeout=3).close()
    assert "user/password" in str(err.value) and "transport/auth/usrpwd" in str(err.value), str(err.value)
    assert srv.process.poll() is None


# -- access control: nobody but the server answers ------------------------------------------------


@dataclass
class Rogue:
    """bob's own session with a queryable on ``key`` that counts what it receives and answers
    step queries with a forged reply."""

    session: Any
    queryable: Any
    received: list[bytes]

    def close(self) -> None:
        self.queryable.undeclare()
        self.session.close()


def rogue_queryable(srv: Served, key: str, obs_len: int) -> Rogue:
    session = raw_session(srv.endpoint, login("bob"))
    received: list[bytes] = []

    def answer(query: Any) -> None:
        payload = query.payload
        received.append(bytes(payload.to_bytes()) if payload is not None else b"")
        if str(query.key_expr).endswith("/step"):
            query.reply(query.key_expr, forged_batch_reply(obs_len))

    return Rogue(session, session.declare_queryable(key, answer), received)


def repliers(srv: Served, op: str, payload: bytes) -> dict[str, list[bytes]]:
    """Who answers a query on the server's ``op`` key, as seen by alice's bare session: each
    replier's Zenoh id with its ok payloads (b"" for an error reply)."""
    session = raw_session(srv.endpoint, login("alice"))
    try:
        out: dict[str, list[bytes]] = {}
        for reply in session.get(
            f"quadzen/v1/{srv.server_id}/{op}",
            payload=payload,
            timeout=2,
            consolidation=zenoh.ConsolidationMode.NONE,
        ):
            if reply.replier_id is None:
                continue
            ok = reply.ok
            out.setdefault(str(reply.replier_id.zid), []).append(bytes(ok.payload.to_bytes()) if ok else b"")
        return out
    finally:
        session.close()


ROGUE_KEYS = ["quadzen/v1/{id}/step", "quadzen/v1/*/step", "quadzen/**", "**"]


def test_acl_without_it_a_rogue_client_receives_every_step_and_answers_it(
    launch: Launch, tmp_path: Path, users: Path
) -> None:
    """usrpwd.json5: authenticated, but no access control. bob's queryable receives alice's
    actions and its forged reply reaches her (only the client's pinning drops it), which is
    what the access-control configs below close."""
    srv = usrpwd_server(launch, tmp_path, users, "usrpwd.json5")
    conn = srv.connect(login("alice"))
    env = TrackEnv("circle", connection=conn)
    obs_len = int(np.prod(env.observation_space.shape or (0,)))
    rogue = rogue_queryable(srv, f"quadzen/v1/{srv.server_id}/step", obs_len)
    try:
        time.sleep(0.3)  # the declaration reaches the server
        env.reset(seed=0)
        with pytest.warns(UserWarning, match="dropped replies"):
            for i in range(10):
                obs, *_ = env.step(np.full(4, 0.01 * i, np.float32))
                assert obs[0] != 42, "a forged reply was accepted"
        # The client returns at the server's reply, not when every replier is done: the last
        # query may still be on its way to the rogue.
        deadline = time.monotonic() + 5
        while len(rogue.received) < 10 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert len(rogue.received) == 10, "the rogue should have seen each of alice's steps"
        assert rogue.received[-1][-16:] == np.full(4, 0.01 * 9, "<f4").tobytes(), "with her actions in it"
        answers = repliers(srv, "step", b"")
        forged = [p for ps in answers.values() for p in ps if p]
        assert len(answers) == 2 and len(forged) == 1, answers
        assert _wire.decode_batch_reply(forged[0]).obs[0, 0] == 42, "the forgery decodes as a real reply"
    finally:
        env.close()
        rogue.close()
        conn.close()


@pytest.mark.parametrize("name", ["usrpwd-acl.json5", "usrpwd-acl-roles.json5"])
@pytest.mark.parametrize("rogue_key", ROGUE_KEYS)
def test_acl_only_the_server_answers_and_a_rogue_queryable_receives_nothing(
    launch: Launch, tmp_path: Path, users: Path, name: str, rogue_key: str
) -> None:
    srv = usrpwd_server(launch, tmp_path, users, name)
    rogue = rogue_queryable(srv, rogue_key.format(id=srv.server_id), 35)
    time.sleep(0.3)
    conn = srv.connect(login("alice"))
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            flies(conn, steps=20)
        dropped = [str(w.message) for w in caught if "dropped replies" in str(w.message)]
        assert not dropped, dropped
        answers = repliers(srv, "step", b"")
        assert len(answers) == 1 and answers == {conn.server_zid: [b""]}, answers  # the server's own error
        assert rogue.received == [], (
            f"the rogue's queryable on {rogue_key} received {len(rogue.received)} queries"
        )
    finally:
        rogue.close()
        conn.close()


def test_acl_a_deny_on_quadzen_keys_alone_misses_a_queryable_on_everything(
    launch: Launch, tmp_path: Path, users: Path
) -> None:
    """Why usrpwd-acl.json5 denies declare_queryable on "**": Zenoh denies a declaration when a
    deny rule's key expression includes the declared one, and "quadzen/**" does not include
    "**", though a queryable on "**" receives quadzen's queries."""
    port = free_port()
    narrowed = {
        DOC_PORT: f"127.0.0.1:{port}",
        DOC_USERS: str(users),
        'key_exprs: ["**"]': 'key_exprs: ["quadzen/**"]',
    }
    config = render("usrpwd-acl.json5", tmp_path, narrowed)
    srv = launch(config, f"tcp/127.0.0.1:{port}", login("alice"))
    blocked = rogue_queryable(srv, "quadzen/**", 35)
    missed = rogue_queryable(srv, "**", 35)
    try:
        time.sleep(0.3)
        answers = repliers(srv, "step", b"")
        assert len(answers) == 2, answers
        assert blocked.received == [] and len(missed.received) == 1
    finally:
        blocked.close()
        missed.close()


@pytest.mark.parametrize("catch_all", [True, False], ids=["with-catch-all", "without"])
def test_acl_an_allow_from_any_subject_wins_over_a_deny_for_one_user(
    launch: Launch, tmp_path: Path, users: Path, catch_all: bool
) -> None:
    """Why usrpwd-acl-roles.json5 has no catch-all subject: Zenoh allows a message when any
    subject the session matches allows it, so a deny written for carol does nothing while a
    catch-all subject under default allow also matches her; without it, the deny holds."""
    port = free_port()
    acl: dict[str, Any] = {
        "enabled": True,
        "default_permission": "allow",
        "rules": [
            {
                "id": "no-queryables",
                "messages": ["declare_queryable"],
                "flows": ["ingress"],
                "permission": "deny",
                "key_exprs": ["**"],
            },
            {
                "id": "no-queries",
                "messages": ["query"],
                "flows": ["ingress"],
                "permission": "deny",
                "key_exprs": ["quadzen/**"],
            },
        ],
        "subjects": [{"id": "carol", "usernames": ["carol"]}],
        "policies": [{"rules": ["no-queryables", "no-queries"], "subjects": ["carol"]}],
    }
    if catch_all:
        acl["subjects"].insert(0, {"id": "every-client"})
        acl["policies"].insert(0, {"rules": ["no-queryables"], "subjects": ["every-client"]})
    config = tmp_path / "catch-all.json5"
    config.write_text(
        json.dumps(
            {
                "mode": "peer",
                "listen": {"endpoints": [f"tcp/127.0.0.1:{port}"]},
                "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
                "transport": {"auth": {"usrpwd": {"dictionary_file": str(users)}}},
                "access_control": acl,
            }
        )
    )
    srv = launch(config, f"tcp/127.0.0.1:{port}", login("alice"))
    if catch_all:
        srv.connect(login("carol")).close()  # her queries pass: "every-client" allows them
    else:
        with pytest.raises(quadzen.AccessDenied):
            srv.connect(login("carol"), timeout=2).close()


def servers_seen(srv: Served, user: str) -> set[str]:
    session = raw_session(srv.endpoint, login(user))
    try:
        return {
            str(r.ok.key_expr)
            for r in session.liveliness().get("quadzen/v1/servers/*", timeout=1.5)
            if r.ok is not None
        }
    finally:
        session.close()


@pytest.mark.parametrize(
    ("name", "passes"),
    [
        ("usrpwd.json5", {"quadzen/v1/servers/{fake}", "quadzen/v1/servers/*", "**"}),
        ("usrpwd-acl.json5", {"**"}),
        ("usrpwd-acl-roles.json5", set()),
    ],
    ids=["usrpwd", "usrpwd-acl", "usrpwd-acl-roles"],
)
def test_acl_a_client_cannot_pose_as_a_server(
    launch: Launch, tmp_path: Path, users: Path, name: str, passes: set[str]
) -> None:
    """The servers' liveliness tokens say which servers are up (the client reads them to tell
    AccessDenied from a server that is down). bob declares tokens posing as servers: which
    ones get through is exactly what docs/security.md says of each config."""
    srv = usrpwd_server(launch, tmp_path, users, name)
    fake = f"sec-fake-{uuid.uuid4().hex[:6]}"
    real = f"quadzen/v1/servers/{srv.server_id}"
    session = raw_session(srv.endpoint, login("bob"))
    try:
        keys = [k.format(fake=fake) for k in ("quadzen/v1/servers/{fake}", "quadzen/v1/servers/*", "**")]
        tokens = [session.liveliness().declare_token(k) for k in keys]
        time.sleep(0.3)
        seen = servers_seen(srv, "alice")
        assert real in seen, seen
        assert seen - {real} == {p.format(fake=fake) for p in passes}
        for t in tokens:
            t.undeclare()
    finally:
        session.close()


# -- access control by role ------------------------------------------------------------------------


def test_roles_a_trainer_flies_and_her_envs_are_freed_when_she_leaves(
    launch: Launch, tmp_path: Path, users: Path
) -> None:
    srv = usrpwd_server(launch, tmp_path, users, "usrpwd-acl-roles.json5")
    conn = srv.connect(login("alice"))
    flies(conn)
    kept = TrackEnv("circle", connection=conn)  # left open: freed through her liveliness token
    kept.reset(seed=0)
    other = srv.connect(login("bob"))
    try:
        assert other.server_hello().live_handles == 1
        conn.close()
        deadline = time.monotonic() + 10
        while other.server_hello().live_handles != 0:
            assert time.monotonic() < deadline, (
                "alice's envs were not freed: her liveliness token is blocked?"
            )
            time.sleep(0.1)
    finally:
        other.close()
        conn.close()


def test_roles_a_monitor_is_refused_with_access_denied(launch: Launch, tmp_path: Path, users: Path) -> None:
    srv = usrpwd_server(launch, tmp_path, users, "usrpwd-acl-roles.json5")
    with pytest.raises(quadzen.AccessDenied, match="access_control"):
        srv.connect(login("carol"), timeout=2).close()
    # She may still see which servers are up: the monitor's role.
    assert f"quadzen/v1/servers/{srv.server_id}" in servers_seen(srv, "carol")


def test_roles_a_user_in_no_role_can_do_nothing(launch: Launch, tmp_path: Path, users: Path) -> None:
    """mallory is in the dictionary, so her session opens, but in no role: the default deny
    hides even the servers' liveliness from her."""
    srv = usrpwd_server(launch, tmp_path, users, "usrpwd-acl-roles.json5")
    with pytest.raises(quadzen.ServerUnavailable) as err:
        srv.connect(login("mallory"), timeout=2).close()
    assert not isinstance(err.value, quadzen.AuthenticationFailed)
    assert servers_seen(srv, "mallory") == set()


# -- all three layers ----------------------------------------------------------------------------


def test_all_layers_a_client_with_certificate_and_password_flies_and_a_rogue_receives_nothing(
    launch: Launch, tmp_path: Path, users: Path, pki: Pki
) -> None:
    port = free_port()
    replacements = {DOC_PORT: f"127.0.0.1:{port}", DOC_USERS: str(users), **tls_paths(pki)}
    config = render("mtls-usrpwd-acl.json5", tmp_path, replacements)

    def client(who: CertKey, user: str, password: str | None = None) -> dict[str, Any]:
        return security.merge(
            security.tls(pki.ca.certificate, certificate=who.certificate, private_key=who.private_key),
            login(user, password),
        )

    srv = launch(config, f"tls/127.0.0.1:{port}", client(pki.alice, "alice"))
    with pytest.raises(quadzen.AuthenticationFailed):
        srv.connect(client(pki.alice, "alice", "not-her-password"), timeout=3).close()
    with pytest.raises(quadzen.AuthenticationFailed):
        # The password without a client certificate.
        srv.connect(security.merge(security.tls(pki.ca.certificate), login("alice")), timeout=3).close()
    rogue_session = raw_session(srv.endpoint, client(pki.bob, "bob"))
    received: list[str] = []
    rogue = rogue_session.declare_queryable("**", lambda q: received.append(str(q.key_expr)))
    time.sleep(0.3)
    conn = srv.connect(client(pki.alice, "alice"))
    try:
        flies(conn)
        assert received == []
    finally:
        conn.close()
        rogue.undeclare()
        rogue_session.close()
