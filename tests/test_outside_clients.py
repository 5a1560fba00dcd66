"""The outside-client suite: quadzen used the way other libraries use a Gymnasium env.

Each test is a short real run: gymnasium's ``AsyncVectorEnv`` (fork and spawn), ``RecordVideo``,
stable-baselines3's ``SubprocVecEnv``, torchrl's ``GymEnv`` and ``GymWrapper``, and the embedded
server shared by two training processes and left behind by a killed one. Whatever may fork or
hang runs in a subprocess of its own process group with a hard timeout, so that a hang fails the
test instead of stalling the suite, and everything it started is killed on the way out."""

from __future__ import annotations

import contextlib
import json
import os
import select
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import quadzen  # noqa: F401  (registers quadzen/Track-v0)

from conftest import BINARY, Server, free_port

PY = sys.executable
#: A short hover episode: no warm-up, half a second at 55 Hz.
SHORT = {"episode": {"duration": 0.5, "warmup": 0.0}}
#: A short deterministic circle (no noise, no wind, no randomisation): ~0.3 s episodes.
SHORT_CIRCLE = {"episode": {"loops": 0.1, "warmup_loops": 0}}


# -- helpers --------------------------------------------------------------------------------


def _proc_stat(pid: int) -> list[str] | None:
    """``/proc/<pid>/stat`` after the command name: [state, ppid, pgrp, session, ...]."""
    try:
        raw = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return raw.rsplit(")", 1)[1].split()


def running(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie nobody reaped yet has exited)."""
    stat = _proc_stat(pid)
    return stat is not None and stat[0] not in ("Z", "X")


def cmdline(pid: int) -> list[str]:
    with contextlib.suppress(OSError):
        return Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace").split("\0")
    return []


def group_members(pgid: int) -> list[int]:
    """The running processes of process group ``pgid``."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            stat = _proc_stat(int(entry))
            if stat is not None and stat[0] not in ("Z", "X") and int(stat[2]) == pgid:
                found.append(int(entry))
    return found


def children(pid: int) -> list[int]:
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            stat = _proc_stat(int(entry))
            if stat is not None and stat[0] not in ("Z", "X") and int(stat[1]) == pid:
                found.append(int(entry))
    return found


def kill_group(pgid: int) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(pgid, signal.SIGKILL)


def kill_server(pid: int) -> None:
    """SIGKILL ``pid`` if it is still a running ``quadzen serve`` (never a recycled pid)."""
    if running(pid) and "serve" in cmdline(pid):
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)


