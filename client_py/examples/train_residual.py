"""Train a residual policy on top of the flatness controller with stable-baselines3 (PPO or SAC).

    python client_py/examples/train_residual.py --steps 2000000 --seed 0 --num-envs 16 --out runs/residual

The policy adds bounded corrections to the drag-aware controller's collective thrust and body
rates (``action_mode = "residual"``; a zero action is exactly the baseline). It trains on the
``train_random`` scenario: random smooth trajectories on the realistic plant, whose drag grows
with rotor speed, with motor lag, 20 ms latency, estimate noise and wind gusts, none of which the
controller models. Every episode draws a new trajectory and a new gust history from its seed.

Options for a residual on a stronger baseline (docs/results.md):

- ``--controller FILE.toml``: the ``[controller]`` table of ``quadzen tune --out`` (or
  ``identify --out``) replaces the scenario's controller; ``config.json`` names the file and
  holds the table, so ``quadzen.compare`` flies the policy on that controller.
- ``--history N --history-stride S`` and ``--integral-tau T``: the observation's memory
  (``[env] history_steps``, ``history_stride``, ``integral_tau``; docs/observation.md).
- ``--fast-trajectories``: random trajectories with a higher acceleration bound and shorter
  periods (``trajectory.a_max = 10``, ``min_period = 2``), which cover the paper's circle.
- ``--max-minutes M``: stops after M minutes of training, whatever ``--steps`` says; the
  steps actually trained go into ``config.json``.

``--out`` receives ``model.zip`` (the SB3 model), ``vecnormalize.pkl`` (the observation
statistics the policy was trained with; ``quadzen.compare`` applies them) and ``config.json``
(everything needed to repeat the run). Needs the ``train`` extra: ``pip install quadzen[train]``.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import stable_baselines3
import torch
from gymnasium.vector import AutoresetMode
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

import quadzen
from quadzen.compare.policies import read_controller
from quadzen.sb3 import TrackVecEnv
from quadzen.vector import TrackVectorEnv

SCENARIO = "train_random"

# Faster random trajectories (docs/results.md): their acceleration bound lies above the paper
# circle's 8.9 m/s^2, which the default distribution (6 m/s^2) never reaches.
FAST_TRAJECTORIES: dict[str, Any] = {"a_max": 10.0, "min_period": 2.0}

# PPO settings measured on this task (docs/results.md). The small initial log-std and SB3's
# orthogonal init (output gain 0.01) start the policy at the baseline plus little noise: a
# unit-std residual crashes the vehicle within a second and teaches nothing.
PPO_KWARGS: dict[str, Any] = {
    "n_steps": 256,
    "batch_size": 1024,
    "n_epochs": 5,
    "learning_rate": 3e-4,
    "gamma": 0.98,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.0,
    "max_grad_norm": 0.5,
    "policy_kwargs": {"net_arch": [128, 128], "log_std_init": -2.0, "activation_fn": torch.nn.Tanh},
}

# SAC, the off-policy alternative docs/results.md measured against PPO. No uniform-random
# warm-up (learning_starts = 0): random residuals of full size crash the vehicle.
SAC_KWARGS: dict[str, Any] = {
    "learning_rate": 3e-4,
    "buffer_size": 1_000_000,
    "learning_starts": 0,
    "batch_size": 256,
    "tau": 0.005,
    "gamma": 0.98,
    "train_freq": 1,
    "gradient_steps": 2,
    "policy_kwargs": {"net_arch": [128, 128], "log_std_init": -3.0},
}

ALGORITHMS: dict[str, tuple[Any, dict[str, Any]]] = {"ppo": (PPO, PPO_KWARGS), "sac": (SAC, SAC_KWARGS)}


class Progress(BaseCallback):  # type: ignore[misc]
    """A line every ``every`` seconds: steps, speed, and the episodes' mean |E_p| and crashes."""

    def __init__(self, total: int, every: float = 10.0, max_seconds: float | None = None) -> None:
        super().__init__()
        self.total = total
        self.every = every
        self.max_seconds = max_seconds
        self.stopped_early = False
        self.start = self.last = time.monotonic()
        self.e_p: list[float] = []
        self.crashes = 0
        self.episodes = 0
        self.finished = False

    def _on_step(self) -> bool:
        for info, done in zip(self.locals["infos"], self.locals["dones"], strict=True):
            self.e_p.append(info["e_p"])
            if done:
                self.episodes += 1
                self.crashes += int(info.get("TimeLimit.truncated") is False)
        now = time.monotonic()
        # PPO finishes its rollout past the total: one closing line, not one per step.
        finishing = self.num_timesteps >= self.total and not self.finished
        if now - self.last >= self.every or finishing:
            self.last = now
            self.finished = self.finished or finishing
            self.report(now - self.start)
        if self.max_seconds is not None and now - self.start >= self.max_seconds and not self.finished:
            self.stopped_early = True
            self.report(now - self.start)
            print(f"stopping: the wall-time budget of {self.max_seconds / 60:.1f} min is spent", flush=True)
            return False
        return True

    def report(self, elapsed: float) -> None:
        steps = self.num_timesteps
        mean_e = 100.0 * float(np.mean(self.e_p)) if self.e_p else float("nan")
        eta = elapsed / max(steps, 1) * (self.total - steps)
        print(
            f"{steps:>9d}/{self.total} steps  {steps / elapsed:7.0f} steps/s  "
            f"mean |E_p| {mean_e:6.2f} cm  episodes {self.episodes:4d}  crashes {self.crashes:3d}  "
            f"elapsed {elapsed / 60:5.1f} min  eta {eta / 60:5.1f} min",
            flush=True,
        )
        self.e_p.clear()


