"""One vector env's envs over several servers: a handle on each (a shard), addressed as one.

Each request goes out to every shard at once and the replies are gathered in env order, so
the caller sees one handle of N envs. Env i is seeded ``seed + i`` whichever shard holds it,
which makes a run bit-identical to the same run on one server."""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from quadzen import _checks, _wire
from quadzen._handle import EnvHandle, PendingBatch
from quadzen.errors import BadAction, EnvClosed, InvalidArgument, QuadzenError, ServerLost

_U64 = 1 << 64
_COLUMNS = tuple(
    f.name for f in dataclasses.fields(_wire.BatchReply) if f.name not in ("num_envs", "obs_len")
)
# What two shards' make replies may differ in: everything else describes the env itself.
_PER_SHARD = {"handle", "num_envs", "viewer_status"}


def _same(a: Any, b: Any) -> bool:
    """Equality through the numpy arrays of a decoded message."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(np.array_equal(a, b))
    return bool(a == b)


class PendingGather:
    """A reset or step sent to every shard: ``wait()`` gathers the replies."""

    __slots__ = ("_owner", "_pending")

    def __init__(self, owner: ShardedHandle, pending: list[PendingBatch]) -> None:
        self._owner, self._pending = owner, pending

    def wait(self) -> _wire.BatchReply:
        return self._owner._gather(self._pending)


class ShardedHandle:
    """N envs as consecutive runs on several servers (``placement``: server id and count, in
    env order), with ``EnvHandle``'s interface."""

    def __init__(
        self,
        placement: Sequence[tuple[str, int]],
        *,
        seed: int | None,
        view_envs: Sequence[int],
        viewer: str,
        make: Callable[..., EnvHandle],
    ) -> None:
        base = 0 if seed is None else _checks.seed(seed)
        self.num_envs = sum(n for _, n in placement)
        first = placement[0][1]
        if viewer and any(i >= first for i in view_envs):
            raise InvalidArgument(
                f"render_envs={list(view_envs)!r}: a vector env spread over servers views envs of its first "
                f"server only (envs 0..{first - 1}, on {placement[0][0]!r})"
            )
        self.shards: list[EnvHandle] = []
        start = 0
        try:
            for k, (sid, n) in enumerate(placement):
                self.shards.append(
                    make(
                        num_envs=n,
                        server_id=sid,
                        seed=(base + start) % _U64,
                        first_env=start,
                        viewer=viewer if k == 0 else "",
                        view_envs=view_envs if k == 0 else (),
                    )
                )
                start += n
        except BaseException:
            self.close()
            raise
        self.spec = self.shards[0].spec
        self._agree()
        self.obs_len = self.spec.observation.shape[0]
        self._bounds = [(h.first_env, h.first_env + h.num_envs) for h in self.shards]
        self._actions = np.zeros((self.num_envs, 4), dtype=np.float32)
        self._closed = False
        # A step some shards took and others refused: the envs are out of step until a reset.
        self._torn: str | None = None

    def _agree(self) -> None:
        """The shards must describe one env: another build or scenario set on one server would
        silently make a different one."""
        first = dataclasses.asdict(self.spec)
        for h in self.shards[1:]:
            other = dataclasses.asdict(h.spec)
            differ = sorted(k for k in first if k not in _PER_SHARD and not _same(first[k], other[k]))
            if differ:
                self.close()
                raise QuadzenError(
                    f"the servers {self.shards[0].server_id!r} and {h.server_id!r} make different envs from "
                    f"the same arguments (they differ in {', '.join(differ)}): run one build of quadzen "
                    "on every server of a vector env"
                )

    @property
    def placement(self) -> list[tuple[str, range]]:
        return [(h.server_id, h.env_indices) for h in self.shards]

    @property
    def closed(self) -> bool:
        return self._closed

    # -- requests -----------------------------------------------------------------------

    def reset(
        self, seeds: Sequence[int] | None = None, mask: npt.ArrayLike | None = None
    ) -> _wire.BatchReply:
        self.check_open("reset")
        checked = None if seeds is None else _checks.seeds(seeds, "seeds")
        if checked is not None and len(checked) != self.num_envs:
            raise InvalidArgument(f"seeds: expected one per env ({self.num_envs}), got {len(checked)}")
        m = None if mask is None else np.asarray(mask)
        if m is not None and m.shape != (self.num_envs,):
            raise InvalidArgument(f"reset_mask: expected shape ({self.num_envs},), got {m.shape}")
        full = m is None or bool(np.asarray(m, dtype=bool).all())
        pending = [
            h.send_reset(None if checked is None else checked[a:b], None if m is None else m[a:b])
            for h, (a, b) in zip(self.shards, self._bounds, strict=True)
        ]
        reply = self._gather(pending)
        if full:
            self._torn = None
        return reply

    def step(self, actions: npt.ArrayLike) -> _wire.BatchReply:
        return self.send_step(actions).wait()

    def send_step(self, actions: npt.ArrayLike) -> PendingGather:
        self.check_open("step")
        if self._torn is not None:
            raise QuadzenError(f"step: {self._torn}; reset() every env before stepping again")
        a = self._checked_actions(actions)
        return PendingGather(
            self, [h.send_step(a[lo:hi]) for h, (lo, hi) in zip(self.shards, self._bounds, strict=True)]
        )

    def _checked_actions(self, actions: npt.ArrayLike) -> npt.NDArray[np.float32]:
        """The actions as N x 4 float32, checked as a whole: a NaN the server of one shard
        refused while the others stepped would put the envs out of step."""
        a = np.asarray(actions)
        if a.shape not in ((self.num_envs, 4), (self.num_envs * 4,)):
            raise InvalidArgument(
                f"action shape {a.shape} does not fit {self.num_envs} envs x 4 "
                f"(expected {(self.num_envs, 4)})"
            )
        if a.dtype != np.float32 or not a.flags.c_contiguous:
            if not np.issubdtype(a.dtype, np.number) or np.issubdtype(a.dtype, np.complexfloating):
                raise InvalidArgument(f"action must hold real numbers, got dtype {a.dtype}")
            with np.errstate(over="ignore", invalid="ignore"):
                np.copyto(self._actions.reshape(a.shape), a, casting="unsafe")
            out = self._actions
        else:
            out = a.reshape(self.num_envs, 4)
        if not np.isfinite(out).all():
            bad = int(np.flatnonzero(~np.isfinite(out).all(axis=1))[0])
            raise BadAction(
                f"action of env {bad} is not finite ({out[bad].tolist()}, after conversion to float32): "
                "nothing was stepped"
            )
        return out

    def render(self, env: int, width: int, height: int, camera: str) -> npt.NDArray[np.uint8]:
        self.check_open("render")
        for h, (lo, hi) in zip(self.shards, self._bounds, strict=True):
            if lo <= env < hi:
                return h.render(env - lo, width, height, camera)
        raise InvalidArgument(f"render: env {env} out of range 0..{self.num_envs - 1}")

    def check_open(self, op: str) -> None:
        if self._closed:
            raise EnvClosed(f"{op}: this vector env is closed (close() was called); make a new one")

    def _gather(self, pending: list[PendingBatch]) -> _wire.BatchReply:
        """Every shard's reply, in env order; the first error after all have answered."""
        replies: list[_wire.BatchReply] = []
        errors: list[tuple[EnvHandle, BaseException]] = []
        for h, p in zip(self.shards, pending, strict=True):
            try:
                replies.append(p.wait())
            except BaseException as e:
                errors.append((h, e))
        if errors:
            raise self._failed(errors, taken=len(replies))
        if len(replies) == 1:
            return replies[0]
        columns: dict[str, Any] = {}
        for name in _COLUMNS:
            col = np.concatenate([getattr(r, name) for r in replies])
            col.flags.writeable = False
            columns[name] = col
        return _wire.BatchReply(num_envs=self.num_envs, obs_len=self.obs_len, **columns)

    def _failed(self, errors: list[tuple[EnvHandle, BaseException]], taken: int) -> BaseException:
        lost = [(h, e) for h, e in errors if isinstance(e, ServerLost)]
        if lost:
            # The envs of a lost server are gone: the vector env cannot go on without them.
            survivors = [h for h in self.shards if all(h is not x for x, _ in lost)]
            self.close()
            h, gone = lost[0]
            others = "; ".join(
                f"{x.server_id} (envs {x.env_indices[0]}..{x.env_indices[-1]})" for x in survivors
            )
            also = "".join(f"; also lost {x.server_id}" for x, _ in lost[1:])
            err = ServerLost(
                f"{gone}{also}. The vector env is closed"
                + (f": the envs on the other servers were freed: {others}" if others else ""),
                h.server_id,
                h.env_indices,
            )
            err.__cause__ = gone.__cause__
            return err
        h, first = errors[0]
        if taken:
            self._torn = (
                f"the server {h.server_id!r} (envs {h.env_indices[0]}..{h.env_indices[-1]}) refused a "
                f"request the other servers carried out ({type(first).__name__}: {first})"
            )
        return first

    def close(self) -> None:
        """Frees every shard's envs; harmless to call again."""
        self._closed = True
        for h in self.shards:
            with contextlib.suppress(Exception):
                h.close()
