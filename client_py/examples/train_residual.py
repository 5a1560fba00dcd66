"""Train a residual policy on top of the flatness controller with stable-baselines3 (PPO or SAC).

    python client_py/examples/train_residual.py --steps 2000000 --seed 0 --num-envs 16 --out runs/residual

The policy adds bounded corrections to the drag-aware controller's collective thrust and body
rates (``action_mode = "residual"``; a zero action is exactly the baseline). It trains on the
``train_random`` scenario: random smooth trajectories on the realistic plant, whose drag grows
with rotor speed, with motor lag, 20 ms latency, estimate noise and wind gusts, none of which the
controller models. Every episode draws a new trajectory and a new gust history from its seed.

``--out`` receives ``model.zip`` (the SB3 model), ``vecnormalize.pkl`` (the observation
statistics the policy was trained with; ``quadzen.compare`` applies them) and ``config.json``
(everything needed to repeat the run). Needs the ``train`` extra: ``pip install quadzen[train]``.
"""

from __future__ import annotations

import argparse
import json
import platform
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
from quadzen.sb3 import TrackVecEnv
from quadzen.vector import TrackVectorEnv

SCENARIO = "train_random"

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

    def __init__(self, total: int, every: float = 10.0) -> None:
        super().__init__()
        self.total = total
        self.every = every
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


def train(
    steps: int,
    seed: int,
    num_envs: int,
    out: Path,
    *,
    algorithm: str = "ppo",
    overrides: dict[str, Any] | None = None,
    endpoint: str | None = None,
    connection: quadzen.Connection | None = None,
) -> Path:
    """Trains, saves into ``out`` and returns the path of the model file."""
    cls, kwargs = ALGORITHMS[algorithm]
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
    model.learn(total_timesteps=steps, callback=Progress(steps))
    wall = time.monotonic() - started
    model_path = out / "model.zip"
    model.save(model_path)
    env.save(str(out / "vecnormalize.pkl"))
    config = {
        "algorithm": cls.__name__,
        "scenario": SCENARIO,
        "overrides": overrides,
        "action_mode": "residual",
        "steps": steps,
        "trained_steps": int(model.num_timesteps),
        "seed": seed,
        "num_envs": num_envs,
        "hyperparameters": {k: v for k, v in kwargs.items() if k != "policy_kwargs"},
        "policy_kwargs": {
            k: v.__name__ if isinstance(v, type) else v for k, v in kwargs["policy_kwargs"].items()
        },
        "wall_time_s": round(wall, 1),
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
    parser.add_argument("--endpoint", default=None, help="a running server (default: start one)")
    args = parser.parse_args()
    train(
        args.steps,
        args.seed,
        args.num_envs,
        args.out,
        algorithm=args.algo,
        overrides=args.overrides,
        endpoint=args.endpoint,
    )


if __name__ == "__main__":
    main()
