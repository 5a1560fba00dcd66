"""``quadzen/Track-v0`` as a native ``gymnasium.vector.VectorEnv``: N envs, one query a step."""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from gymnasium.error import ResetNeeded
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from quadzen import _checks, _placement, _wire
from quadzen._handle import EnvHandle, PendingBatch, frame_options
from quadzen._shards import PendingGather, ShardedHandle
from quadzen._transport import DEFAULT_ENDPOINT, Connection, acquire_shared, release_shared
from quadzen._viewer import viewer_sink
from quadzen.env import RENDER_MODES, ServerBacked, box_from_spec, render_mode_checked
from quadzen.errors import InvalidArgument, QuadzenError
from quadzen.fleet import servers as list_servers

StepReturn = tuple[
    npt.NDArray[np.float32],
    npt.NDArray[np.float32],
    npt.NDArray[np.bool_],
    npt.NDArray[np.bool_],
    dict[str, Any],
]

# The server's autoreset for each mode. SAME_STEP is done here, over a server that does not
# autoreset: the server's own same-step reset would overwrite the ending step's info (t, e_p,
# crash, ...) with the new episode's, and ``final_info`` needs both.
_SERVER_MODES = {
    AutoresetMode.NEXT_STEP: "next_step",
    AutoresetMode.SAME_STEP: "disabled",
    AutoresetMode.DISABLED: "disabled",
}
#: The info keys of every reply, each with its ``_key`` mask.
INFO_KEYS = ("t", "e_p", "ref_speed", "crash", "privileged", "command")


def autoreset_mode_checked(mode: object) -> AutoresetMode:
    """``mode`` as an ``AutoresetMode``: the enum itself, or its name or value as a string in
    any case (``"same_step"``, ``"SAME_STEP"``, ``"SameStep"``)."""
    if isinstance(mode, AutoresetMode):
        return mode
    if isinstance(mode, str):
        key = mode.strip().replace("_", "").replace("-", "").lower()
        for m in AutoresetMode:
            if key in (m.name.replace("_", "").lower(), m.value.lower()):
                return m
    names = ", ".join(f"AutoresetMode.{m.name}" for m in AutoresetMode)
    raise InvalidArgument(
        f"autoreset_mode={mode!r}: expected one of {names}, or its name as a string (e.g. 'same_step')"
    )


