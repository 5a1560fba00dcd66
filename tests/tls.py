"""Throw-away X.509 material for the TLS tests, made with the openssl command-line tool.

A CA, server certificates (SAN IP:127.0.0.1 and DNS:localhost, serverAuth) and client
certificates (clientAuth), all ECDSA P-256, written as PEM into a directory. rustls, which
Zenoh's TLS link uses, wants X.509 v3 with SANs for servers and TLS 1.3 for mutual TLS; these
extensions satisfy both.
"""

from __future__ import annotations

import shutil
import subprocess
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import quadzen

#: How many times a TLS connection that must open is tried. Zenoh 1.10.2's TLS link now and
#: then (a few connections in a thousand, on a loaded machine) closes a client's link just after
#: the session opened: the router logs "TX task failed: handshake not complete" (at debug level)
#: and the client, left with no link, sees no server at all. A second connection works.
ATTEMPTS = 3


def connect_retrying(
    connect: Callable[[], quadzen.Connection], what: str, attempts: int
) -> quadzen.Connection:
    """``connect()``, tried up to ``attempts`` times while it raises ``ServerUnavailable`` for a
    lost link (see ATTEMPTS), with a warning each time; a refused login or access is raised at
    once."""
    for attempt in range(1, attempts + 1):
        try:
            return connect()
        except (quadzen.AuthenticationFailed, quadzen.AccessDenied):
            raise
        except quadzen.ServerUnavailable as e:
            if attempt == attempts:
                raise
            warnings.warn(f"connection {attempt} to {what} lost: {e}", stacklevel=3)
            time.sleep(1.0)  # a server whose link went too reconnects within 1 s
    raise AssertionError("unreachable")


def openssl_version() -> str | None:
    """``openssl version``, or None when the CLI is missing or broken."""
    exe = shutil.which("openssl")
    if exe is None:
        return None
    try:
        out = subprocess.run([exe, "version"], capture_output=True, text=True, timeout=10, check=True)
    except (subprocess.SubprocessError, OSError):
        return None
    return out.stdout.strip() or None


def _openssl(*args: str, cwd: Path) -> None:
    proc = subprocess.run(["openssl", *args], cwd=cwd, capture_output=True, text=True, timeout=60)
    if proc.returncode != 0:
        raise RuntimeError(f"openssl {' '.join(args)} failed ({proc.returncode}): {proc.stderr.strip()}")


def _new_key(path: Path) -> None:
    # PKCS#8 PEM ("BEGIN PRIVATE KEY"), which rustls_pemfile reads.
    _openssl(
        "genpkey",
        "-algorithm",
        "EC",
        "-pkeyopt",
        "ec_paramgen_curve:P-256",
        "-out",
        str(path),
        cwd=path.parent,
    )


@dataclass(frozen=True)
class CertKey:
    """A certificate and its private key, PEM files."""

    certificate: Path
    private_key: Path


@dataclass(frozen=True)
class Authority:
    """A self-signed CA that signs server and client certificates into its directory."""

    directory: Path
    name: str
    certificate: Path
    private_key: Path

    @classmethod
    def create(cls, directory: Path, name: str = "quadzen-test-ca", days: int = 2) -> Authority:
        directory = directory.resolve()
        directory.mkdir(parents=True, exist_ok=True)
        key = directory / f"{name}.key"
        cert = directory / f"{name}.pem"
        _new_key(key)
        ext = directory / f"{name}.ext"
        ext.write_text(
            "[req]\ndistinguished_name = dn\nprompt = no\n[dn]\nCN = " + name + "\n"
            "[v3_ca]\nbasicConstraints = critical, CA:TRUE\nkeyUsage = critical, keyCertSign, cRLSign\n"
            "subjectKeyIdentifier = hash\n"
        )
        _openssl(
            "req",
            "-x509",
            "-new",
            "-key",
            str(key),
            "-sha256",
            "-days",
            str(days),
            "-config",
            str(ext),
            "-extensions",
            "v3_ca",
            "-out",
            str(cert),
            cwd=directory,
        )
        return cls(directory, name, cert, key)

    def issue(self, common_name: str, *, server: bool, san: str | None = None, days: int = 2) -> CertKey:
        """A leaf certificate for ``common_name``: a server one (serverAuth; subjectAltName
        ``san``, by default IP:127.0.0.1, DNS:localhost) or a client one (clientAuth)."""
        stem = f"{self.name}-{common_name}"
        key = self.directory / f"{stem}.key"
        csr = self.directory / f"{stem}.csr"
        cert = self.directory / f"{stem}.pem"
        ext = self.directory / f"{stem}.ext"
        _new_key(key)
        _openssl(
            "req",
            "-new",
            "-key",
            str(key),
            "-subj",
            f"/CN={common_name}",
            "-out",
            str(csr),
            cwd=self.directory,
        )
        lines = [
            "basicConstraints = critical, CA:FALSE",
            "keyUsage = critical, digitalSignature",
            "authorityKeyIdentifier = keyid",
            "subjectKeyIdentifier = hash",
        ]
        if server:
            lines += [
                "extendedKeyUsage = serverAuth",
                f"subjectAltName = {san or 'IP:127.0.0.1, DNS:localhost'}",
            ]
        else:
            lines += ["extendedKeyUsage = clientAuth", f"subjectAltName = DNS:{common_name}"]
        ext.write_text("[leaf]\n" + "\n".join(lines) + "\n")
        _openssl(
            "x509",
            "-req",
            "-in",
            str(csr),
            "-CA",
            str(self.certificate),
            "-CAkey",
            str(self.private_key),
            "-CAcreateserial",
            "-sha256",
            "-days",
            str(days),
            "-extfile",
            str(ext),
            "-extensions",
            "leaf",
            "-out",
            str(cert),
            cwd=self.directory,
        )
        return CertKey(cert, key)
