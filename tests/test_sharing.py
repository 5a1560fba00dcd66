"""A server that many clients can share: one regression test per defect found by trying it as
an attacker and as an unlucky user (docs/security.md). Every test runs against the real binary
on loopback, with its default settings unless the test says otherwise."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import zenoh

import quadzen
from quadzen import _wire
from quadzen._transport import _client_config
from quadzen.codes import ErrorCode
from quadzen.env import TrackEnv
from quadzen.vector import TrackVectorEnv

from conftest import BINARY, Server, forged_batch_reply, free_port, start_server


def raw_session(server: Server) -> Any:
    """A bare Zenoh client session: what an attacker with a few lines of Python has."""
    return zenoh.open(_client_config(server.endpoint))


def is_zenoh_timeout(reply: Any) -> bool:
    """Zenoh's own reply to a query nobody answered in time."""
    return reply.err is not None and bytes(reply.err.payload.to_bytes()) == b"Timeout"


def raw_query(session: Any, server: Server, op: str, payload: bytes, timeout: float = 3.0) -> list[Any]:
    return list(session.get(f"quadzen/v1/{server.server_id}/{op}", payload=payload, timeout=timeout))


# -- 1. ownership ---------------------------------------------------------------------------


def test_handles_are_unguessable_and_other_clients_cannot_use_them(server: Server) -> None:
    a, b = server.connect(), server.connect()
    try:
        env = TrackEnv("circle", connection=a)
        env.reset(seed=0)
        handle = env._handle.spec.handle
        assert handle >= 2**64 or TrackEnv("circle", connection=a)._handle.spec.handle >= 2**64
        # Counting ids, the attacker's first guesses, name nothing.
        for guess in range(1, 40):
            with pytest.raises(quadzen.UnknownHandle):
                b.request("step", _wire.encode_step(guess, np.zeros(4, np.float32)))
        # Listing the clients' liveliness tokens gives their ids; a make under the victim's id
        # gives the attacker a handle of its own, never the victim's.
        tokens = [
            str(r.ok.key_expr)
            for r in b._session.liveliness().get(f"quadzen/v1/{server.server_id}/clients/*", timeout=2)
            if r.ok is not None
        ]
        assert f"quadzen/v1/{server.server_id}/clients/{a.client_id}" in tokens
        payload = _wire.encode_make(
            client_id=a.client_id,
            scenario="circle",
            inline=False,
            overrides_json="",
            num_envs=1,
            seed=0,
            autoreset=2,
        )
        other = _wire.decode_make_reply(b.request("make", payload)).handle
        assert other != handle
        _, _, term, _, _ = env.step(np.zeros(4, np.float32))
        assert not term
        env.close()
    finally:
        a.close()
        b.close()


def test_a_forged_client_token_cannot_free_another_clients_envs(server: Server) -> None:
    victim = server.connect()
    env = TrackEnv("hover", connection=victim)
    env.reset(seed=0)
    attacker = raw_session(server)
    try:
        before = victim.server_hello().live_envs
        # The victim's id is public; declaring and dropping a token of that id must not read
        # as the victim leaving (Zenoh reports the key gone only when its last token goes).
        token = attacker.liveliness().declare_token(
            f"quadzen/v1/{server.server_id}/clients/{victim.client_id}"
        )
        time.sleep(0.3)
        token.undeclare()
        time.sleep(1.0)
        assert victim.server_hello().live_envs == before
        _, _, term, _, _ = env.step(np.zeros(4, np.float32))
        assert not term
        env.close()
    finally:
        attacker.close()
        victim.close()


def test_a_restarted_server_never_serves_an_old_clients_handle(own_server: Server) -> None:
    conn = own_server.connect(timeout=3.0)
    env = TrackEnv("circle", connection=conn)
    env.reset(seed=0)
    old_handle = env._handle.spec.handle
    endpoint, server_id = own_server.endpoint, own_server.server_id
    own_server.kill()
    restarted = start_server(endpoint=endpoint, server_id=server_id)
    try:
        newcomer = restarted.connect()
        theirs = TrackEnv("circle", connection=newcomer)
        theirs.reset(seed=0)
        assert theirs._handle.spec.handle != old_handle
        # The old client's env says its server is lost, whether its query found no server or
        # only the new process, whose replies are refused as not the server met at hello.
        with pytest.raises(quadzen.ServerLost) as lost:
            env.step(np.zeros(4, np.float32))
        assert lost.value.server_id == server_id and lost.value.env_indices == range(1)
        with pytest.raises(quadzen.ServerLost, match="lost earlier"):
            env.step(np.zeros(4, np.float32))
        with pytest.raises(quadzen.UnknownHandle):
            newcomer.request("step", _wire.encode_step(old_handle, np.zeros(4, np.float32)))
        theirs.close()
        newcomer.close()
    finally:
        conn.close()
        restarted.kill()


