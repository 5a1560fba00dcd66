"""What flies in a comparison: the flatness baselines, tuned ``[controller]`` tables, SB3 model
files (one, or several models of one policy) and Python callables."""

from __future__ import annotations

import json
import pickle
import sys
import zipfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

if sys.version_info >= (3, 11):
    import tomllib
else:  # the `compare` extra installs tomli there
    import tomli as tomllib

Observations = npt.NDArray[np.float32]
Actions = npt.NDArray[np.float32]
ActFn = Callable[[Observations], npt.ArrayLike]

BASELINES = ("no-drag", "drag-aware")


class PolicyError(ValueError):
    """A policy that cannot be loaded, or that answered with unusable actions."""


@dataclass(frozen=True)
class Policy:
    """A named controller: the env's ``action_mode`` it flies in, the scenario overrides it
    needs, and ``act`` mapping observations (N x D) to actions (N x 4); ``act`` is None for a
    baseline, which flies with ``action_mode="none"``."""

    name: str
    action_mode: str = "residual"
    overrides: Mapping[str, Any] = field(default_factory=dict)
    act: ActFn | None = None
    observation_dim: int | None = None
    #: The policy this one is a model of, when several models (training seeds) of one policy
    #: are compared together and aggregated (``name=run0/model.zip,run1/model.zip``).
    group: str | None = None

    def actions(self, obs: Observations) -> Actions:
        """Calls ``act`` and checks its answer: shape (N, 4) and finite."""
        n = obs.shape[0]
        if self.act is None:
            return np.zeros((n, 4), dtype=np.float32)
        try:
            a = np.asarray(self.act(obs), dtype=np.float32)
        except (TypeError, ValueError) as e:
            raise PolicyError(f"policy {self.name!r}: its actions are not a float array ({e})") from e
        if a.shape == (4,) and n == 1:
            a = a.reshape(1, 4)
        if a.shape != (n, 4):
            raise PolicyError(
                f"policy {self.name!r} returned actions of shape {a.shape} for {n} envs; expected ({n}, 4)"
            )
        if not np.isfinite(a).all():
            row = int(np.argwhere(~np.isfinite(a))[0][0])
            raise PolicyError(f"policy {self.name!r} returned a non-finite action for env {row}: {a[row]}")
        return a


def baseline(variant: str) -> Policy:
    """The flatness controller alone: ``"no-drag"`` (D = 0) or ``"drag-aware"`` (the
    scenario's coefficients, P (31)-(38) with TR (34)-(108))."""
    if variant not in BASELINES:
        raise PolicyError(f"unknown baseline {variant!r}; expected one of {', '.join(BASELINES)}")
    overrides = {"controller": {"variant": "no-drag"}} if variant == "no-drag" else {}
    return Policy(name=variant, action_mode="none", overrides=overrides)


def read_controller(path: str | Path) -> dict[str, Any]:
    """The ``[controller]`` table of a TOML file (``quadzen tune --out`` or ``identify
    --out`` writes one), as scenario overrides take it."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as e:
        raise PolicyError(f"controller file {path}: {e.strerror or e}") from e
    except tomllib.TOMLDecodeError as e:
        raise PolicyError(f"controller file {path}: not TOML ({e})") from e
    table = data.get("controller")
    if not isinstance(table, dict) or not table:
        raise PolicyError(
            f"controller file {path}: no [controller] table; expected the output of `quadzen tune --out`"
        )
    return table


def from_controller(path: str | Path, name: str | None = None) -> Policy:
    """The flatness controller alone, with the ``[controller]`` table of the TOML file at
    ``path`` laid over each scenario's (a tuned baseline: ``tuned=FILE.toml``)."""
    path = Path(path)
    table = read_controller(path)
    return Policy(name=name or path.stem, action_mode="none", overrides={"controller": table})


def from_callable(name: str, fn: ActFn, action_mode: str = "residual") -> Policy:
    """A Python callable ``fn(obs: (N, D) float32) -> (N, 4)``."""
    if not callable(fn):
        raise PolicyError(f"policy {name!r}: {fn!r} is not callable")
    return Policy(name=name, action_mode=action_mode, act=fn)


def _config(path: Path) -> dict[str, Any]:
    """The training ``config.json`` beside the model (``examples/train_residual.py``), or {}."""
    config = path.with_name("config.json")
    if not config.is_file():
        return {}
    try:
        data = json.loads(config.read_text())
    except json.JSONDecodeError as e:
        raise PolicyError(f"{config}: not a training config ({e})") from e
    if not isinstance(data, dict):
        raise PolicyError(f"{config}: not a training config (expected a JSON object)")
    return data


def _algorithm(config: Mapping[str, Any], path: Path) -> Any:
    """The SB3 class that saved the model: the config's ``algorithm``, PPO without one."""
    import stable_baselines3

    name = str(config.get("algorithm", "PPO"))
    cls = getattr(stable_baselines3, name, None)
    if cls is None:
        raise PolicyError(f"{path.with_name('config.json')}: unknown stable-baselines3 algorithm {name!r}")
    return cls


