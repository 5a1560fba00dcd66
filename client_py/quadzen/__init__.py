"""quadzen: Gymnasium environments of a rotor-drag quadrotor, simulated by a Rust server over Zenoh.

```python
import gymnasium, quadzen
env = gymnasium.make("quadzen/Track-v0", scenario="circle")
envs = gymnasium.make_vec("quadzen/Track-v0", num_envs=64, vectorization_mode="vector_entry_point")
```
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from quadzen._transport import DEFAULT_ENDPOINT, Connection, find_server_binary
from quadzen.errors import (
    BadAction,
    BadReset,
    BadScenario,
    LimitExceeded,
    MalformedRequest,
    NeedsReset,
    PayloadTooLarge,
    QuadzenError,
    ServerError,
    ServerUnavailable,
    UnknownHandle,
    VersionMismatch,
)

__all__ = [
    "DEFAULT_ENDPOINT",
    "BadAction",
    "BadReset",
    "BadScenario",
    "Connection",
    "LimitExceeded",
    "MalformedRequest",
    "NeedsReset",
    "PayloadTooLarge",
    "QuadzenError",
    "ServerError",
    "ServerUnavailable",
    "UnknownHandle",
    "VersionMismatch",
    "connect",
    "find_server_binary",
]

__version__ = "0.1.0"


def connect(
    endpoint: str = DEFAULT_ENDPOINT, *, server_id: str = "local", timeout: float = 10.0, spawn: bool = False
) -> Connection:
    """A connection to the quadzen server at ``endpoint`` (``tcp/host:port``), to pass as
    ``connection=`` to ``gymnasium.make``/``make_vec``. ``spawn=True`` starts a local server when
    none answers on a loopback endpoint. Close it with ``.close()``."""
    return Connection(endpoint, server_id=server_id, timeout=timeout, spawn=spawn)


if "quadzen/Track-v0" not in registry:
    register(
        id="quadzen/Track-v0",
        entry_point="quadzen.env:TrackEnv",
        vector_entry_point="quadzen.vector:TrackVectorEnv",
    )
