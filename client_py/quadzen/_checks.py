"""The client's own argument checks, run before anything is encoded or sent.

Without them a bad argument surfaces far from its cause: as a bare ``struct.error`` from the
wire encoder, a JSON ``TypeError``, an ``AttributeError``, or a server message that cannot know
which Python argument was wrong. Each check names the argument (and, inside ``overrides``,
the key path), raises ``InvalidArgument`` for a value out of range and ``InvalidArgumentType``
for a wrong type, and returns the value in the plain Python form the wire needs, so that
callers do not convert it again.
"""

from __future__ import annotations

import math
import numbers
import operator
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from quadzen.errors import InvalidArgument, InvalidArgumentType

U32_MAX = 2**32 - 1
U64_MAX = 2**64 - 1
# TOML integers are signed 64-bit: the server cannot hold a larger override.
I64_MIN, I64_MAX = -(2**63), 2**63 - 1
# Far beyond any useful wait, and far below where Zenoh's timers overflow (it calls a timeout
# past ~1.8e19 s "negative").
MAX_TIMEOUT = 1e9
F32_MAX = float(np.finfo(np.float32).max)
# numpy kinds whose ``tolist()`` gives bools, ints, floats or strs (object arrays are walked
# element by element); dates, complex and raw bytes have no place in a scenario.
_ARRAY_KINDS = "biufU"


def _describe(value: object) -> str:
    return f"{type(value).__name__} {value!r}"


def integer(value: object, name: str) -> int:
    """``value`` as a Python ``int``: anything with ``__index__`` (numpy integers too) but a
    bool, since ``True`` as a seed or a count is a slip, not 1; and not a float, which would
    be truncated silently."""
    if isinstance(value, (bool, np.bool_)):
        raise InvalidArgumentType(f"{name} must be an integer, got {_describe(value)}")
    try:
        return operator.index(value)  # type: ignore[arg-type]
    except TypeError:
        raise InvalidArgumentType(f"{name} must be an integer, got {_describe(value)}") from None


def num_envs(value: object, name: str = "num_envs") -> int:
    """The wire carries the env count as a u32; a larger one would fail in ``struct``."""
    n = integer(value, name)
    if not 1 <= n <= U32_MAX:
        raise InvalidArgument(f"{name} must be in [1, 2**32 - 1], got {n}")
    return n


def int_in_range(value: object, name: str, low: int, high: int) -> int:
    """An integer argument in ``[low, high]``, e.g. a frame side the server bounds."""
    n = integer(value, name)
    if not low <= n <= high:
        raise InvalidArgument(f"{name} must be in [{low}, {high}], got {n}")
    return n


def seed(value: object, name: str = "seed") -> int:
    """A seed as the wire's u64: a negative one must not wrap around, and one past 2**64 - 1
    would fail in ``struct`` without saying which argument it was."""
    s = integer(value, name)
    if not 0 <= s <= U64_MAX:
        raise InvalidArgument(f"{name} must be in [0, 2**64 - 1], got {s}")
    return s


def seeds(values: object, name: str = "seeds") -> list[int]:
    """One seed per env, each checked as ``seed`` and named by its index (``seeds[3]``)."""
    if isinstance(values, (str, bytes, Mapping)) or not isinstance(values, Iterable):
        raise InvalidArgumentType(f"{name} must be a sequence of integers, got {_describe(values)}")
    # An integer array is checked whole: a large batch of seeds costs no Python loop.
    if (
        isinstance(values, np.ndarray)
        and values.dtype.kind in "iu"
        and values.ndim == 1
        and (values.size == 0 or int(values.min()) >= 0)
    ):
        return [int(s) for s in values.tolist()]
    out = list(values)
    if all(type(s) is int for s in out) and (not out or (min(out) >= 0 and max(out) <= U64_MAX)):
        return out
    return [seed(s, f"{name}[{i}]") for i, s in enumerate(out)]


def vector_seeds(value: object, num_envs: int, name: str = "seed") -> tuple[int | None, list[int] | None]:
    """A vector env's ``reset(seed=...)``: ``None``, one integer (env i gets ``seed + i``) or
    one per env. Returns the integer seed (``None`` unless one was given), for Gymnasium's own
    RNG, and the per-env seeds. ``seed + i`` is checked too: near 2**64 the last envs'
    seeds would not fit the wire although the argument itself does."""
    if value is None:
        return None, None
    if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
        base = seed(value, name)
        last = base + num_envs - 1
        if last > U64_MAX:
            raise InvalidArgument(
                f"{name} must be at most 2**64 - {num_envs} for {num_envs} envs (env i is seeded with "
                f"{name} + i), got {base}"
            )
        return base, list(range(base, last + 1))
    return None, seeds(value, name)


