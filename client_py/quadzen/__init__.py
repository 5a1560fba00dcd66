"""quadzen: Gymnasium environments of a rotor-drag quadrotor, simulated by a Rust server over Zenoh.

```python
import gymnasium, quadzen
env = gymnasium.make("quadzen/Track-v0", scenario="circle")
envs = gymnasium.make_vec("quadzen/Track-v0", num_envs=64, vectorization_mode="vector_entry_point")
```

How it fits together, top to bottom (each layer only calls the one below it):

- ``env.TrackEnv`` (``gymnasium.Env``) and ``vector.TrackVectorEnv`` (a native
  ``gymnasium.vector.VectorEnv``; ``sb3`` adapts it to SB3's ``VecEnv``) turn gymnasium calls
  into requests on a handle and replies into numpy arrays, without copying the columns.
- ``_handle.EnvHandle``: one server-side handle of N envs (make, reset, step, render, close),
  freed when its env is closed or garbage-collected.
- ``_transport.Connection``: the Zenoh session to one server, pinned to the participant that
  answered ``hello``; ``connect()`` makes one, and without it a shared local server is used,
  started on first use (``_embedded``) and reached through a relay from forked children
  (``_relay``).
- ``_wire``: the byte layouts, built from ``protocol.json``, which the server's protocol crate
  writes (``docs/protocol.md`` explains it); ``codes`` has its enums, ``errors`` one exception
  per server error code.
- ``compare``: flies policies against the flatness baselines and reports the paper's metrics;
  ``security``: TLS and user/password settings for ``connect``.

The server side (``server/``) is the simulation core ``quadzen-sim`` (plant, controller,
trajectories, scenarios, the RL env and its batches; no I/O), ``quadzen-protocol`` (the wire),
``quadzen-identify`` (drag identification) and the ``quadzen`` binary (the CLI, the Zenoh
node and the rerun viewer).
"""

from __future__ import annotations

import os
from importlib import metadata

import _quadzen_gymnasium
from quadzen import security
from quadzen._transport import DEFAULT_ENDPOINT, Connection, ZenohConfig, find_server_binary
from quadzen.codes import Crash
from quadzen.errors import (
    AccessDenied,
    AuthenticationFailed,
    BadAction,
    BadReset,
    BadScenario,
    EnvClosed,
    Forbidden,
    ForeignReply,
    InvalidArgument,
    InvalidArgumentType,
    LimitExceeded,
    MalformedRequest,
    NeedsReset,
    PayloadTooLarge,
    QuadzenError,
    ScenarioWarning,
    ServerBuildMismatch,
    ServerBusy,
    ServerError,
    ServerLost,
    ServerUnavailable,
    UnknownHandle,
    VersionMismatch,
    ViewerStartFailed,
)
from quadzen.fleet import ServerInfo, servers

__all__ = [
    "DEFAULT_ENDPOINT",
    "AccessDenied",
    "AuthenticationFailed",
    "BadAction",
    "BadReset",
    "BadScenario",
    "Connection",
    "Crash",
    "EnvClosed",
    "Forbidden",
    "ForeignReply",
    "InvalidArgument",
    "InvalidArgumentType",
    "LimitExceeded",
    "MalformedRequest",
    "NeedsReset",
    "PayloadTooLarge",
    "QuadzenError",
    "ScenarioWarning",
    "ServerBuildMismatch",
    "ServerBusy",
    "ServerError",
    "ServerInfo",
    "ServerLost",
    "ServerUnavailable",
    "UnknownHandle",
    "VersionMismatch",
    "ViewerStartFailed",
    "connect",
    "find_server_binary",
    "security",
    "servers",
]

# The installed distribution's version: the wheel's comes from the workspace's Cargo.toml, as does
# the server's `quadzen --version`; tests/test_packaging.py keeps client_py/pyproject.toml's equal.
try:
    __version__ = metadata.version("quadzen")
except metadata.PackageNotFoundError:  # imported from a checkout without installing it
    __version__ = "0+unknown"


def connect(
    endpoint: str = DEFAULT_ENDPOINT,
    *,
    server_id: str | None = None,
    timeout: float = 10.0,
    spawn: bool = False,
    zenoh_config: ZenohConfig | None = None,
    recordings_dir: str | os.PathLike[str] | None = None,
) -> Connection:
    """A connection to the quadzen server at ``endpoint`` (``tcp/host:port``, ``tls/host:port``),
    or to the router there with servers behind it, to pass as ``connection=`` to
    ``gymnasium.make``/``make_vec``. ``server_id`` names the server its envs use by default;
    ``None`` takes the only one there (``"local"`` among several, or none: then each env names
    its ``server_id=`` or spreads over ``servers=``). ``spawn=True`` starts a local
    server when none answers on a loopback endpoint. ``zenoh_config`` (a json5 file or a dict;
    see ``quadzen.security``) adds TLS, user/password and any other Zenoh setting.
    ``recordings_dir`` is where that server saves recordings, if it runs on this machine.
    Close it with ``.close()``."""
    return Connection(
        endpoint,
        server_id=server_id,
        timeout=timeout,
        spawn=spawn,
        zenoh_config=zenoh_config,
        recordings_dir=recordings_dir,
    )


# The ids live outside this package so that an installed wheel can register them in processes
# that never import quadzen (_quadzen_gymnasium.py says how).
_quadzen_gymnasium.register_envs()
