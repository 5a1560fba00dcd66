"""Securing the links of a fleet (docs/fleet.md, "Securing the links"): a `quadzen router` on
docs/security/fleet-router.json5 (mutual TLS, a user/password dictionary), servers connecting to
it on docs/security/fleet-server.json5 (each its own certificate and user), and a Python client
of the router with its own certificate and user, end to end with the real binary.

The configs are the documented files with only file paths, users and passwords changed; the
router's endpoint comes from the command line, as in the documented commands. One router and
two servers serve the whole module. All traffic stays on 127.0.0.1."""

from __future__ import annotations

import json
import os
import subprocess
import time
import warnings
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import quadzen
from quadzen import security
from quadzen.vector import TrackVectorEnv

from conftest import BINARY, free_port
from tls import ATTEMPTS, Authority, CertKey, connect_retrying, openssl_version

CONFIGS = Path(__file__).resolve().parents[1] / "docs" / "security"
#: The placeholders of fleet-router.json5 and fleet-server.json5.
DOC_CA = '"/etc/quadzen/tls/ca.pem"'
DOC_ROUTER_CERT, DOC_ROUTER_KEY = '"/etc/quadzen/tls/router.pem"', '"/etc/quadzen/tls/router.key"'
DOC_USERS = '"/etc/quadzen/fleet-users.txt"'
DOC_SERVER_CERT, DOC_SERVER_KEY = '"/etc/quadzen/tls/sim-1.pem"', '"/etc/quadzen/tls/sim-1.key"'
DOC_SERVER_USER, DOC_SERVER_PASSWORD = 'user: "sim-1"', 'password: "CHANGE-ME"'
#: The router's dictionary: one user per server and per client.
PASSWORDS = {
    "sim-1": "sim-1-pw-3e9a",
    "sim-2": "sim-2-pw-c41d",
    "sim-3": "sim-3-pw-77b0",
    "sim-4": "sim-4-pw-0f62",
    "alice": "alice-pw-5d28",
}
#: What the servers' logs say of a session the router refused at login (Zenoh 1.10.2).
REFUSED_AT_LOGIN = "Received a close message (reason GENERIC) in response to an OpenSyn"

#: The processes' environment, without a RUST_LOG of the caller's: the logs the tests read are
#: the default ones, as documented.
ENV = {k: v for k, v in os.environ.items() if k != "RUST_LOG"}


def render(name: str, out: Path, replacements: Mapping[str, str]) -> Path:
    """docs/security/<name> with each ``old`` replaced by ``new``; every ``old`` must be in it,
    so the file and the test cannot drift apart unnoticed."""
    text = (CONFIGS / name).read_text()
    for old, new in replacements.items():
        assert old in text, f"docs/security/{name} no longer contains {old!r}: update {Path(__file__).name}"
        text = text.replace(old, new)
    out.write_text(text)
    out.chmod(0o600)
    return out


def quoted(path: Path) -> str:
    return f'"{path}"'


@dataclass(frozen=True)
class Pki:
    ca: Authority
    router: CertKey
    peers: dict[str, CertKey]  # a client certificate for every user of PASSWORDS
    other_ca: Authority
    stranger: CertKey  # a client certificate of another CA


@dataclass
class Proc:
    """A `quadzen` process logging into a file."""

    process: subprocess.Popen[bytes]
    log: Path

    def log_text(self) -> str:
        return self.log.read_text(errors="replace")

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=10)