def _merge(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in extra.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def policy_overrides(
    overrides: dict[str, Any] | None,
    *,
    controller: Path | None = None,
    history: int = 0,
    history_stride: int = 1,
    integral_tau: float = 0.0,
    fast_trajectories: bool = False,
) -> dict[str, Any] | None:
    """The scenario overrides of a run: ``overrides`` with the controller table of
    ``controller``, the observation memory and the training distribution laid over."""
    extra: dict[str, Any] = {}
    if controller is not None:
        extra["controller"] = read_controller(controller)
    env: dict[str, Any] = {}
    if history:
        env |= {"history_steps": history, "history_stride": history_stride}
    if integral_tau:
        env["integral_tau"] = integral_tau
    if env:
        extra["env"] = env
    if fast_trajectories:
        extra["trajectory"] = dict(FAST_TRAJECTORIES)
    if not extra:
        return overrides
    # The options win over the same keys given in --overrides.
    return _merge(overrides or {}, extra)


def train(
    steps: int,
    seed: int,
    num_envs: int,
    out: Path,
    *,
    algorithm: str = "ppo",
    overrides: dict[str, Any] | None = None,
    controller_file: Path | None = None,
    max_minutes: float | None = None,
    hyperparameters: dict[str, Any] | None = None,
    endpoint: str | None = None,
    connection: quadzen.Connection | None = None,
) -> Path:
    """Trains, saves into ``out`` and returns the path of the model file. ``controller_file``
    only names, in ``config.json``, the file the ``controller`` override was read from.
    ``hyperparameters`` replace entries of the algorithm's settings."""
    cls, defaults = ALGORITHMS[algorithm]
    kwargs = {**defaults, **(hyperparameters or {})}
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(seed)
    venv = gym.make_vec(
        "quadzen/Track-v0",
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        scenario=SCENARIO,
        overrides=overrides,
        seed=seed,
        autoreset_mode=AutoresetMode.SAME_STEP,
        endpoint=endpoint,
        connection=connection,
    )
    if not isinstance(venv, TrackVectorEnv):  # make_vec's vector entry point gives it unwrapped
        raise TypeError(f"expected a TrackVectorEnv from make_vec, got {type(venv).__name__}")
    env = VecNormalize(VecMonitor(TrackVecEnv(venv)), norm_obs=True, norm_reward=True, gamma=kwargs["gamma"])
    model = cls("MlpPolicy", env, seed=seed, verbose=0, device="cpu", **kwargs)
    started = time.monotonic()
    progress = Progress(steps, max_seconds=None if max_minutes is None else 60.0 * max_minutes)
    model.learn(total_timesteps=steps, callback=progress)
    wall = time.monotonic() - started
    model_path = out / "model.zip"
    model.save(model_path)
    env.save(str(out / "vecnormalize.pkl"))
    config = {
        "algorithm": cls.__name__,
        "scenario": SCENARIO,
        "overrides": overrides,
        # The controller the residual corrects: the file it came from (the table itself is
        # overrides.controller, which quadzen.compare flies the policy on).
        "controller_file": None if controller_file is None else str(controller_file),
        "action_mode": "residual",
        "steps": steps,
        "trained_steps": int(model.num_timesteps),
        "max_minutes": max_minutes,
        "stopped_by_wall_time": progress.stopped_early,
        "seed": seed,
        "num_envs": num_envs,
        "hyperparameters": {k: v for k, v in kwargs.items() if k != "policy_kwargs"},
        "policy_kwargs": {
            k: v.__name__ if isinstance(v, type) else v for k, v in kwargs["policy_kwargs"].items()
        },
        "wall_time_s": round(wall, 1),
        "steps_per_s": round(model.num_timesteps / max(wall, 1e-9)),
        "command": " ".join(sys.argv) if sys.argv and sys.argv[0].endswith("train_residual.py") else None,
        "versions": {
            "quadzen": quadzen.__version__,
            "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__,
            "python": platform.python_version(),
        },
    }
    (out / "config.json").write_text(json.dumps(config, indent=2) + "\n")
    env.close()
    print(f"saved {model_path} ({wall / 60:.1f} min of training)")
    return model_path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--algo", choices=sorted(ALGORITHMS), default="ppo", help="default ppo")
    parser.add_argument("--steps", type=int, default=2_000_000, help="environment steps to train for")
    parser.add_argument("--seed", type=int, default=0, help="seeds the policy and the episode streams")
    parser.add_argument("--num-envs", type=int, default=16, help="environments stepped together")
    parser.add_argument("--out", type=Path, default=Path("runs/residual"), help="output folder")
    parser.add_argument(
        "--overrides",
        type=json.loads,
        default=None,
        help='JSON tables over the scenario, e.g. \'{"controller": {"gains": {"kp_xy": 35}}}\'; '
        "the [controller] and [env] parts define the policy and quadzen.compare applies them",
    )
    parser.add_argument(
        "--controller",
        type=Path,
        default=None,
        help="a TOML file with a [controller] table (quadzen tune --out): the baseline the residual corrects",
    )
    parser.add_argument(
        "--history", type=int, default=0, help="past observations in the observation (default 0)"
    )
    parser.add_argument(
        "--history-stride", type=int, default=1, help="control steps between them (default 1)"
    )
    parser.add_argument(
        "--integral-tau", type=float, default=0.0, help="time constant (s) of the error integral; 0 is none"
    )
    parser.add_argument(
        "--fast-trajectories",
        action="store_true",
        help=f"faster random trajectories {FAST_TRAJECTORIES}",
    )
    parser.add_argument("--max-minutes", type=float, default=None, help="stop after this much training time")
    parser.add_argument(
        "--torch-threads", type=int, default=None, help="torch's CPU threads (default: torch's own choice)"
    )
    parser.add_argument(
        "--hyperparameters",
        type=json.loads,
        default=None,
        help="JSON entries replacing the algorithm's settings, e.g. '{\"learning_rate\": 1e-4}'",
    )
    parser.add_argument("--endpoint", default=None, help="a running server (default: start one)")
    args = parser.parse_args()
    if args.torch_threads is not None:
        # On a shared machine one thread per process avoids oversubscribing the cores.
        torch.set_num_threads(args.torch_threads)
    try:
        overrides = policy_overrides(
            args.overrides,
            controller=args.controller,
            history=args.history,
            history_stride=args.history_stride,
            integral_tau=args.integral_tau,
            fast_trajectories=args.fast_trajectories,
        )
    except ValueError as e:  # PolicyError: the controller file
        parser.error(str(e))
    train(
        args.steps,
        args.seed,
        args.num_envs,
        args.out,
        algorithm=args.algo,
        overrides=overrides,
        controller_file=args.controller,
        max_minutes=args.max_minutes,
        hyperparameters=args.hyperparameters,
        endpoint=args.endpoint,
    )


if __name__ == "__main__":
    main()