def _own_overrides(config: Mapping[str, Any], path: Path) -> dict[str, Any]:
    """What of the training overrides belongs to the policy, not to the test: the controller
    it corrects and its env interface (action bounds, observation memory), without the
    training distribution (``[env.randomize]``). Plant, trajectory and run stay the
    scenario's. A ``controller_file`` without a ``controller`` override is read (relative to
    the config's folder, then to the working directory)."""
    overrides = config.get("overrides") or {}
    own: dict[str, Any] = {}
    if "controller" in overrides:
        own["controller"] = overrides["controller"]
    elif config.get("controller_file"):
        file = Path(str(config["controller_file"]))
        beside = path.parent / file
        own["controller"] = read_controller(beside if beside.is_file() else file)
    env = {k: v for k, v in (overrides.get("env") or {}).items() if k != "randomize"}
    if env:
        own["env"] = env
    return own


def _normalizer(path: Path) -> Callable[[Observations], Observations] | None:
    """The observation normalisation of SB3's ``VecNormalize`` saved beside the model."""
    stats = path.with_name("vecnormalize.pkl")
    if not stats.is_file():
        return None
    try:
        with stats.open("rb") as f:
            vn = pickle.load(f)
        mean = np.asarray(vn.obs_rms.mean, dtype=np.float64)
        std = np.sqrt(np.asarray(vn.obs_rms.var, dtype=np.float64) + float(vn.epsilon))
        clip = float(vn.clip_obs)
        enabled = bool(vn.norm_obs)
    except Exception as e:  # unpickling can raise anything
        raise PolicyError(f"{stats}: not a stable-baselines3 VecNormalize file ({e})") from e
    if not enabled:
        return None
    return lambda obs: np.clip((obs - mean) / std, -clip, clip).astype(np.float32)


def from_sb3(path: str | Path, name: str | None = None, deterministic: bool = True) -> Policy:
    """A stable-baselines3 model file (``model.zip``). A ``vecnormalize.pkl`` beside it is
    applied to the observations. A ``config.json`` beside it (``examples/train_residual.py``
    writes one) names the algorithm and the action mode (residual without one), and its
    ``[controller]`` and ``[env]`` overrides fly with the policy: a residual trained on a
    retuned controller is compared on that controller."""
    path = Path(path)
    if not path.is_file():
        raise PolicyError(f"policy file {path}: no such file")
    if not zipfile.is_zipfile(path):
        raise PolicyError(
            f"policy file {path}: not a stable-baselines3 model (expected a .zip that SB3 saved)"
        )
    config = _config(path)
    cls = _algorithm(config, path)
    try:
        model = cls.load(str(path), device="cpu")
    except Exception as e:  # SB3 raises many kinds for a foreign zip
        raise PolicyError(
            f"policy file {path}: stable-baselines3 could not load it ({type(e).__name__}: {e})"
        ) from e
    shape = getattr(model.observation_space, "shape", None)
    if shape is None or len(shape) != 1:
        raise PolicyError(
            f"policy file {path}: observation space {model.observation_space} is not a flat Box"
        )
    action_shape = getattr(model.action_space, "shape", None)
    if action_shape != (4,):
        raise PolicyError(f"policy file {path}: action space has shape {action_shape}; quadzen needs (4,)")
    normalize = _normalizer(path)

    def act(obs: Observations) -> Actions:
        x = obs if normalize is None else normalize(obs)
        a, _ = model.predict(x, deterministic=deterministic)
        return np.asarray(a, dtype=np.float32)

    label = name or (path.parent.name if path.stem == "model" and path.parent.name else path.stem)
    mode = str(config.get("action_mode", "residual"))
    return Policy(
        name=label,
        action_mode=mode,
        overrides=_own_overrides(config, path),
        act=act,
        observation_dim=int(shape[0]),
    )


def _from_file(path: str, name: str | None) -> Policy:
    """A ``.toml`` controller table or an SB3 model file."""
    if path.endswith(".toml"):
        return from_controller(path, name=name)
    return from_sb3(path, name=name)


def resolve(spec: str | Policy | tuple[str, ActFn]) -> Policy:
    """A policy from what a user wrote: a ``Policy``, ``(name, callable)``, a baseline name,
    a model path or a ``.toml`` controller file, or ``name=`` one of those."""
    if isinstance(spec, Policy):
        return spec
    if isinstance(spec, tuple):
        return from_callable(*spec)
    if spec in BASELINES:
        return baseline(spec)
    name, sep, path = spec.partition("=")
    if sep:
        if path in BASELINES:
            return replace(baseline(path), name=name)
        return _from_file(path, name)
    return _from_file(spec, None)


def resolve_all(spec: str | Policy | tuple[str, ActFn]) -> list[Policy]:
    """As ``resolve``, and ``name=a/model.zip,b/model.zip,...``: several models of one policy
    (e.g. one per training seed), named ``name.0``, ``name.1``, ... in the order given, each
    flown on the controller its own ``config.json`` names, and aggregated as ``name``."""
    if isinstance(spec, str):
        name, sep, paths = spec.partition("=")
        files = [p.strip() for p in paths.split(",")] if sep else []
        if len(files) > 1:
            if any(not f for f in files):
                raise PolicyError(f"policy {spec!r}: an empty model path in the comma-separated list")
            return [replace(_from_file(f, f"{name}.{i}"), group=name) for i, f in enumerate(files)]
    return [resolve(spec)]