@dataclass
class Fleet:
    endpoint: str
    directory: Path
    pki: Pki
    router: Proc
    servers: dict[str, Proc] = field(default_factory=dict)
    started: list[Proc] = field(default_factory=list)

    def client(
        self,
        user: str = "alice",
        password: str | None = None,
        *,
        root_ca: Path | None = None,
        certificate: CertKey | None = None,
    ) -> dict[str, Any]:
        """The Python client's zenoh_config: TLS with ``user``'s certificate and their login."""
        cert = certificate or self.pki.peers[user]
        return security.merge(
            security.tls(
                root_ca or self.pki.ca.certificate,
                certificate=cert.certificate,
                private_key=cert.private_key,
            ),
            security.usrpwd(user, PASSWORDS[user] if password is None else password),
        )

    def connect(
        self, server_id: str, config: dict[str, Any] | None = None, *, attempts: int = 1
    ) -> quadzen.Connection:
        """A client of the router saying hello to ``server_id``; a connection that must open is
        tried ``attempts`` times (see ATTEMPTS)."""
        return connect_retrying(
            lambda: quadzen.connect(
                self.endpoint,
                server_id=server_id,
                timeout=5,
                zenoh_config=self.client() if config is None else config,
            ),
            f"{server_id} through the router",
            attempts,
        )

    def server_config(
        self,
        user: str,
        password: str | None = None,
        *,
        root_ca: Path | None = None,
        extra: Mapping[str, str] | None = None,
    ) -> Path:
        """fleet-server.json5 for ``user`` (its certificate, its login), as its own file."""
        cert = self.pki.peers[user]
        replacements = {
            DOC_CA: quoted(root_ca or self.pki.ca.certificate),
            DOC_SERVER_CERT: quoted(cert.certificate),
            DOC_SERVER_KEY: quoted(cert.private_key),
            DOC_SERVER_USER: f'user: "{user}"',
            DOC_SERVER_PASSWORD: f'password: "{PASSWORDS[user] if password is None else password}"',
            **(extra or {}),
        }
        n = len(list(self.directory.glob(f"server-{user}-*.json5")))
        return render("fleet-server.json5", self.directory / f"server-{user}-{n}.json5", replacements)

    def serve(self, server_id: str, config: Path) -> Proc:
        """``quadzen serve --id ID --connect ROUTER --zenoh-config FILE``, as documented."""
        return self.start(
            f"serve-{server_id}",
            "serve",
            "--id",
            server_id,
            "--connect",
            self.endpoint,
            "--zenoh-config",
            str(config),
        )

    def start(self, name: str, *args: str) -> Proc:
        return start(self.directory, self.started, name, *args)

    def wait_for(self, server_id: str, proc: Proc, within: float = 20.0) -> None:
        """Until a client of the router gets a hello from ``server_id``."""
        deadline = time.monotonic() + within
        while True:
            try:
                self.connect(server_id).close()
                return
            except quadzen.ServerUnavailable as e:
                if proc.process.poll() is not None or self.router.process.poll() is not None:
                    raise AssertionError(
                        f"{server_id} or the router exited ({e});\nserver log:\n{proc.log_text()[-3000:]}\n"
                        f"router log:\n{self.router.log_text()[-3000:]}"
                    ) from None
                if time.monotonic() > deadline:
                    raise AssertionError(
                        f"{server_id} never answered through the router ({e});\n"
                        f"its log:\n{proc.log_text()[-3000:]}"
                    ) from None
                time.sleep(0.1)


def start(directory: Path, started: list[Proc], name: str, *args: str) -> Proc:
    """``quadzen ARGS`` logging into DIRECTORY/NAME-N.log, added to ``started``."""
    assert BINARY and Path(BINARY).is_file(), f"no quadzen binary (QUADZEN_SERVER={BINARY!r})"
    log = directory / f"{name}-{len(started)}.log"
    with log.open("wb") as out:
        popen = subprocess.Popen([BINARY, *args], stdin=subprocess.DEVNULL, stdout=out, stderr=out, env=ENV)
    proc = Proc(popen, log)
    started.append(proc)
    return proc


