"""``quadzen/Track-v0``: track a reference trajectory with a rotor-drag quadrotor."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NoReturn, cast

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from gymnasium.envs.registration import EnvSpec

from quadzen import _checks, _wire
from quadzen._handle import EnvHandle, check_action_dtype, frame_options
from quadzen._transport import Connection
from quadzen._viewer import viewer_sink
from quadzen.errors import InvalidArgument

ObsType = npt.NDArray[np.float32]
ActType = npt.NDArray[np.float32]


RENDER_MODES = ["human", "rgb_array"]


def box_from_spec(spec: _wire.SpaceSpec) -> spaces.Box:
    return spaces.Box(low=np.array(spec.low), high=np.array(spec.high), dtype=np.float32)


def render_mode_checked(render_mode: str | None) -> str | None:
    if render_mode not in (None, *RENDER_MODES):
        raise ValueError(
            f"render_mode {render_mode!r}: quadzen supports None, 'human' (rerun) or 'rgb_array'"
        )
    return render_mode


def with_episode_steps(spec: EnvSpec | None, steps: int) -> EnvSpec | None:
    """``spec`` with ``max_episode_steps`` filled in: gymnasium's ``make`` sets a spec without
    one (the registration cannot know it: it depends on the scenario), and libraries read it.
    The env truncates itself at that step; a ``TimeLimit`` that ``make(env.spec)`` adds from
    it truncates at the same step."""
    if spec is None or spec.max_episode_steps is not None:
        return spec
    return dataclasses.replace(spec, max_episode_steps=steps)


def refuse_copy(env: object) -> NoReturn:
    name = type(env).__name__
    raise TypeError(
        f"a {name} cannot be copied or pickled: its state lives on the server, and a copy would step "
        f"the same envs. Make another one instead, e.g. gymnasium.make(env.spec) (a fresh handle, "
        f"reset it), or pass a function that makes it (env_fns) to the vector env or library"
    )


class ServerBacked:
    """What the single and the vector env share as views of server state: a ``spec`` that knows
    the episode length, and no copies."""

    max_episode_steps: int
    _spec: EnvSpec | None = None

    @property
    def spec(self) -> EnvSpec | None:
        return self._spec

    @spec.setter
    def spec(self, value: EnvSpec | None) -> None:
        self._spec = with_episode_steps(value, self.max_episode_steps)

    def __deepcopy__(self, memo: dict[int, Any]) -> NoReturn:
        refuse_copy(self)

    def __reduce__(self) -> NoReturn:
        refuse_copy(self)


class TrackEnv(ServerBacked, gym.Env[ObsType, ActType]):  # type: ignore[misc]
    """
    ## Description

    A quadrotor subject to rotor drag (Faessler, Franchi and Scaramuzza, RA-L 2018) flies a
    reference trajectory, simulated by a Rust server reached over Zenoh. By default the
    paper's differential-flatness controller flies it and the action is a bounded *residual*
    on the controller's command, so a zero action is exactly the baseline. The plant has what
    the controller's model leaves out: drag that grows with rotor speed, motor lag, a discrete
    rate loop with mixer saturation, and, per scenario, latency, estimate noise and wind.

    ## Action Space

    ``Box(-1, 1, (4,), float32)``, meaning set by the scenario's ``[env] action_mode``:

    | mode | index 0 | indices 1-3 |
    |---|---|---|
    | ``residual`` (default) | added to c_cmd: a x 2 m/s^2 | added to w_des: a x (1.5, 1.5, 1.0) rad/s |
    | ``ctbr`` | collective thrust over the vehicle's range | body rates: a x (10, 10, 5) rad/s |
    | ``none`` | ignored: the baseline flies | ignored |

    Values outside [-1, 1] are clipped; NaN or inf raise ``BadAction``.

    ## Observation Space

    ``Box(-inf, inf, (D,), float32)``; the server names every element in
    ``observation_names``. With the default ``[env]`` (rotation matrix, horizons 0.1, 0.3,
    0.6 s, residual mode), D = 35: position and velocity errors, the attitude, body rates, the
    reference ahead at each horizon, the last action and the baseline's command.
    ``docs/observation.md`` has the table (checked against the server's layout by a test).

    ## Rewards

    Per control step, from the true state after it:
    ``-(1.0 |e_p| + 0.05 |e_v| + 0.01 |a|^2 + 0.01 |a - a_prev|^2)``, and ``-50`` on a crash;
    the weights are the scenario's ``[env.reward]``.

    ## Starting State

    Exactly on the reference at t = 0 (position, velocity, attitude, rates, rotor thrusts),
    with the scenario's domain randomisation (``[env.randomize]``) drawn from the seed.

    ## Episode End

    - Termination: a crash (ground, leaving the arena box, or |E_p| above the limit).
    - Truncation: the scenario's end (warm-up plus duration).

    ``info``: ``t`` (simulated time, s), ``e_p`` (true |E_p|, m), ``ref_speed``
    (the reference's speed |v_ref| now, m/s), ``crash`` (a ``quadzen.Crash``
    code: 0 none, 1 ground, 2 out of bounds, 3 position error, 4 diverged), ``privileged``
    (true mass, drag, k_h, motor time constant, latency, wind; names in ``privileged_names``)
    for asymmetric critics, and
    ``command``: the rate command applied to the plant in the step, float32
    ``(c_cmd m/s^2, w_des x, y, z rad/s)`` after the action's mapping (in ``none`` mode the
    baseline's), for measuring control effort in any action mode; zero after ``reset``. No
    wall-clock values.

    ## Arguments

    ```python
    gymnasium.make("quadzen/Track-v0", scenario="circle", overrides=None, action_mode=None,
                   seed=None, endpoint=None, connection=None, server_id=None, timeout=10.0,
                   render_mode=None, rerun=None, view_run=None, recording_id=None,
                   width=480, height=480, camera="chase")
    ```

    - ``scenario``: a built-in name (``circle``, ``lemniscate``, ``circle_ramp``,
      ``lemniscate_ramp``, ``hover``, ``train_random``), a path to a ``.toml`` file, or TOML text.
    - ``overrides``: tables merged over the scenario, e.g. ``{"plant": {"latency": 0.02}}``.
    - ``action_mode``: shorthand for ``overrides={"env": {"action_mode": ...}}``.
    - ``endpoint``: a remote server (``tcp/host:7447``). Without it, the env uses a server on
      ``tcp/127.0.0.1:7447`` and starts one (``$QUADZEN_SERVER``, ``quadzen`` on PATH, or this
      repository's build) if none answers; it stops when the last env using it closes.
    - ``connection``: a ``quadzen.connect(...)`` connection to share.
    - ``server_id``: the server's ``--id``; ``None`` means the connection's, or ``"local"``
      without one. Given with ``connection``, it picks that server behind the connection's
      endpoint (a router may have several; ``docs/fleet.md``).
    - ``timeout``: seconds before a silent server raises ``ServerUnavailable``.
    - ``render_mode="human"``: the server streams the flight to a rerun viewer on this machine,
      started if none is running (rerun-sdk 0.36.3 ships it). ``rerun="save=flight.rrd"``
      saves instead; ``"connect=URL"`` streams to another viewer. See ``docs/viewer.md``.
    - ``render_mode="rgb_array"``: ``render()`` returns a ``height x width x 3`` uint8 frame
      drawn by the server (vehicle, reference, trail, ground grid), ``camera`` ``"chase"``
      (following the vehicle) or ``"fixed"`` (framing the whole reference); for
      ``RecordVideo``. ``metadata["render_fps"]`` is the control rate.
    - ``view_run``: the flight's ``<run>`` in rerun's entity tree (``world/<scene>/<run>/...``),
      1 to 64 of ``[A-Za-z0-9_.-]``; ``env0`` by default. A policy comparison names each policy.
    - ``recording_id``: the rerun recording id to log under (a fresh one by default). Envs
      given the same id write parts of one recording: ``rerun rrd merge a.rrd b.rrd > m.rrd``
      joins their saved files, and a live viewer shows them as one.

    Returned observations and ``info`` arrays are the env's own, writable numpy arrays (35
    floats are cheaper to copy than to surprise); ``info`` values are numpy scalars and
    arrays. The env cannot be copied or pickled (``TypeError``): make another one. An env
    dropped without ``close()`` frees its server envs when it is garbage-collected.

    ## Version History

    - v0: initial version.
    """

    metadata: dict[str, Any] = {"render_modes": RENDER_MODES}  # noqa: RUF012

    def __init__(
        self,
        scenario: str | Path = "circle",
        *,
        overrides: Mapping[str, Any] | None = None,
        action_mode: str | None = None,
        seed: int | None = None,
        endpoint: str | None = None,
        connection: Connection | None = None,
        server_id: str | None = None,
        timeout: float = 10.0,
        render_mode: str | None = None,
        rerun: str | None = None,
        view_run: str | None = None,
        recording_id: str | None = None,
        width: int = 480,
        height: int = 480,
        camera: str = "chase",
    ) -> None:
        render_mode = render_mode_checked(render_mode)
        self._frame = frame_options(width, height, camera)
        self._handle = EnvHandle(
            viewer=viewer_sink("human" if render_mode == "human" else None, rerun),
            view_run=view_run,
            recording_id=recording_id,
            num_envs=1,
            scenario=scenario,
            overrides=overrides,
            action_mode=action_mode,
            seed=seed,
            autoreset="disabled",
            connection=connection,
            endpoint=endpoint,
            server_id=server_id,
            timeout=timeout,
        )
        spec = self._handle.spec
        self.observation_space = cast("spaces.Space[ObsType]", box_from_spec(spec.observation))
        self.action_space = cast("spaces.Space[ActType]", box_from_spec(spec.action))
        self.observation_names: list[str] = spec.observation.names
        self.privileged_names: list[str] = spec.privileged_names
        self.control_dt: float = spec.control_dt
        self.max_episode_steps: int = spec.max_episode_steps
        #: The episode's first steps, its warm-up, which the paper's E_a leaves out.
        self.warmup_steps: int = spec.warmup_steps
        #: What is legal in the scenario but will not fly as asked (the make reply's warnings).
        self.scenario_warnings: list[str] = list(spec.warnings)
        self.scenario_name: str = spec.scenario_name
        self.metadata = {"render_modes": RENDER_MODES, "render_fps": round(1.0 / spec.control_dt)}
        self.render_mode = render_mode

    def _info(self, r: _wire.BatchReply) -> dict[str, Any]:
        return {
            "t": r.t[0],
            "e_p": r.e_p[0],
            "ref_speed": r.ref_speed[0],
            "crash": r.crash[0],
            "privileged": r.privileged[0].copy(),
            "command": r.command[0].copy(),
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[ObsType, dict[str, Any]]:
        if seed is not None:
            # Before Gymnasium's own check, which refuses numpy integers and names no range.
            seed = _checks.seed(seed, "seed")
        super().reset(seed=seed)
        if seed is None and not hasattr(self, "_seeded"):
            # Gymnasium leaves the first unseeded reset to the env: draw from its own RNG so
            # that a global np.random seed still reproduces the run.
            seed = int(self.np_random.integers(0, 2**63 - 1))
        self._seeded = True
        r = self._handle.reset(None if seed is None else [seed])
        return r.obs[0].copy(), self._info(r)

    def step(self, action: ActType) -> tuple[ObsType, float, bool, bool, dict[str, Any]]:
        a = np.asarray(action)
        if a.shape != (4,):
            check_action_dtype(a)
            raise InvalidArgument(
                f"action shape {a.shape}: this env takes one action of shape (4,) "
                "(a batch of (N, 4) is for the vector env, quadzen.vector.TrackVectorEnv)"
            )
        r = self._handle.step(a)
        return r.obs[0].copy(), float(r.reward[0]), bool(r.terminated[0]), bool(r.truncated[0]), self._info(r)

    def render(self) -> npt.NDArray[np.uint8] | None:  # type: ignore[override]
        """With ``render_mode="rgb_array"``, the frame of the vehicle now; otherwise nothing
        (with ``"human"`` the server streams every step to rerun)."""
        if self.render_mode != "rgb_array":
            return None
        width, height, camera = self._frame
        return self._handle.render(0, width, height, camera)

    def close(self) -> None:
        self._handle.close()
        super().close()
