"""stable-baselines3 ``VecEnv`` over a ``TrackVectorEnv`` (needs the ``train`` extra).

SB3 resets ended envs within the ending step: at ``dones[i]``, ``infos[i]`` is the ended
episode's own last info (``t``, ``e_p``, ``ref_speed``, ``crash``), with its last observation in
``infos[i]["terminal_observation"]``, as SB3's ``DummyVecEnv`` gives them; the new episode's
first info is in ``reset_infos[i]``. That is Gymnasium's SAME_STEP autoreset, whose
``final_obs`` and ``final_info`` carry the ended episode. The observations are the one copy made
here: the client's arrays are read-only views of the reply, and torch wants writable ones.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv

from quadzen.vector import TrackVectorEnv


class TrackVecEnv(VecEnv):  # type: ignore[misc]
    """Wraps a ``TrackVectorEnv`` made with ``autoreset_mode=AutoresetMode.SAME_STEP``.

    ``TrackVecEnv.make(num_envs, **kwargs)`` builds both.
    """

    def __init__(self, venv: TrackVectorEnv) -> None:
        if venv.metadata["autoreset_mode"] != AutoresetMode.SAME_STEP:
            raise ValueError("TrackVecEnv needs a TrackVectorEnv with autoreset_mode=AutoresetMode.SAME_STEP")
        self.venv = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: npt.NDArray[np.float32] | None = None

    @classmethod
    def make(cls, num_envs: int, **kwargs: Any) -> TrackVecEnv:
        return cls(TrackVectorEnv(num_envs, autoreset_mode=AutoresetMode.SAME_STEP, **kwargs))

    def reset(self) -> npt.NDArray[np.float32]:
        seeds = None if all(s is None for s in self._seeds) else [int(s or 0) for s in self._seeds]
        obs, info = self.venv.reset(seed=seeds)
        self.reset_infos = [_env_info(info, i) for i in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        # Truly asynchronous: the servers step while SB3 does its own bookkeeping.
        self._actions = np.asarray(actions, dtype=np.float32)
        self.venv.step_async(self._actions)

    def step_wait(
        self,
    ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32], npt.NDArray[np.bool_], list[dict[str, Any]]]:
        if self._actions is None:
            raise RuntimeError("step_wait called before step_async")
        obs, reward, terminated, truncated, info = self.venv.step_wait()
        dones = terminated | truncated
        ended = info["_final_info"]
        final = info["final_info"]
        infos: list[dict[str, Any]] = []
        for i in range(self.num_envs):
            if ended[i]:
                d = _env_info(final, i)
                d["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                d["terminal_observation"] = info["final_obs"][i].copy()
                self.reset_infos[i] = _env_info(info, i)
            else:
                d = _env_info(info, i)
            infos.append(d)
        return obs.copy(), reward.copy(), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self.venv, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any) -> list[Any]:
        return [getattr(self.venv, method_name)(*args, **kwargs)] * len(self._indices(indices))

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: Any = None) -> list[bool]:  # type: ignore[type-arg]
        return [False] * len(self._indices(indices))

    def _indices(self, indices: Any) -> Sequence[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return list(indices)


def _env_info(info: dict[str, Any], i: int) -> dict[str, Any]:
    """Env ``i``'s row of a vector env's info, as the Python scalars SB3's loggers take."""
    return {
        "t": float(info["t"][i]),
        "e_p": float(info["e_p"][i]),
        "ref_speed": float(info["ref_speed"][i]),
        "crash": int(info["crash"][i]),
    }