@pytest.fixture(scope="module")
def pki(tmp_path_factory: pytest.TempPathFactory) -> Pki:
    assert openssl_version() is not None, "the openssl command-line tool is needed to make test certificates"
    d = tmp_path_factory.mktemp("fleet-pki")
    ca, other = Authority.create(d, "fleet-ca"), Authority.create(d, "other-ca")
    return Pki(
        ca=ca,
        router=ca.issue("quadzen-router", server=True),
        peers={user: ca.issue(user, server=False) for user in PASSWORDS},
        other_ca=other,
        stranger=other.issue("alice", server=False),
    )


@pytest.fixture(scope="module")
def fleet(tmp_path_factory: pytest.TempPathFactory, pki: Pki) -> Iterator[Fleet]:
    """A router on fleet-router.json5 with sim-1 and sim-2 logged in, each on its own copy of
    fleet-server.json5; every process started in the module is stopped at the end."""
    d = tmp_path_factory.mktemp("fleet")
    users = d / "fleet-users.txt"
    users.write_text("".join(f"{u}:{p}\n" for u, p in PASSWORDS.items()))
    users.chmod(0o600)
    config = render(
        "fleet-router.json5",
        d / "fleet-router.json5",
        {
            DOC_ROUTER_CERT: quoted(pki.router.certificate),
            DOC_ROUTER_KEY: quoted(pki.router.private_key),
            DOC_CA: quoted(pki.ca.certificate),
            DOC_USERS: quoted(users),
        },
    )
    endpoint = f"tls/127.0.0.1:{free_port()}"
    started: list[Proc] = []
    try:
        router = start(d, started, "router", "router", "--listen", endpoint, "--zenoh-config", str(config))
        fleet = Fleet(endpoint, d, pki, router, started=started)
        for server_id in ("sim-1", "sim-2"):
            fleet.servers[server_id] = fleet.serve(server_id, fleet.server_config(server_id))
        for server_id, proc in fleet.servers.items():
            fleet.wait_for(server_id, proc)
        yield fleet
    finally:
        for proc in reversed(started):
            proc.stop()


def steps(conn: quadzen.Connection, server_id: str, n: int = 5) -> None:
    """A 4-env vector env made through ``conn`` resets and steps normally, on ``server_id``."""
    envs = TrackVectorEnv(4, "hover", connection=conn)
    try:
        in_use = {s.id: s.envs_in_use for s in quadzen.servers(conn)}
        assert in_use[server_id] == 4, in_use
        obs, _ = envs.reset(seed=0)
        for _ in range(n):
            obs, _, terminated, _, _ = envs.step(np.zeros((4, 4), np.float32))
            assert np.isfinite(obs).all() and not terminated.any()
    finally:
        envs.close()


def listed(fleet: Fleet) -> set[str]:
    """The usable servers a client of the router lists."""
    try:
        conn = fleet.connect("sim-1", attempts=ATTEMPTS)
    except quadzen.ServerUnavailable as e:
        logs = "\n".join(f"--- {p.log.name}\n{p.log_text()[-1500:]}" for p in fleet.started)
        raise AssertionError(f"sim-1 unreachable through the router: {e}\n{logs}") from None
    try:
        return {s.id for s in quadzen.servers(conn) if s.usable}
    finally:
        conn.close()


def router_log_since(fleet: Fleet, offset: int) -> str:
    return fleet.router.log_text()[offset:]


def wait_for_lines(fleet: Fleet, offset: int, lines: list[str], within: float = 5.0) -> None:
    """Until each of ``lines`` is in what the router logged after ``offset``: it logs a refused
    link once it has handled it, which can be after the client has given up."""
    deadline = time.monotonic() + within
    while missing := [line for line in lines if line not in router_log_since(fleet, offset)]:
        assert time.monotonic() < deadline, (
            f"{missing} not in the router's log:\n{router_log_since(fleet, offset)[-3000:]}"
        )
        time.sleep(0.1)


# -- 1. the fleet works with every layer on ------------------------------------------------------------