def wait_until(predicate: Any, timeout: float, step: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout
    while True:
        if predicate():
            return True
        if time.monotonic() > deadline:
            return False
        time.sleep(step)


def result_of(stdout: str) -> dict[str, Any]:
    """The JSON the script printed on its ``RESULT`` line."""
    for line in stdout.splitlines():
        if line.startswith("RESULT "):
            return dict(json.loads(line.removeprefix("RESULT ")))
    raise AssertionError(f"the script printed no RESULT line:\n{stdout}")


def run_script(
    tmp_path: Path, name: str, source: str, *args: str, timeout: float, env: dict[str, str] | None = None
) -> dict[str, Any]:
    """Runs ``source`` as a file (so that spawn and forkserver workers can import it) in a
    process group of its own. A hang past ``timeout`` fails the test; every process of the group
    is killed on the way out, and any left running after a clean exit (a relay, a worker) fails
    it too."""
    script = tmp_path / f"{name}.py"
    script.write_text(textwrap.dedent(source))
    proc = subprocess.Popen(
        [PY, str(script), *args],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        env=env,
    )
    try:
        try:
            out, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            kill_group(proc.pid)
            out, err = proc.communicate(timeout=10)
            pytest.fail(f"{name} hung for over {timeout:g} s\n--- stdout\n{out}\n--- stderr\n{err[-4000:]}")
        assert proc.returncode == 0, f"{name} exited with {proc.returncode}\n{out}\n--- stderr\n{err[-4000:]}"
        # Its workers and relays go with it (a relay exits when its pipe closes).
        left = wait_until(lambda: not group_members(proc.pid), 10)
        assert left, f"{name} left processes behind: {[cmdline(p) for p in group_members(proc.pid)]}"
        # A worker's or relay's crash may not fail the run; it must not happen either.
        assert "Traceback" not in err, err[-4000:]
        if os.environ.get("QUADZEN_TEST_SHOW_STDERR"):
            print(f"--- {name} stderr\n{err}")
        return result_of(out)
    finally:
        kill_group(proc.pid)


def reference_obs(server: Server, scenario: str, seed: int, steps: int, n: int = 2) -> np.ndarray:
    """Observations (steps + 1, n, D) of ``n`` envs reset with seeds ``seed + i`` and flown with
    zero actions, on the native vector env in this process."""
    envs = gymnasium.make_vec(
        "quadzen/Track-v0",
        num_envs=n,
        vectorization_mode="vector_entry_point",
        scenario=scenario,
        endpoint=server.endpoint,
        server_id=server.server_id,
    )
    try:
        obs, _ = envs.reset(seed=seed)
        out = [np.array(obs)]
        for _ in range(steps):
            obs, *_ = envs.step(np.zeros((n, 4), np.float32))
            out.append(np.array(obs))
        return np.stack(out)
    finally:
        envs.close()


# -- 1. gymnasium AsyncVectorEnv, fork and spawn ------------------------------------------------

ASYNC = """
import json, os, sys
import gymnasium, numpy as np
import quadzen
from gymnasium.vector import AsyncVectorEnv

if __name__ == "__main__":
    endpoint, server_id, context, seed, steps = sys.argv[1:6]
    # A plain env first: Zenoh runs in this process before the workers fork (AsyncVectorEnv
    # makes a dummy env in the parent too), which is what used to hang forked workers.
    probe = gymnasium.make("quadzen/Track-v0", scenario="hover", endpoint=endpoint, server_id=server_id)
    probe.reset(seed=0)
    probe.close()
    fn = lambda: gymnasium.make("quadzen/Track-v0", scenario="hover", endpoint=endpoint, server_id=server_id)
    kwargs = {} if context == "default" else {"context": context}
    envs = AsyncVectorEnv([fn] * 2, **kwargs)
    workers = [p.pid for p in envs.processes]
    obs, info = envs.reset(seed=int(seed))
    seen = [obs.tolist()]
    for _ in range(int(steps)):
        obs, reward, term, trunc, info = envs.step(np.zeros((2, 4), np.float32))
        assert not term.any() and not trunc.any()
        seen.append(obs.tolist())
    relays = {str(w): [] for w in workers}
    for entry in filter(str.isdigit, os.listdir("/proc")):
        try:
            stat = open(f"/proc/{entry}/stat").read().rsplit(")", 1)[1].split()
            command = open(f"/proc/{entry}/cmdline").read()
        except OSError:
            continue
        if stat[1] in relays and "quadzen._relay" in command:
            relays[stat[1]].append(int(entry))
    envs.close()
    print("RESULT " + json.dumps({"obs": seen, "relays": relays, "t": info["t"].tolist()}))
"""


@pytest.mark.parametrize("context", ["default", "spawn"])
def test_async_vector_env_workers_simulate(server: Server, tmp_path: Path, context: str) -> None:
    seed, steps = 7, 20
    got = run_script(
        tmp_path,
        f"async_{context}",
        ASYNC,
        server.endpoint,
        server.server_id,
        context,
        str(seed),
        str(steps),
        timeout=60,
    )
    obs = np.array(got["obs"], dtype=np.float32)
    assert obs.shape == (steps + 1, 2, 35)
    np.testing.assert_allclose(obs, reference_obs(server, "hover", seed, steps), rtol=1e-6, atol=1e-6)
    assert np.allclose(got["t"], steps / 55.0, atol=1e-3), got["t"]
    relays = got["relays"]
    if context == "default":
        # Linux forks: each worker, forked after Zenoh started, reaches the server by a relay.
        assert all(len(r) == 1 for r in relays.values()), relays
    else:
        # A spawned worker is a fresh interpreter and connects by itself.
        assert not any(relays.values()), relays


# -- 2. RecordVideo over rgb_array ------------------------------------------------------------


def test_record_video_writes_an_mp4_of_the_episode(server: Server, tmp_path: Path) -> None:
    import imageio_ffmpeg
    from gymnasium.wrappers import RecordVideo

    env = gymnasium.make(
        "quadzen/Track-v0",
        scenario="hover",
        overrides=SHORT,
        render_mode="rgb_array",
        width=64,
        height=48,
        endpoint=server.endpoint,
        server_id=server.server_id,
    )
    assert env.spec is not None and env.spec.max_episode_steps is not None
    episode = env.spec.max_episode_steps
    assert 20 <= episode <= 40, episode
    video = RecordVideo(env, video_folder=str(tmp_path / "videos"), episode_trigger=lambda e: e == 0)
    try:
        video.reset(seed=0)
        frame = env.render()
        assert isinstance(frame, np.ndarray) and frame.shape == (48, 64, 3) and frame.dtype == np.uint8
        assert frame.std() > 0, "a uniform frame"
        steps, done = 0, False
        while not done:
            _, _, term, trunc, _ = video.step(np.zeros(4, np.float32))
            steps += 1
            done = term or trunc
            assert steps <= episode
        assert trunc and not term and steps == episode
        # The reset frame and one per step, each its own (RecordVideo keeps them in a list).
        frames = video.recorded_frames
        assert len(frames) == steps + 1
        assert all(f.shape == (48, 64, 3) and f.dtype == np.uint8 for f in frames)
        assert len({id(f) for f in frames}) == len(frames)
        assert any(not np.array_equal(frames[0], f) for f in frames[1:]), "the camera saw no motion"
    finally:
        video.close()
    files = sorted((tmp_path / "videos").glob("*.mp4"))
    assert len(files) == 1, files
    assert files[0].stat().st_size > 1000
    count, seconds = imageio_ffmpeg.count_frames_and_secs(str(files[0]))
    # At the control rate; moviepy may drop the last frame to rounding.
    assert count in (steps, steps + 1), (count, steps)
    assert seconds == pytest.approx((steps + 1) / 55.0, abs=0.1)


# -- 3. stable-baselines3 SubprocVecEnv --------------------------------------------------------

SB3 = """
import json, sys
import gymnasium, numpy as np
import quadzen
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import SubprocVecEnv

if __name__ == "__main__":
    endpoint, server_id, method, seed, steps = sys.argv[1:6]
    probe = gymnasium.make("quadzen/Track-v0", scenario="hover", endpoint=endpoint, server_id=server_id)
    probe.reset(seed=0)
    probe.close()
    fn = lambda: gymnasium.make("quadzen/Track-v0", scenario="hover", endpoint=endpoint, server_id=server_id)
    kwargs = {} if method == "default" else {"start_method": method}
    venv = SubprocVecEnv([fn, fn], **kwargs)
    venv.seed(int(seed))
    seen = [venv.reset().tolist()]
    for _ in range(int(steps)):
        obs, reward, done, infos = venv.step(np.zeros((2, 4), np.float32))
        seen.append(obs.tolist())
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=256)
    action, _ = model.predict(venv.reset(), deterministic=True)
    finite = bool(np.isfinite(action).all())
    venv.close()
    print("RESULT " + json.dumps({"obs": seen, "timesteps": model.num_timesteps, "finite": finite}))
"""


@pytest.mark.parametrize("method", ["default", "fork"])
def test_sb3_subproc_vec_env_trains(server: Server, tmp_path: Path, method: str) -> None:
    seed, steps = 11, 5
    got = run_script(
        tmp_path,
        f"sb3_{method}",
        SB3,
        server.endpoint,
        server.server_id,
        method,
        str(seed),
        str(steps),
        timeout=90,
    )
    obs = np.array(got["obs"], dtype=np.float32)
    np.testing.assert_allclose(obs, reference_obs(server, "hover", seed, steps), rtol=1e-6, atol=1e-6)
    assert got["timesteps"] >= 256 and got["finite"]


# -- 4. torchrl ---------------------------------------------------------------------------------


def test_torchrl_gym_env_passes_check_env_specs(server: Server) -> None:
    from torchrl.envs import GymEnv
    from torchrl.envs.utils import check_env_specs

    env = GymEnv("quadzen/Track-v0", scenario="hover", endpoint=server.endpoint, server_id=server.server_id)
    try:
        check_env_specs(env)
        td = env.rollout(10)
        assert td["next", "observation"].shape == (10, 35)
        assert td["next", "reward"].shape == (10, 1)
    finally:
        env.close()


def _vector(server: Server, mode: AutoresetMode, n: int = 3) -> Any:
    return gymnasium.make_vec(
        "quadzen/Track-v0",
        num_envs=n,
        vectorization_mode="vector_entry_point",
        scenario="circle",
        overrides=SHORT_CIRCLE,
        autoreset_mode=mode,
        endpoint=server.endpoint,
        server_id=server.server_id,
    )


def test_torchrl_refuses_the_default_next_step_autoreset(server: Server) -> None:
    from torchrl.envs import GymWrapper

    envs = _vector(server, AutoresetMode.NEXT_STEP)
    try:
        assert envs.autoreset_mode == AutoresetMode.NEXT_STEP
        with pytest.raises(RuntimeError, match="SAME_STEP or DISABLED"):
            GymWrapper(envs)
    finally:
        envs.close()


@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.DISABLED])
def test_torchrl_gym_wrapper_rolls_out_across_episode_ends(server: Server, mode: AutoresetMode) -> None:
    import torch
    from torchrl.envs import GymWrapper
    from torchrl.envs.utils import check_env_specs

    n, steps = 3, 40
    # The same flight by hand: the circle has no randomness, so every episode is the first one.
    plain = _vector(server, AutoresetMode.DISABLED, n)
    try:
        first, _ = plain.reset(seed=0)
        episode = [np.array(first)]
        while True:
            obs, _, term, trunc, _ = plain.step(np.zeros((n, 4), np.float32))
            episode.append(np.array(obs))
            if term.any() or trunc.any():
                assert trunc.all() and not term.any()
                break
    finally:
        plain.close()
    length = len(episode) - 1
    assert 10 <= length <= 25, length

    env = GymWrapper(_vector(server, mode, n))
    try:
        check_env_specs(env)
        zero = torch.zeros(n, 4)
        td = env.rollout(steps, policy=lambda td: td.set("action", zero), break_when_any_done=False)
    finally:
        env.close()
    assert td.batch_size == (n, steps)
    root = td["observation"].numpy()
    nxt = td["next", "observation"].numpy()
    done = td["next", "done"].squeeze(-1).numpy()
    # Each step after a reset is the hand-flown episode's step, and the step that ends an
    # episode returns that episode's final observation, not the next one's first.
    for k in range(steps):
        i = k % length
        np.testing.assert_allclose(root[:, k], np.broadcast_to(episode[i], root[:, k].shape), atol=1e-5)
        np.testing.assert_allclose(nxt[:, k], np.broadcast_to(episode[i + 1], nxt[:, k].shape), atol=1e-5)
        assert (done[:, k] == (i + 1 == length)).all(), (k, done[:, k])
    assert td["next", "truncated"].any()