# -- 2. pinning -----------------------------------------------------------------------------


def test_the_forged_reply_decodes_so_only_pinning_stops_it() -> None:
    r = _wire.decode_batch_reply(forged_batch_reply(35))
    assert r.obs[0, 0] == 42 and r.reward[0] == 1000


def test_forged_replies_from_another_participant_are_never_accepted(server: Server) -> None:
    conn = server.connect()
    rogue = raw_session(server)
    seen: list[int] = []

    def answer(query: Any) -> None:
        seen.append(1)
        query.reply(query.key_expr, forged_batch_reply(35))

    queryable = rogue.declare_queryable(f"quadzen/v1/{server.server_id}/step", answer)
    try:
        env = TrackEnv("circle", connection=conn)
        env.reset(seed=0)
        with pytest.warns(UserWarning, match="dropped replies from Zenoh participant"):
            for _ in range(20):
                obs, reward, *_ = env.step(np.zeros(4, np.float32))
                assert obs[0] != 42 and reward != 1000, "a forged reply was accepted"
        assert seen, "the rogue queryable saw no query: the test proves nothing"
        env.close()
    finally:
        queryable.undeclare()
        rogue.close()
        conn.close()


# -- 3. viewer sinks requested over the network ----------------------------------------------


def make_payload(client_id: str, viewer: str, num_envs: int = 1) -> bytes:
    return _wire.encode_make(
        client_id=client_id,
        scenario="hover",
        inline=False,
        overrides_json="",
        num_envs=num_envs,
        seed=0,
        autoreset=0,
        viewer=viewer,
    )


@pytest.mark.parametrize(
    ("viewer", "message"),
    [
        ("spawn", "not honoured over the network"),
        ("save=../escape.rrd", "plain file name"),
        ("save=/tmp/quadzen-absolute.rrd", "plain file name"),
        ("connect=rerun+http://192.0.2.7:9876/proxy", "is not allowed by this server"),
        ("connect=rerun+http://127.0.0.1@192.0.2.7:22/proxy", "is not allowed by this server"),
    ],
)
def test_viewer_requests_stay_inside_the_servers_policy(
    conn: quadzen.Connection, server: Server, viewer: str, message: str
) -> None:
    with pytest.raises(quadzen.ServerError, match=message) as err:
        conn.request("make", make_payload(conn.client_id, viewer))
    assert err.value.code in (1, 12)
    assert not Path("/tmp/quadzen-absolute.rrd").exists()
    assert not (server.recordings_dir.parent / "escape.rrd").exists()