def test_servers_and_a_client_each_logged_in_over_mutual_tls_list_and_step_every_server(fleet: Fleet) -> None:
    assert listed(fleet) == {"sim-1", "sim-2"}
    for server_id in ("sim-1", "sim-2"):
        conn = fleet.connect(server_id, attempts=ATTEMPTS)
        try:
            steps(conn, server_id)
        finally:
            conn.close()
    # The CLI lists them too, on the servers' file with alice's certificate and login.
    assert BINARY
    cli_config = fleet.server_config("alice")
    for attempt in range(1, ATTEMPTS + 1):
        out = subprocess.run(
            [BINARY, "servers", "--connect", fleet.endpoint, "--zenoh-config", str(cli_config), "--json"],
            stdin=subprocess.DEVNULL,
            capture_output=True,
            text=True,
            timeout=30,
            env=ENV,
        )
        assert out.returncode == 0, out.stderr[-2000:]
        ids = {json.loads(line)["id"] for line in out.stdout.splitlines()}
        if ids == {"sim-1", "sim-2"} or attempt == ATTEMPTS:
            break
        warnings.warn(f"`quadzen servers` listing {attempt} saw {ids}: {out.stderr[-500:]}", stacklevel=1)
        time.sleep(1.0)
    assert ids == {"sim-1", "sim-2"}, out
    for server_id, proc in fleet.servers.items():
        # Reached through the router only: no port of their own.
        assert "listening on no endpoint" in proc.log_text(), proc.log_text()[-2000:]
        assert REFUSED_AT_LOGIN not in proc.log_text(), f"{server_id} was refused once"


# -- 2. a server that cannot log in does not join, and the others go on --------------------------------


def test_a_server_with_a_wrong_password_or_another_ca_does_not_join_and_the_others_go_on(
    fleet: Fleet,
) -> None:
    offset = len(fleet.router.log_text())
    wrong_password = fleet.serve("sim-3", fleet.server_config("sim-3", "not-its-password"))
    # sim-4 trusts another CA, so it refuses the router's certificate (as it would an impostor's).
    wrong_ca = fleet.serve("sim-4", fleet.server_config("sim-4", root_ca=fleet.pki.other_ca.certificate))
    try:
        deadline = time.monotonic() + 10
        while REFUSED_AT_LOGIN not in wrong_password.log_text() or "UnknownCA" not in router_log_since(
            fleet, offset
        ):
            assert time.monotonic() < deadline, (
                f"no refusal logged;\nsim-3:\n{wrong_password.log_text()[-2000:]}\n"
                f"router:\n{router_log_since(fleet, offset)[-2000:]}"
            )
            time.sleep(0.1)
        # Neither exits: Zenoh retries the connection (every 1 s, then 2 s, then 4 s), in vain.
        assert wrong_password.process.poll() is None and wrong_ca.process.poll() is None
        assert listed(fleet) == {"sim-1", "sim-2"}
        for server_id in ("sim-3", "sim-4"):
            with pytest.raises(quadzen.ServerUnavailable, match="found no server to route to") as err:
                fleet.connect(server_id).close()
            assert not isinstance(err.value, quadzen.AuthenticationFailed)  # the client's login is fine
        # The router says why, for the certificate; its log at the default level says nothing
        # of a wrong password, which only the server's log shows.
        assert "received fatal alert: UnknownCA" in router_log_since(fleet, offset)
        conn = fleet.connect("sim-2", attempts=ATTEMPTS)
        try:
            steps(conn, "sim-2")
        finally:
            conn.close()
    finally:
        wrong_password.stop()
        wrong_ca.stop()
    assert fleet.router.process.poll() is None