# -- 5. two training processes share the embedded server ----------------------------------------

SHARE = """
import json, os, sys, time
import gymnasium, numpy as np
import quadzen

name, folder = sys.argv[1], sys.argv[2]
env = gymnasium.make("quadzen/Track-v0", scenario="hover")
conn = env.unwrapped._handle.connection
me = {"server_pid": conn.server_pid, "server_zid": conn.server_zid, "embedded": conn.embedded}
with open(os.path.join(folder, name + ".tmp"), "w") as f:
    json.dump(me, f)
os.replace(os.path.join(folder, name + ".tmp"), os.path.join(folder, name + ".json"))
env.reset(seed=0)
# Steps until the test says leave; counts the steps made after the other process has gone.
steps = after_other = 0
deadline = time.monotonic() + 60
while not os.path.exists(os.path.join(folder, name + ".leave")):
    assert time.monotonic() < deadline, "never told to leave"
    _, _, term, trunc, _ = env.step(np.zeros(4, np.float32))
    steps += 1
    after_other += os.path.exists(os.path.join(folder, "first.gone"))
    if term or trunc:
        env.reset()
env.close()
print("RESULT " + json.dumps({**me, "steps": steps, "after_other": after_other}))
"""


def _embedded_env(tmp_path: Path, endpoint: str, idle: int) -> dict[str, str]:
    return {
        **os.environ,
        "QUADZEN_CACHE": str(tmp_path / "cache"),
        "QUADZEN_ENDPOINT": endpoint,
        "QUADZEN_SERVER": str(BINARY),
        "QUADZEN_IDLE_EXIT": str(idle),
    }


