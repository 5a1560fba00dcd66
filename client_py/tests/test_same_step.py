"""SAME_STEP autoreset as the client does it, over the fake connection of ``test_arguments``:
the ended envs' reset is asked for in the same step, and the ending step's observation and
info go to ``final_obs`` and ``final_info``, as gymnasium's ``SyncVectorEnv`` puts them."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from test_arguments import HANDLE, SPEC, FakeConnection, batch_reply, reset_vector_env

from quadzen import _wire
from quadzen.codes import Autoreset, Crash
from quadzen.vector import INFO_KEYS

D = len(SPEC.observation.names)


@pytest.fixture(autouse=True)
def make_reply(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(_wire, "decode_make_reply", lambda buf: SPEC)


@pytest.fixture
def conn() -> FakeConnection:
    return FakeConnection()


def ending_step(n: int) -> bytes:
    """Env 1 of ``n`` crashes on the ground at t = 0.7 s; the others fly on."""
    terminated = [0] * n
    terminated[1] = 1
    crash = [0] * n
    crash[1] = int(Crash.GROUND)
    return batch_reply(
        n,
        obs=[float(i + 1) for i in range(n) for _ in range(D)],
        reward=[-1.0] * n,
        terminated=terminated,
        t=[0.7] * n,
        e_p=[2.0] * n,
        ref_speed=[0.5] * n,
        crash=crash,
        privileged=[3.0] * n,
        command=[9.0] * (4 * n),
    )


def fresh_episode(n: int) -> bytes:
    """The masked reset's reply: env 1 restarted (obs -1, ref_speed 0.25, privileged 4)."""
    mask = [0] * n
    mask[1] = 1
    return batch_reply(
        n,
        obs=[-1.0 if i == 1 else 0.0 for i in range(n) for _ in range(D)],
        ref_speed=[0.25] * n,
        privileged=[4.0] * n,
        reset_mask=mask,
    )


def test_an_ended_env_is_reset_in_its_ending_step_and_its_end_kept_in_final_info(
    conn: FakeConnection,
) -> None:
    n = 3
    envs = reset_vector_env(conn, n, autoreset_mode=AutoresetMode.SAME_STEP)
    conn.replies["step"] = [ending_step(n)]
    conn.replies["reset"] = [fresh_episode(n)]
    obs, reward, term, trunc, info = envs.step(np.zeros((n, 4), np.float32))
    assert conn.ops() == ["make", "reset", "step", "reset"], "the ended env's reset went in the same step"
    assert conn.last("reset") == _wire.encode_reset(HANDLE, None, np.array([False, True, False]))
    # Reward and flags: the ending step's.
    assert term.tolist() == [False, True, False] and not trunc.any() and (reward == -1).all()
    # Observation and info: the new episode's for env 1, the step's for the others.
    assert obs[:, 0].tolist() == [1.0, -1.0, 3.0]
    assert info["t"].tolist() == pytest.approx([0.7, 0.0, 0.7])
    assert info["crash"].tolist() == [0, 0, 0] and info["e_p"].tolist() == [2.0, 0.0, 2.0]
    assert info["ref_speed"].tolist() == [0.5, 0.25, 0.5] and info["privileged"][:, 0].tolist() == [3, 4, 3]
    assert info["command"][1].tolist() == [0, 0, 0, 0] and info["_crash"].all()
    # The ended episode: its last observation and info, masked to env 1.
    assert info["_final_obs"].tolist() == [False, True, False] and info["final_obs"][1, 0] == 2.0
    assert info["_final_info"].tolist() == [False, True, False]
    final = info["final_info"]
    assert (
        final["crash"][1] == Crash.GROUND and final["t"][1] == pytest.approx(0.7) and final["e_p"][1] == 2.0
    )
    assert final["command"][1].tolist() == [9.0] * 4 and final["privileged"][1, 0] == 3.0
    for key in ("t", "e_p", "ref_speed", "crash", "privileged", "command"):
        assert final[f"_{key}"].tolist() == [False, True, False], key
    # Read-only, as every array the vector env returns.
    for arr in (obs, info["t"], info["crash"], info["_final_info"]):
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 0


def test_a_step_where_no_episode_ended_sends_no_reset(conn: FakeConnection) -> None:
    n = 2
    envs = reset_vector_env(conn, n, autoreset_mode=AutoresetMode.SAME_STEP)
    conn.replies["step"] = [batch_reply(n, t=[0.1, 0.1])]
    _, _, _, _, info = envs.step(np.zeros((n, 4), np.float32))
    assert conn.ops() == ["make", "reset", "step"]
    assert not info["_final_obs"].any() and not info["_final_info"].any()
    assert info["t"].tolist() == pytest.approx([0.1, 0.1])
    # The same keys as in a step where some env ended, so one line reads the crashes in any step.
    assert set(info["final_info"]) == {k for key in INFO_KEYS for k in (key, f"_{key}")}
    assert info["final_info"]["crash"][info["_final_info"]].size == 0


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.DISABLED])
def test_the_other_modes_report_the_end_in_info_and_send_no_reset(
    conn: FakeConnection, mode: AutoresetMode
) -> None:
    n = 3
    envs = reset_vector_env(conn, n, autoreset_mode=mode)
    conn.replies["step"] = [ending_step(n)]
    obs, _, term, _, info = envs.step(np.zeros((n, 4), np.float32))
    assert conn.ops() == ["make", "reset", "step"]
    assert term[1] and info["crash"][1] == Crash.GROUND and obs[1, 0] == 2.0
    assert "final_info" not in info and "final_obs" not in info


def test_the_server_is_asked_to_autoreset_only_in_next_step(
    conn: FakeConnection, monkeypatch: pytest.MonkeyPatch
) -> None:
    """SAME_STEP's reset is the client's: a server that reset in the ending step would overwrite
    the step's info with the new episode's."""
    asked: list[int] = []
    encode_make = _wire.encode_make

    def recording(**kwargs: Any) -> bytes:
        asked.append(kwargs["autoreset"])
        return encode_make(**kwargs)

    monkeypatch.setattr(_wire, "encode_make", recording)
    for mode in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP, AutoresetMode.DISABLED):
        reset_vector_env(conn, 2, autoreset_mode=mode)
    assert asked == [Autoreset.NEXT_STEP, Autoreset.DISABLED, Autoreset.DISABLED]