def timeout(value: object, name: str = "timeout") -> float:
    """A timeout in seconds. Zero, negative or NaN would make every request fail at once (or
    never), with a message about the server rather than the argument."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise InvalidArgumentType(f"{name} must be a number of seconds, got {_describe(value)}")
    t = float(value)
    if not 0.0 < t <= MAX_TIMEOUT:  # NaN fails this too
        raise InvalidArgument(f"{name} must be a number of seconds in (0, {MAX_TIMEOUT:g}], got {t!r}")
    return t


def optional_str(value: object, name: str) -> str | None:
    """``None`` or a ``str``: anything else would reach the wire encoder's ``.encode()``."""
    if value is not None and not isinstance(value, str):
        raise InvalidArgumentType(f"{name} must be a str or None, got {_describe(value)}")
    return value


def server_id(value: object, name: str = "server_id") -> str | None:
    """The server id an env talks to; ``None`` means the connection's own (or ``"local"`` when
    no connection is given)."""
    sid = optional_str(value, name)
    if sid is not None and not sid:
        raise InvalidArgument(f"{name} must not be empty (None means the default)")
    return sid


def env_indices(values: object, num_envs: int, name: str) -> list[int]:
    """Env indices (e.g. the envs to view): each an integer in [0, num_envs)."""
    if isinstance(values, (str, bytes, Mapping)) or not isinstance(values, Iterable):
        raise InvalidArgumentType(f"{name} must be a sequence of env indices, got {_describe(values)}")
    out = [integer(v, f"{name}[{i}]") for i, v in enumerate(values)]
    for i, v in enumerate(out):
        if not 0 <= v < num_envs:
            raise InvalidArgument(f"{name}[{i}] must be an env index in [0, {num_envs - 1}], got {v}")
    return out


def overrides(value: object, name: str = "overrides") -> dict[str, Any]:
    """Scenario overrides as fresh, plain JSON values (so callers may add to them).

    Numpy scalars and arrays become Python values (bools stay bools, ints stay ints), since
    ``json`` refuses them. The server merges the JSON into TOML, which has no null, no NaN or
    infinity in JSON form, no integer outside 64 bits and only string keys: each of those is
    refused here, named by its key path (``overrides['plant']['latency']``), rather than by
    the server as "not valid JSON"."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise InvalidArgumentType(
            f"{name} must be a mapping of scenario tables, e.g. {{'plant': {{'latency': 0.02}}}}, "
            f"got {_describe(value)}"
        )
    return _table(value, name)


def _table(value: Mapping[Any, Any], path: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, item in value.items():
        if not isinstance(key, str):
            raise InvalidArgumentType(f"{path}: keys must be str, got {_describe(key)}")
        out[str(key)] = _json(item, f"{path}[{str(key)!r}]")
    return out


def _json(value: object, path: str) -> Any:
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in _ARRAY_KINDS + "O":
            raise InvalidArgumentType(f"{path}: numpy arrays of dtype {value.dtype} cannot be overrides")
        return _json(value.tolist(), path)
    if isinstance(value, np.generic):
        if value.dtype.kind not in _ARRAY_KINDS:
            raise InvalidArgumentType(f"{path}: numpy {value.dtype} values cannot be overrides")
        value = value.item()
    if isinstance(value, bool):
        return value
    if isinstance(value, int):
        if not I64_MIN <= value <= I64_MAX:
            raise InvalidArgument(f"{path} = {value} is outside TOML's 64-bit integer range")
        return int(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise InvalidArgument(f"{path} must be finite, got {value!r}")
        return float(value)
    if isinstance(value, str):
        return str(value)
    if isinstance(value, Mapping):
        return _table(value, path)
    if isinstance(value, (list, tuple)):
        return [_json(v, f"{path}[{i}]") for i, v in enumerate(value)]
    if value is None:
        raise InvalidArgumentType(
            f"{path} is None: TOML has no null (leave the key out to keep the scenario's)"
        )
    raise InvalidArgumentType(
        f"{path} must be a bool, int, float, str, list or mapping, got {_describe(value)}"
    )


def float32_actions(source: npt.NDArray[Any], cast: npt.NDArray[np.float32], name: str = "action") -> None:
    """Raises if a finite element of ``source`` became infinite in its float32 ``cast``.

    The server refuses infinite actions and would name an inf the caller never sent; only a
    wider float (float64, longdouble) can overflow float32, so callers run this for those."""
    if np.isfinite(cast).all():
        return
    flat_cast, flat_source = cast.reshape(-1), source.reshape(-1)
    overflowed = np.flatnonzero(np.isinf(flat_cast) & np.isfinite(flat_source))
    if overflowed.size:
        k = int(overflowed[0])
        raise InvalidArgument(
            f"{name}: env {k // 4}, element {k % 4} = {float(flat_source[k]):g} is outside float32's "
            f"range (|x| <= {F32_MAX:.7g})"
        )