def _recorded_server_pids(cache: Path) -> list[int]:
    pids = []
    for rec in (cache / "servers").glob("*.json"):
        with contextlib.suppress(OSError, ValueError, KeyError):
            pids.append(int(json.loads(rec.read_text())["pid"]))
    return pids


@pytest.fixture
def embedded_cleanup(tmp_path: Path) -> Iterator[list[int]]:
    """Kills, after the test, the process groups it lists and every embedded server recorded
    under the test's ``QUADZEN_CACHE``."""
    groups: list[int] = []
    yield groups
    for pgid in groups:
        kill_group(pgid)
    for pid in _recorded_server_pids(tmp_path / "cache"):
        kill_server(pid)


def _spawn(source: Path, *args: str, env: dict[str, str]) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [PY, str(source), *args],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        env=env,
    )


def _finish(proc: subprocess.Popen[str], name: str) -> dict[str, Any]:
    try:
        out, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        kill_group(proc.pid)
        pytest.fail(f"{name} hung; stderr: {proc.communicate()[1][-3000:]}")
    assert proc.returncode == 0, f"{name} exited with {proc.returncode}: {err[-3000:]}"
    return result_of(out)


def test_two_training_processes_share_the_embedded_server(
    tmp_path: Path, embedded_cleanup: list[int]
) -> None:
    idle, after = 2, 4.0
    env = _embedded_env(tmp_path, f"tcp/127.0.0.1:{free_port()}", idle)
    script = tmp_path / "share.py"
    script.write_text(textwrap.dedent(SHARE))
    # Started together: they race to start the server, and the start lock makes it one.
    procs = {name: _spawn(script, name, str(tmp_path), env=env) for name in ("p", "q")}
    embedded_cleanup += [p.pid for p in procs.values()]
    joined = {name: tmp_path / f"{name}.json" for name in procs}
    if not wait_until(lambda: all(f.exists() for f in joined.values()), 60):
        errs = {n: p.poll() for n, p in procs.items()}
        for p in procs.values():
            kill_group(p.pid)
        pytest.fail(
            f"not both connected within 60 s (exit codes {errs}): {procs['p'].communicate()[1][-2000:]}"
        )
    seen = {name: json.loads(f.read_text()) for name, f in joined.items()}
    starters = [name for name, s in seen.items() if s["embedded"]]
    assert len(starters) == 1, seen
    # The one that started the server leaves first: no client stops it for the others.
    first = starters[0]
    (second,) = set(procs) - {first}
    (tmp_path / f"{first}.leave").touch()
    r_first = _finish(procs[first], first)
    (tmp_path / "first.gone").touch()
    gone = time.monotonic()
    # The other trains on for twice the idle period, then finishes cleanly.
    time.sleep(after)
    assert procs[second].poll() is None, f"{second} stopped early: {procs[second].communicate()[1][-3000:]}"
    (tmp_path / f"{second}.leave").touch()
    r_second = _finish(procs[second], second)
    assert time.monotonic() - gone >= after
    assert r_second["after_other"] > 50, r_second
    # One server for both.
    assert r_first["server_zid"] == r_second["server_zid"] and r_first["server_zid"], (r_first, r_second)
    assert r_first["server_pid"] == r_second["server_pid"] and r_first["server_pid"], (r_first, r_second)
    pid = int(r_first["server_pid"])
    assert "serve" in cmdline(pid) and "--exit-when-idle" in cmdline(pid), cmdline(pid)
    # With both gone, the server goes too, by itself.
    assert wait_until(lambda: not running(pid), 20), f"server {pid} still runs 20 s after its last client"