def test_a_server_told_to_exit_on_failure_stops_with_an_error_instead_of_retrying(fleet: Fleet) -> None:
    """With connect/timeout_ms and connect/exit_on_failure (not in fleet-server.json5), a server
    that cannot log in exits non-zero at start rather than retrying unseen."""
    listen = "listen: { endpoints: [] },"
    extra = {listen: f"{listen}\n  connect: {{ timeout_ms: 2000, exit_on_failure: true }},"}
    config = fleet.server_config("sim-3", "not-its-password", extra=extra)
    assert BINARY
    proc = subprocess.run(
        [BINARY, "serve", "--id", "sim-3", "--connect", fleet.endpoint, "--zenoh-config", str(config)],
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=30,
        env=ENV,
    )
    assert proc.returncode != 0, proc.stderr[-2000:]
    assert REFUSED_AT_LOGIN in proc.stderr, proc.stderr[-2000:]
    assert "error: opening the Zenoh session: Unable to connect to any of" in proc.stderr, proc.stderr[-2000:]


# -- 3. clients that cannot log in -----------------------------------------------------------------------


def test_a_client_with_a_wrong_password_another_ca_or_plain_tcp_gets_authentication_failed(
    fleet: Fleet,
) -> None:
    offset = len(fleet.router.log_text())
    ca = fleet.pki.ca.certificate
    alice = fleet.pki.peers["alice"]
    refused: dict[str, tuple[str, dict[str, Any] | None]] = {
        "a wrong password": (fleet.endpoint, fleet.client(password="not-her-password")),
        "an unknown user": (fleet.endpoint, security.merge(fleet.client(), security.usrpwd("nobody", "pw"))),
        "no password": (
            fleet.endpoint,
            security.tls(ca, certificate=alice.certificate, private_key=alice.private_key),
        ),
        # The client refuses the router: what it does to an impostor router.
        "trusting another CA": (fleet.endpoint, fleet.client(root_ca=fleet.pki.other_ca.certificate)),
        "a certificate of another CA": (fleet.endpoint, fleet.client(certificate=fleet.pki.stranger)),
        "no certificate": (
            fleet.endpoint,
            security.merge(security.tls(ca), security.usrpwd("alice", PASSWORDS["alice"])),
        ),
        "plain tcp to the TLS port": (
            fleet.endpoint.replace("tls/", "tcp/"),
            security.usrpwd("alice", PASSWORDS["alice"]),
        ),
    }
    for what, (endpoint, config) in refused.items():
        with pytest.raises(quadzen.AuthenticationFailed) as err:
            quadzen.connect(endpoint, server_id="sim-1", timeout=3, zenoh_config=config).close()
        message = str(err.value)
        assert (
            f"the endpoint {endpoint} accepts connections but refused this client's Zenoh session" in message
        ), (
            what,
            message,
        )
        assert "transport/auth/usrpwd" in message and "TLS certificates" in message, (what, message)
    # What the router logs of the TLS refusals (not of the passwords: that takes RUST_LOG).
    wait_for_lines(
        fleet,
        offset,
        [
            "invalid peer certificate: UnknownIssuer",  # a certificate of another CA
            "received fatal alert: UnknownCA",  # the client refused the router's certificate
            "peer sent no certificates",
            "received corrupt message of type InvalidContentType",  # plain tcp
        ],
    )
    assert fleet.router.process.poll() is None
    assert listed(fleet) == {"sim-1", "sim-2"}


def test_the_router_refuses_to_open_a_plain_tcp_listener_next_to_tls(fleet: Fleet) -> None:
    """fleet-router.json5 allows only TLS links: an added `--listen tcp/...` stops the router at
    start rather than opening a way in without certificates."""
    config = fleet.directory / "fleet-router.json5"
    assert BINARY
    proc = subprocess.run(
        [
            BINARY,
            "router",
            "--listen",
            f"tls/127.0.0.1:{free_port()}",
            "--listen",
            f"tcp/127.0.0.1:{free_port()}",
            "--zenoh-config",
            str(config),
        ],
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=30,
        env=ENV,
    )
    assert proc.returncode != 0 and "Unsupported protocol: tcp" in proc.stderr, proc.stderr[-2000:]