class TrackVectorEnv(
    ServerBacked, VectorEnv[npt.NDArray[np.float32], npt.NDArray[np.float32], npt.NDArray[Any]]
):
    """N tracking envs stepped together on the server (see ``quadzen.env.TrackEnv`` for the
    observation, action, reward and episode end of each).

    ``gymnasium.make_vec("quadzen/Track-v0", num_envs=N, vectorization_mode="vector_entry_point")``.

    Autoreset is ``NEXT_STEP`` by default (declared in ``metadata["autoreset_mode"]`` and the
    ``autoreset_mode`` attribute, as gymnasium's own vector envs do):
    the step after an episode ends resets that env, ignoring its action and returning reward 0.
    ``DISABLED`` leaves ended envs to ``reset(options={"reset_mask": mask})``.
    ``autoreset_mode=AutoresetMode.SAME_STEP`` (or ``"same_step"``) resets in the ending step,
    as gymnasium's ``SyncVectorEnv`` does: the step's reward and flags are the ending step's,
    its observation and ``info`` the new episode's first, and the ended episode's last
    observation and info are in ``info["final_obs"]`` and ``info["final_info"]`` (masks
    ``info["_final_obs"]`` and ``info["_final_info"]``; ``final_info`` holds the keys below,
    each with its mask). Unlike ``SyncVectorEnv``, the four keys are in every step's ``info``,
    all masks False where no episode ended, so that
    ``info["final_info"]["crash"][info["_final_info"]]`` reads the crashes of any step. A step
    where some env ended costs one more request (the reset of those envs).

    ``info`` holds arrays with one row per env: ``t``, ``e_p``, ``ref_speed``, ``crash``, ``privileged``
    (N x P, names in ``privileged_names``) and ``command`` (N x 4, the rate command applied in
    the step: c_cmd, w_des x, y, z; zero for an env reset without a step), each with its
    ``_name`` mask as Gymnasium expects. ``step()`` before the first ``reset()`` raises
    gymnasium's ``ResetNeeded``, as the single env does.
    Returned arrays are read-only views of the server's reply: no copies on this path, which
    carries N x 35 floats a step (``np.array(obs)`` when you need to write; SB3's wrappers copy
    anyway, while torchrl's ``GymWrapper`` warns once that the array is not writable and reads it
    correctly).

    Viewing: ``render_mode="human"`` or ``rerun="save=PATH.rrd"`` as for the single env; the
    server logs the envs in ``render_envs`` (the first by default) as runs ``env<i>``.
    ``view_run="ppo"`` names them instead: ``ppo`` for one viewed env, ``ppo-env<i>`` for
    several (1 to 64 of ``[A-Za-z0-9_.-]``). ``recording_id`` logs under that rerun recording
    id rather than a fresh one, so that vector envs of several policies, each saved to its own
    file, make one recording after ``rerun rrd merge a.rrd b.rrd > m.rrd``.

    ``render_mode="rgb_array"``: ``render()`` returns a tuple of frames, one per env in
    ``render_envs`` (``width``, ``height``, ``camera`` as for the single env).

    ``servers=`` spreads the envs over several servers behind the connection's router
    (``docs/fleet.md``): ``"all"`` usable servers, a number of them (the freest), or a list of
    ids, each taking envs in proportion to its free worker threads, in runs of consecutive
    indices (``placement``). Env i is seeded ``seed + i`` wherever it runs, so results are
    bit-identical to one server's. Every request goes to all servers at once and the replies
    are gathered in env order (into arrays of their own, read-only too). A server lost mid-run
    raises ``ServerLost`` naming it and its envs, and closes the env. Viewing shows envs of the
    first server only.

    The vector env cannot be copied or pickled (``TypeError``); one dropped without
    ``close()`` frees its server envs when it is garbage-collected.
    """

    # A step sent by step_async and not yet collected by step_wait.
    _pending: PendingBatch | PendingGather | None = None
    # The connection this env acquired for servers= without connection=, released at close.
    _acquired: Connection | None = None

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str | Path = "circle",
        *,
        overrides: Mapping[str, Any] | None = None,
        action_mode: str | None = None,
        seed: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        endpoint: str | None = None,
        connection: Connection | None = None,
        server_id: str | None = None,
        timeout: float = 10.0,
        render_mode: str | None = None,
        rerun: str | None = None,
        render_envs: Sequence[int] = (0,),
        view_run: str | None = None,
        recording_id: str | None = None,
        width: int = 480,
        height: int = 480,
        camera: str = "chase",
        servers: _placement.ServersArg | None = None,
    ) -> None:
        mode = autoreset_mode_checked(autoreset_mode)
        render_mode = render_mode_checked(render_mode)
        self._frame = frame_options(width, height, camera)
        make = functools.partial(
            EnvHandle,
            scenario=scenario,
            overrides=overrides,
            action_mode=action_mode,
            autoreset=_SERVER_MODES[mode],
            endpoint=endpoint,
            timeout=timeout,
            view_run=view_run,
            recording_id=recording_id,
        )
        viewer = viewer_sink("human" if render_mode == "human" else None, rerun)
        self._handle: EnvHandle | ShardedHandle
        if servers is None:
            self._handle = make(
                num_envs=num_envs,
                seed=seed,
                connection=connection,
                server_id=server_id,
                viewer=viewer,
                view_envs=render_envs,
            )
        else:
            self._handle = self._sharded(
                make, servers, num_envs, seed, connection, endpoint, server_id, timeout, viewer, render_envs
            )
        spec = self._handle.spec
        self.num_envs = num_envs
        self.single_observation_space = box_from_spec(spec.observation)
        self.single_action_space = box_from_spec(spec.action)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_names: list[str] = spec.observation.names
        self.privileged_names: list[str] = spec.privileged_names
        self.control_dt: float = spec.control_dt
        self.max_episode_steps: int = spec.max_episode_steps
        #: The episode's first steps, its warm-up, which the paper's E_a leaves out.
        self.warmup_steps: int = spec.warmup_steps
        #: What is legal in the scenario but will not fly as asked (the make reply's warnings).
        self.scenario_warnings: list[str] = list(spec.warnings)
        self.scenario_name: str = spec.scenario_name
        self.autoreset_mode = mode
        self.metadata = {
            "autoreset_mode": mode,
            "render_modes": RENDER_MODES,
            "render_fps": round(1.0 / spec.control_dt),
        }
        self.render_mode = render_mode
        self.render_envs = list(render_envs)
        self._all = np.ones(num_envs, dtype=bool)
        self._same_step = mode == AutoresetMode.SAME_STEP
        self._reset_done = False
        # A step where no episode ended has final_obs and final_info too, every mask False, so
        # that info["final_info"]["crash"][info["_final_info"]] reads in any step.
        self._none = np.zeros(num_envs, dtype=bool)
        self._none.flags.writeable = False

    def _sharded(
        self,
        make: functools.partial[EnvHandle],
        servers: _placement.ServersArg,
        num_envs: int,
        seed: int | None,
        connection: Connection | None,
        endpoint: str | None,
        server_id: str | None,
        timeout: float,
        viewer: str,
        render_envs: Sequence[int],
    ) -> ShardedHandle:
        if server_id is not None:
            raise InvalidArgument(
                f"server_id={server_id!r} and servers={servers!r}: pass one (server_id for one server)"
            )
        num_envs = _checks.num_envs(num_envs)
        timeout = _checks.timeout(timeout)
        conn = connection
        if conn is None:
            conn = self._acquired = acquire_shared(endpoint or DEFAULT_ENDPOINT, None, timeout, spawn=False)
        try:
            found = list_servers(conn, timeout)
            placement = _placement.choose(found, servers, num_envs, conn.endpoint)
            zids = {s.id: s.zid for s in found}
            for sid, _ in placement:
                # A link pinned to a server since restarted under its id is renewed here.
                conn.link(sid, zids[sid] or None)
            view = _checks.env_indices(
                render_envs, num_envs if viewer else _checks.U32_MAX + 1, "render_envs"
            )
            return ShardedHandle(
                placement,
                seed=seed,
                view_envs=view,
                viewer=viewer,
                make=functools.partial(make, connection=conn),
            )
        except BaseException:
            self._release()
            raise

    def _release(self) -> None:
        if self._acquired is not None:
            conn, self._acquired = self._acquired, None
            release_shared(conn)

    @property
    def placement(self) -> list[tuple[str, range]]:
        """Which server holds which envs: (server id, env indices), in env order."""
        h = self._handle
        return h.placement if isinstance(h, ShardedHandle) else [(h.server_id, h.env_indices)]

    def render(self) -> tuple[npt.NDArray[np.uint8], ...] | None:
        """With ``render_mode="rgb_array"``, one frame per env of ``render_envs``."""
        self._idle("render()")
        if self.render_mode != "rgb_array":
            return None
        width, height, camera = self._frame
        return tuple(self._handle.render(i, width, height, camera) for i in self.render_envs)

    def _info(self, r: _wire.BatchReply, mask: npt.NDArray[np.bool_] | None = None) -> dict[str, Any]:
        """The reply's info columns, each with its mask (every env unless ``mask``)."""
        every = self._all if mask is None else mask
        return {
            "t": r.t,
            "e_p": r.e_p,
            "ref_speed": r.ref_speed,
            "crash": r.crash,
            "privileged": r.privileged,
            "command": r.command,
            "_t": every,
            "_e_p": every,
            "_ref_speed": every,
            "_crash": every,
            "_privileged": every,
            "_command": every,
        }

    def reset(
        self, *, seed: int | Sequence[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[npt.NDArray[np.float32], dict[str, Any]]:
        self._idle("reset()")
        base, seeds = _checks.vector_seeds(seed, self.num_envs, "seed")
        # Gymnasium seeds the vector env's own RNG from an int only.
        super().reset(seed=base)
        mask = None if options is None else options.get("reset_mask")
        r = self._handle.reset(seeds, mask)
        self._reset_done = True
        return r.obs, self._info(r)

    def step(self, actions: npt.ArrayLike) -> StepReturn:
        if self._pending is not None or not self._reset_done:
            self._idle("step()")
        return self._result(self._handle.step(actions))

    def step_async(self, actions: npt.ArrayLike) -> None:
        """Sends a step and returns at once; ``step_wait()`` returns what ``step`` would have.
        Meanwhile the servers step and the caller computes (the next policy batch, say); no
        other call on this env may come in between (``QuadzenError``). A bad action shape or
        dtype raises here; the server's errors (NaN, an ended env) raise from ``step_wait``, after
        which the env takes calls again. ``actions`` is encoded before this returns, so the
        caller may overwrite it at once."""
        self._idle("step_async()")
        self._pending = self._handle.send_step(actions)

    def step_wait(self) -> StepReturn:
        """The result of the step ``step_async`` sent, waiting for it at most the timeout."""
        if self._pending is None:
            raise QuadzenError("step_wait() without a step_async() before it")
        pending, self._pending = self._pending, None
        return self._result(pending.wait())

    def _idle(self, call: str) -> None:
        if self._pending is not None:
            raise QuadzenError(f"{call} between step_async() and step_wait(): call step_wait() first")
        if call.startswith("step") and not self._reset_done:
            if self._handle.closed:
                self._handle.check_open(call.removesuffix("()"))
            raise ResetNeeded(f"{call} before reset(): reset the vector env first, as for the single env")

    def _result(self, r: _wire.BatchReply) -> StepReturn:
        if not self._same_step:
            return r.obs, r.reward, r.terminated, r.truncated, self._info(r)
        ended = r.terminated | r.truncated
        if not ended.any():
            info = self._info(r)
            obs, mask = r.obs, self._none
        else:
            # SyncVectorEnv's SAME_STEP: the ended envs are reset now, in the same step; what
            # their episode ended with goes into final_obs and final_info.
            ended.flags.writeable = False
            fresh = self._handle.reset(None, ended)
            obs = _rows_replaced(r.obs, fresh.obs, ended)
            info = {}
            for key in INFO_KEYS:
                info[key] = _rows_replaced(getattr(r, key), getattr(fresh, key), ended)
                info[f"_{key}"] = self._all
            mask = ended
        info["final_obs"] = r.obs
        info["_final_obs"] = mask
        info["final_info"] = self._info(r, mask)
        info["_final_info"] = mask
        return obs, r.reward, r.terminated, r.truncated, info

    def close_extras(self, **kwargs: Any) -> None:
        if self._pending is not None:
            # A step still in flight: collect it, so nothing answers into a closed handle.
            pending, self._pending = self._pending, None
            with contextlib.suppress(QuadzenError):
                pending.wait()
        self._handle.close()
        self._release()


def _rows_replaced(
    old: npt.NDArray[Any], new: npt.NDArray[Any], rows: npt.NDArray[np.bool_]
) -> npt.NDArray[Any]:
    """``old`` with the ``rows`` of ``new``, as a new read-only array (like the reply's own)."""
    out = old.copy()
    out[rows] = new[rows]
    out.flags.writeable = False
    return out