# -- 6. a killed parent leaves the server to its idle timer --------------------------------------

KILLED = """
import json, time
import gymnasium, numpy as np
import quadzen

env = gymnasium.make("quadzen/Track-v0", scenario="hover")
conn = env.unwrapped._handle.connection
env.reset(seed=0)
env.step(np.zeros(4, np.float32))
print(json.dumps({"server_pid": conn.server_pid, "embedded": conn.embedded}), flush=True)
time.sleep(600)
"""


def test_a_killed_parent_leaves_a_server_that_exits_by_itself(
    tmp_path: Path, embedded_cleanup: list[int]
) -> None:
    env = _embedded_env(tmp_path, f"tcp/127.0.0.1:{free_port()}", 2)
    script = tmp_path / "killed.py"
    script.write_text(textwrap.dedent(KILLED))
    parent = _spawn(script, env=env)
    embedded_cleanup.append(parent.pid)
    assert parent.stdout is not None
    ready, _, _ = select.select([parent.stdout], [], [], 60)
    if not ready:
        kill_group(parent.pid)
        pytest.fail(f"the parent printed nothing in 60 s: {parent.communicate()[1][-3000:]}")
    line = parent.stdout.readline()
    assert line, f"the parent exited: {parent.communicate()[1][-3000:]}"
    info = json.loads(line)
    assert info["embedded"], info
    pid = int(info["server_pid"])
    assert running(pid) and "serve" in cmdline(pid)
    # Its own session (and group): not the parent's, so a Ctrl-C or a group kill spares it.
    assert os.getsid(pid) == pid and os.getpgid(pid) == pid
    assert os.getsid(parent.pid) != pid
    parent.send_signal(signal.SIGKILL)
    parent.wait(timeout=10)
    killed = time.monotonic()
    assert running(pid), "the server died with its parent"
    assert wait_until(lambda: not running(pid), 20), (
        f"server {pid} still runs 20 s after its parent was killed"
    )
    # Not before its idle period of 2 s.
    assert time.monotonic() - killed >= 1.0