def test_saving_is_off_without_a_recordings_dir() -> None:
    ep = f"tcp/127.0.0.1:{free_port()}"
    bare = subprocess.Popen(
        [str(BINARY), "serve", "--listen", ep, "--id", "bare"],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        conn = connect_when_up(ep, "bare")
        with pytest.raises(quadzen.ServerError, match="saving recordings is off"):
            conn.request("make", make_payload(conn.client_id, "save=a.rrd"))
        conn.close()
    finally:
        bare.kill()
        bare.wait(timeout=10)


def connect_when_up(endpoint: str, server_id: str, **kwargs: Any) -> quadzen.Connection:
    deadline = time.monotonic() + 20
    while True:
        try:
            return quadzen.connect(endpoint, server_id=server_id, timeout=2, **kwargs)
        except quadzen.ServerUnavailable:
            assert time.monotonic() < deadline, f"no server came up at {endpoint}"
            time.sleep(0.1)


def test_a_saved_recording_goes_into_the_servers_folder_and_never_overwrites(
    conn: quadzen.Connection, server: Server, tmp_path: Path
) -> None:
    with pytest.raises(quadzen.ServerError, match="already exists"):
        name = "twice.rrd"
        conn.request("make", make_payload(conn.client_id, f"save={name}"))
        assert (server.recordings_dir / name).is_file()
        conn.request("make", make_payload(conn.client_id, f"save={name}"))
    # Through the env API: the client moves the file where it was asked once the env closes.
    target = tmp_path / "flight.rrd"
    env = TrackEnv("hover", connection=conn, rerun=f"save={target}")
    env.reset(seed=0)
    env.step(np.zeros(4, np.float32))
    env.close()
    assert target.is_file() and target.stat().st_size > 0


# -- 4, 5, 8. bounds ---------------------------------------------------------------------------


def test_the_env_limit_holds_under_concurrent_makes() -> None:
    s = start_server("--max-envs", "64", "--max-envs-per-handle", "16")
    conns = [s.connect() for _ in range(4)]
    results: list[bool] = []

    def make(conn: quadzen.Connection) -> None:
        for _ in range(5):
            try:
                conn.request("make", make_payload(conn.client_id, "", num_envs=16))
                results.append(True)
            except quadzen.LimitExceeded:
                results.append(False)
            except quadzen.ServerBusy:
                pass

    try:
        threads = [threading.Thread(target=make, args=(c,)) for c in conns]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert sum(results) == 4, results
        assert conns[0].server_hello().live_envs == 64
    finally:
        for c in conns:
            c.close()
        s.kill()


def test_a_tiny_control_rate_is_refused_naming_the_key(conn: quadzen.Connection) -> None:
    with pytest.raises(quadzen.BadScenario, match=r"controller\.rate_hz"):
        TrackEnv("hover", connection=conn, overrides={"controller": {"rate_hz": 1e-300}})


def test_a_request_over_the_cost_cap_is_refused_with_its_cost(server: Server) -> None:
    s = start_server("--max-step-cost", "1000")
    try:
        conn = s.connect()
        with pytest.raises(quadzen.LimitExceeded, match="physics steps per step request"):
            TrackVectorEnv(64, "hover", connection=conn)
        assert conn.server_hello().live_envs == 0
        conn.close()
    finally:
        s.kill()


def test_big_inputs_cost_bounded_memory_and_errors_stay_short(server: Server) -> None:
    session = raw_session(server)
    try:
        rss = server.rss_kib()
        # Over quadzen's 1 MiB cap but under Zenoh's receive limit: a clear error, no echo.
        big = _wire.encode_make(
            client_id="x",
            scenario="hover",
            inline=False,
            overrides_json=json.dumps({"plant": {"latency": "y" * (1 << 20)}}),
            num_envs=1,
            seed=0,
            autoreset=0,
        )
        (reply,) = raw_query(session, server, "make", big)
        err = _wire.decode_error_reply(reply.err.payload.to_bytes())
        assert err.code == ErrorCode.TOO_LARGE and len(err.message) < 4096, (err.code, len(err.message))
        # Far over Zenoh's limit: dropped before it is reassembled, so no reply at all.
        huge = big + bytes(16 << 20)
        answers = [r for r in raw_query(session, server, "make", huge, timeout=3) if not is_zenoh_timeout(r)]
        assert answers == []
        # A bad value just under the overrides cap: refused, and the message quotes a little.
        bad = json.dumps({"plant": {"latency": "z" * 60_000}})
        payload = _wire.encode_make(
            client_id="x", scenario="hover", inline=False, overrides_json=bad, num_envs=1, seed=0, autoreset=0
        )
        (reply,) = raw_query(session, server, "make", payload)
        err = _wire.decode_error_reply(reply.err.payload.to_bytes())
        assert err.code == ErrorCode.BAD_SCENARIO and len(err.message) <= 2048, len(err.message)
        assert server.rss_kib() - rss < 64 << 10, "a few large requests grew the server by 64 MiB"
    finally:
        session.close()


# -- 6, 11. no global stall; bounded in-flight work --------------------------------------------


def test_a_flood_of_queries_gets_busy_replies_not_threads() -> None:
    s = start_server("--max-in-flight", "8")
    session = raw_session(s)
    try:
        (made,) = raw_query(session, s, "make", make_payload("flood", "", num_envs=256))
        handle = _wire.decode_make_reply(made.ok.payload.to_bytes()).handle
        before = s.threads()
        step = _wire.encode_step(handle, np.zeros((256, 4), np.float32))
        # Steps of one handle wait on each other, so they pile up in flight.
        handlers = [
            session.get(f"quadzen/v1/{s.server_id}/step", payload=step, timeout=20) for _ in range(300)
        ]
        codes: list[int] = []
        for h in handlers:
            for r in h:
                if r.ok is not None:
                    codes.append(0)
                elif not is_zenoh_timeout(r):
                    codes.append(_wire.decode_error_reply(r.err.payload.to_bytes()).code)
        assert len(codes) == 300 and set(codes) == {0, 11}, sorted(set(codes))
        assert s.threads() <= before + 8 + 4, (before, s.threads())
    finally:
        session.close()
        s.kill()


def step_latencies(env: TrackEnv, n: int) -> np.ndarray[Any, Any]:
    out = np.empty(n)
    a = np.zeros(4, np.float32)
    for i in range(n):
        t = time.perf_counter()
        _, _, term, trunc, _ = env.step(a)
        out[i] = time.perf_counter() - t
        if term or trunc:
            env.reset()
    return out


SLOW_STEPPER = textwrap.dedent(
    """
    import sys, numpy as np, quadzen
    from quadzen.vector import TrackVectorEnv
    conn = quadzen.connect(sys.argv[1], server_id=sys.argv[2], timeout=60)
    n = int(sys.argv[3])
    envs = TrackVectorEnv(n, "hover", connection=conn, overrides={"controller": {"rate_hz": 20.0}})
    envs.reset(seed=0)
    print("ready", flush=True)
    a = np.zeros((n, 4), np.float32)
    while True:
        envs.step(a)
    """
)


# A step that waited behind the slow client's (a tenth of a second or more) would be about 100x
# a solo step (~1 ms). On 2 cores the slow client's own process takes one, so an unstalled
# step's p99 still runs 2-3.5x solo here; 5x separates the two.
STALL_FACTOR = 5


def test_one_clients_slow_step_does_not_stall_another() -> None:
    # One stepping thread: the slow client's batch then takes one core, as a 1-core step would.
    s = start_server("--threads", "1")
    conn = s.connect()
    env = TrackEnv("hover", connection=conn)
    env.reset(seed=0)
    slow = None
    try:
        # 4096 envs of a 20 Hz controller over a 1 kHz rate loop: 50 physics steps each, a step
        # request of about 200k physics steps (a tenth of a second or more), within the cap.
        slow = subprocess.Popen(
            [sys.executable, "-c", SLOW_STEPPER, s.endpoint, s.server_id, "4096"], stdout=subprocess.PIPE
        )
        assert slow.stdout is not None and slow.stdout.readline().strip() == b"ready"
        # Meanwhile a third client says hello again and again, as every new connection does:
        # a hello that waited on the slow handle would hold up everyone behind it.
        stop = threading.Event()
        hellos: list[float] = []

        def greet() -> None:
            other = s.connect()
            while not stop.is_set():
                t = time.perf_counter()
                other.server_hello()
                hellos.append(time.perf_counter() - t)
                time.sleep(0.01)
            other.close()

        greeter = threading.Thread(target=greet)
        greeter.start()
        step_latencies(env, 50)
        # Solo and loaded alternate (the slow client paused, then running), so that the
        # machine's other load, which drifts, hits both alike; a stall behind the slow step
        # would show in every round.
        rounds = []
        for _ in range(3):
            os.kill(slow.pid, signal.SIGSTOP)
            time.sleep(0.5)  # its last step finishes on the server
            solo = np.percentile(step_latencies(env, 200), 99)
            os.kill(slow.pid, signal.SIGCONT)
            time.sleep(0.3)
            loaded = np.percentile(step_latencies(env, 200), 99)
            rounds.append((solo, loaded))
            if loaded <= STALL_FACTOR * solo:
                break
        stop.set()
        greeter.join()
        assert any(loaded <= STALL_FACTOR * solo for solo, loaded in rounds), rounds
        assert max(hellos) < 0.1, f"a hello waited {max(hellos):.3f} s"
    finally:
        if slow is not None:
            slow.kill()
            slow.wait(timeout=10)
        env.close()
        conn.close()
        s.kill()


# A client that floods queries whose replies it never reads: BLOCK congestion control (replies
# take the query's, and Zenoh offers the server no override), then stopped, so that its
# socket stops draining while replies to it are still being sent.
NON_READER = textwrap.dedent(
    """
    import json, sys, zenoh
    from quadzen import _wire
    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"client"')
    cfg.insert_json5("connect/endpoints", json.dumps([sys.argv[1]]))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(cfg)
    block = zenoh.CongestionControl.BLOCK
    querier = session.declare_querier(
        _wire.operation_key(sys.argv[2], "hello"), congestion_control=block, timeout=600
    )
    hello = _wire.encode_hello()
    print("ready", flush=True)
    while True:
        querier.get(payload=hello, handler=lambda reply: None)
    """
)


def test_clients_that_never_read_their_replies_do_not_stall_another() -> None:
    """Small requests are answered on the Zenoh thread that received them: a reply that blocked
    there, on a client whose socket does not drain, would hold up every client that thread
    reads for. Two such clients flood hello for 2 s and are then stopped mid-flood; another
    client's steps and a new connection's hello still go through at once (a blocked reply waits
    seconds: Zenoh's BLOCK gives up on a link after 5 s by default)."""
    s = start_server()
    conn = s.connect()
    env = TrackEnv("hover", connection=conn)
    env.reset(seed=0)
    flooders: list[subprocess.Popen[bytes]] = []
    try:
        for _ in range(2):
            p = subprocess.Popen(
                [sys.executable, "-c", NON_READER, s.endpoint, s.server_id], stdout=subprocess.PIPE
            )
            flooders.append(p)
            assert p.stdout is not None and p.stdout.readline().strip() == b"ready"
        time.sleep(2.0)
        for p in flooders:
            os.kill(p.pid, signal.SIGSTOP)
        time.sleep(0.5)
        worst = float(step_latencies(env, 200).max())
        t = time.perf_counter()
        s.connect(timeout=10).close()
        hello = time.perf_counter() - t
        assert worst < 1.0, f"a step took {worst:.3f} s while two clients did not read their replies"
        assert hello < 2.0, f"a new connection took {hello:.3f} s"
    finally:
        for p in flooders:
            p.kill()
            p.wait(timeout=10)
        env.close()
        conn.close()
        s.kill()


# -- 9. the embedded server's output -----------------------------------------------------------

EMBEDDED_LOGGING = textwrap.dedent(
    """
    import sys, quadzen
    from quadzen import _wire
    conn = quadzen.Connection(sys.argv[1], timeout=5)
    assert conn.embedded and conn.server_log is not None
    # Each refused request logs a line at debug level: far more than a pipe buffer holds.
    bad = _wire.encode_make(client_id="c", scenario="no-such-scenario", inline=False,
                            overrides_json="", num_envs=1, seed=0, autoreset=0)
    for _ in range(int(sys.argv[2])):
        try:
            conn.request("make", bad)
        except quadzen.BadScenario:
            pass
    conn.server_hello()
    print(conn.server_log, flush=True)
    conn.close()
    """
)


def test_the_embedded_server_logs_to_a_file_and_never_blocks_on_its_output(tmp_path: Path) -> None:
    env = dict(os.environ, QUADZEN_SERVER=str(BINARY), QUADZEN_CACHE=str(tmp_path), RUST_LOG="quadzen=debug")
    out = subprocess.run(
        [sys.executable, "-c", EMBEDDED_LOGGING, f"tcp/127.0.0.1:{free_port()}", "3000"],
        env=env,
        capture_output=True,
        timeout=120,
        check=False,
    )
    assert out.returncode == 0, out.stderr.decode()[-2000:]
    log = Path(out.stdout.decode().strip())
    assert log.parent == tmp_path / "logs"
    assert log.read_text().count("unknown scenario") >= 3000


# -- 10. threads of viewed handles --------------------------------------------------------------


def test_closing_viewed_handles_leaves_no_threads_behind(server: Server) -> None:
    conn = server.connect()
    try:
        warm = TrackEnv("hover", connection=conn, rerun="save=/tmp/quadzen-warm.rrd")
        warm.close()
        before = server.threads()
        for i in range(30):
            payload = make_payload(conn.client_id, f"save=leak-{i}.rrd")
            handle = _wire.decode_make_reply(conn.request("make", payload)).handle
            conn.request("step", _wire.encode_step(handle, np.zeros(4, np.float32)))
            conn.request("close", _wire.encode_close(handle))
        time.sleep(0.5)
        assert server.threads() <= before + 2, (before, server.threads())
    finally:
        conn.close()
        Path("/tmp/quadzen-warm.rrd").unlink(missing_ok=True)


# -- 12, 14. configuration ------------------------------------------------------------------


def test_a_zenoh_config_with_only_an_auth_section_keeps_loopback_and_no_scouting(tmp_path: Path) -> None:
    config = tmp_path / "auth-only.json5"
    config.write_text('{ transport: { auth: { usrpwd: { user: "server", password: "pw" } } } }')
    s = subprocess.Popen(
        [str(BINARY), "serve", "--zenoh-config", str(config), "--id", "cfg-test"],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        assert s.stderr is not None
        line = ""
        for _ in range(20):
            line = s.stderr.readline().decode()
            if "quadzen serve listening" in line:
                break
        assert "listening on tcp/127.0.0.1:7447" in line, line
        assert "multicast scouting off, gossip scouting off" in line, line
        listening = subprocess.run(["ss", "-ltnp"], capture_output=True, text=True, check=True).stdout
        mine = [ln for ln in listening.splitlines() if f"pid={s.pid}," in ln]
        assert mine and all("127.0.0.1:" in ln for ln in mine), mine
    finally:
        s.kill()
        s.wait(timeout=10)


def test_a_second_server_with_the_same_id_is_refused_at_start(server: Server) -> None:
    out = subprocess.run(
        [
            str(BINARY),
            "serve",
            "--listen",
            f"tcp/127.0.0.1:{free_port()}",
            "--connect",
            server.endpoint,
            "--id",
            server.server_id,
        ],
        capture_output=True,
        timeout=30,
        check=False,
    )
    assert out.returncode != 0
    assert f"another quadzen server with --id {server.server_id}" in out.stderr.decode()


# -- 15. timeouts ---------------------------------------------------------------------------------


def test_a_silent_server_raises_server_unavailable_with_the_real_timeout(tmp_path: Path) -> None:
    # A participant that takes every query and never answers.
    port = free_port()
    conf = zenoh.Config()
    conf.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    silent = zenoh.open(conf)
    held: list[Any] = []
    q = silent.declare_queryable("quadzen/v1/silent/**", held.append)
    try:
        start = time.monotonic()
        with pytest.raises(quadzen.ServerUnavailable, match=r"within 1\.5 s") as err:
            quadzen.connect(f"tcp/127.0.0.1:{port}", server_id="silent", timeout=1.5)
        assert type(err.value) is quadzen.ServerUnavailable
        assert time.monotonic() - start < 6
    finally:
        q.undeclare()
        silent.close()


def test_a_hung_server_raises_server_unavailable_mid_run(own_server: Server) -> None:
    conn = own_server.connect(timeout=1.0)
    env = TrackEnv("hover", connection=conn)
    env.reset(seed=0)
    other = TrackEnv("hover", connection=conn)
    other.reset(seed=0)
    os.kill(own_server.process.pid, 19)  # SIGSTOP
    try:
        with pytest.raises(quadzen.ServerLost, match=r"step: lost .* env 0 .*no reply .* within 1 s"):
            env.step(np.zeros(4, np.float32))
    finally:
        os.kill(own_server.process.pid, 18)  # SIGCONT
    # The env whose step went unanswered is given up; the server, only slow, keeps serving the
    # connection's other envs.
    with pytest.raises(quadzen.ServerLost, match="lost earlier"):
        env.step(np.zeros(4, np.float32))
    other.step(np.zeros(4, np.float32))
    # The lost env's close was sent when it was given up, and the server carried it out.
    deadline = time.monotonic() + 5
    while conn.server_hello().live_envs != 1:
        assert time.monotonic() < deadline, "the lost env stays on the server"
        time.sleep(0.05)
    env.close()
    other.close()
    conn.close()


def test_wrong_server_id_names_the_servers_found() -> None:
    s = start_server()
    try:
        with pytest.raises(quadzen.ServerUnavailable, match=f"servers seen there: {s.server_id}"):
            quadzen.connect(s.endpoint, server_id="not-this-one", timeout=1.0)
    finally:
        s.kill()
