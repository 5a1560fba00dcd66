"""Builders of the Zenoh configuration a client needs to reach a server shared over a network.

Each returns a nested dict of Zenoh configuration keys, for ``quadzen.connect(...,
zenoh_config=...)``; ``merge`` combines them. ``docs/security.md`` explains which layer
protects against what, and ``docs/security/`` holds the matching server configurations.

```python
import quadzen
from quadzen import security

conn = quadzen.connect(
    "tls/sim-box.example.org:7447",
    zenoh_config=security.merge(
        security.tls("ca.pem", certificate="alice.pem", private_key="alice.key"),
        security.usrpwd("alice", "correct horse battery staple"),
    ),
)
```

File paths are checked here (they must exist) and made absolute, because Zenoh reads them
only when the session opens, relative to whatever the working directory is then.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from quadzen.errors import InvalidArgument, InvalidArgumentType

#: A Zenoh configuration as nested dicts, e.g. ``{"transport": {"auth": {...}}}``.
ZenohConfig = dict[str, Any]

PathArg = str | os.PathLike[str]


def usrpwd(user: str, password: str) -> ZenohConfig:
    """The user name and password this client authenticates with (Zenoh
    ``transport/auth/usrpwd``).

    The server checks them against its ``dictionary_file`` (one ``user:password`` a line), so
    a user name cannot contain ``:``, and neither may start or end with white space (the
    server trims it). The password is never sent: the client answers the server's nonce with
    an HMAC of the password. The session itself is not encrypted and the server is not
    authenticated; across untrusted networks add ``tls``.

    >>> usrpwd("alice", "s3cret")
    {'transport': {'auth': {'usrpwd': {'user': 'alice', 'password': 's3cret'}}}}
    """
    _check_credential("user", user)
    _check_credential("password", password)
    if ":" in user:
        raise InvalidArgument(
            f"usrpwd(user={user!r}): a user name cannot contain ':' (the server's dictionary file "
            "separates user and password with the first ':')"
        )
    return {"transport": {"auth": {"usrpwd": {"user": user, "password": password}}}}


def tls(
    root_ca: PathArg,
    *,
    certificate: PathArg | None = None,
    private_key: PathArg | None = None,
    verify_name: bool = True,
) -> ZenohConfig:
    """TLS towards a ``tls/HOST:PORT`` endpoint (Zenoh ``transport/link/tls``, connecting side).

    Args:
        root_ca: PEM file of the certificate authority that signed the server's certificate
            (``root_ca_certificate``). Zenoh's client also accepts servers with a certificate
            from the public Web PKI roots, which is why the name check matters.
        certificate: this client's PEM certificate, for servers with mutual TLS
            (``connect_certificate``); give ``private_key`` with it. Setting it also sets
            ``enable_mtls``, without which Zenoh does not present the certificate at all.
        private_key: the PEM private key of ``certificate`` (``connect_private_key``).
        verify_name: check that the endpoint's host (an IP address or a DNS name) is one the
            server's certificate names (``verify_name_on_connect``). Turning it off accepts any
            server holding a certificate of a trusted authority.

    >>> cfg = tls("ca.pem", certificate="alice.pem", private_key="alice.key")  # doctest: +SKIP
    >>> cfg["transport"]["link"]["tls"]["enable_mtls"]  # doctest: +SKIP
    True
    """
    if not isinstance(verify_name, bool):
        raise InvalidArgumentType(f"tls(verify_name=...): expected a bool, got {type(verify_name).__name__}")
    section: dict[str, Any] = {"root_ca_certificate": _existing_file("root_ca", root_ca)}
    if (certificate is None) != (private_key is None):
        given, missing = (
            ("certificate", "private_key") if private_key is None else ("private_key", "certificate")
        )
        raise InvalidArgument(f"tls({given}=...) needs {missing}= too: a certificate goes with its key")
    if certificate is not None and private_key is not None:
        section["connect_certificate"] = _existing_file("certificate", certificate)
        section["connect_private_key"] = _existing_file("private_key", private_key)
        section["enable_mtls"] = True
    section["verify_name_on_connect"] = verify_name
    return {"transport": {"link": {"tls": section}}}


def merge(*configs: Mapping[str, Any]) -> ZenohConfig:
    """Deep merge of nested configurations: a later one wins key by key; nested dicts merge,
    anything else (lists included) is replaced. The inputs are not modified.

    >>> merge({"transport": {"auth": {"usrpwd": {"user": "a"}}}},
    ...       {"transport": {"link": {"tls": {"enable_mtls": True}}}})
    {'transport': {'auth': {'usrpwd': {'user': 'a'}}, 'link': {'tls': {'enable_mtls': True}}}}
    """
    out: ZenohConfig = {}
    for i, config in enumerate(configs):
        if not isinstance(config, Mapping):
            raise InvalidArgumentType(f"merge(): argument {i} is a {type(config).__name__}, not a mapping")
        _merge_into(out, config, f"argument {i}")
    return out


def _merge_into(out: dict[str, Any], config: Mapping[str, Any], where: str) -> None:
    for key, value in config.items():
        if not isinstance(key, str):
            raise InvalidArgumentType(f"merge(): {where} has a key {key!r} that is not a string")
        here = f"{where}, key {key!r}"
        if isinstance(value, Mapping):
            target = out.get(key)
            if not isinstance(target, dict):
                target = out[key] = {}
            _merge_into(target, value, here)
        else:
            out[key] = copy.deepcopy(value)


def _check_credential(name: str, value: object) -> None:
    if not isinstance(value, str):
        raise InvalidArgumentType(f"usrpwd({name}=...): expected a str, got {type(value).__name__}")
    if not value:
        raise InvalidArgument(f"usrpwd({name}=''): must not be empty")
    if value != value.strip() or "\n" in value or "\r" in value:
        raise InvalidArgument(
            f"usrpwd({name}=...): must not start or end with white space nor contain a line break "
            "(the server's dictionary file is read line by line and trimmed)"
        )


def _existing_file(name: str, value: object) -> str:
    if not isinstance(value, (str, os.PathLike)):
        raise InvalidArgumentType(f"tls({name}=...): expected a path, got {type(value).__name__}")
    raw = os.fspath(value)
    if not isinstance(raw, str) or not raw:
        raise InvalidArgument(f"tls({name}={value!r}): expected a non-empty path")
    path = Path(raw).expanduser().resolve()
    if not path.is_file():
        raise InvalidArgument(f"tls({name}={raw!r}): no such file: {path}")
    if not os.access(path, os.R_OK):
        raise InvalidArgument(f"tls({name}={raw!r}): {path} is not readable")
    return str(path)
