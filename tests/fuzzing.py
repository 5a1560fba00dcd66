"""A network fuzzer for `quadzen serve`: hostile queries on the six operation keys, then checks
that the server is alive, still answers, still runs a clean env, and did not grow its threads
or memory.

Used by `tests/test_fuzz.py` (a short run in the suite) and `client_py/benchmarks/fuzz_server.py`
(the command line, for long runs). What is sent is described in `docs/fuzzing.md`.

Every message is built from the outputs of `quadzen._wire`'s encoders and from
`_wire.PROTOCOL_VERSION`, then mutated as bytes, so the fuzzer follows the protocol when the
layouts change. The messages depend only on the seed and the message index; the server's replies
change which handles exist, but the fuzzer only acts on that knowledge at barriers (every
`BARRIER_EVERY` messages, with nothing in flight), so a seed sends the same stream again, apart
from the handle values the server assigns (and, after a finding, from the handles that stopped
answering, which it leaves alone at once).
"""

from __future__ import annotations

import contextlib
import json
import os
import random
import socket
import subprocess
import tempfile
import threading
import time
import uuid
from collections import Counter, deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import zenoh

import quadzen
from quadzen import _wire
from quadzen._transport import _client_config
from quadzen.env import TrackEnv
from quadzen.errors import ServerError, from_code

REPO = Path(__file__).resolve().parents[1]
OPERATIONS = ("hello", "make", "reset", "step", "close", "render")
#: Messages between barriers: drain, close the handles fuzzed makes created, re-make dead slots.
BARRIER_EVERY = 2000
#: No reply for this many queries in a row: the server has stopped answering.
MAX_SILENT_IN_A_ROW = 64
#: Findings kept with their payloads (the counts go on past it).
MAX_FINDINGS = 50
#: Messages kept for a reproducer when the server dies or stops answering.
WINDOW = 1024
# The largest request the server decodes: lengths around it take the refusal-without-allocating
# path. (Protocol version 2 had no such constant and a limit of 64 MiB.)
MAX_MESSAGE_BYTES: int = getattr(_wire, "MAX_REQUEST_BYTES", 64 << 20)
# Longest payload sent: a little over the limit, so `too_large` is exercised, but under Zenoh's
# receive limit on the server (the limit + 64 KiB), beyond which a query is dropped unanswered
# by design.
MAX_SEND = min(MAX_MESSAGE_BYTES + (16 << 10), 1 << 21)

# Built-in scenarios and overrides of the handles the fuzzer keeps (its "slots"): together they
# reach every action mode, autoreset mode, attitude form, randomisation and batch sizes from 1
# to 64, so mutated steps and resets run real envs through their paths. A name the server does
# not offer is replaced by one it does.
SLOTS: tuple[tuple[str, dict[str, Any], int, int], ...] = (
    ("circle", {}, 1, 0),
    ("train_random", {"env": {"randomize": {"drag_scale": [0.8, 1.2], "mass_scale": [0.9, 1.1]}}}, 16, 1),
    ("hover", {"env": {"action_mode": "ctbr"}}, 4, 2),
    ("lemniscate", {"env": {"action_mode": "none", "attitude": "six_d"}}, 2, 0),
    ("train_random", {}, 64, 0),
    ("circle_ramp", {"plant": {"latency": 0.05}, "controller": {"variant": "no-drag"}}, 3, 1),
)

# Scenario keys that hostile values are put under (the scenario schema, not the wire layout).
KEY_PATHS: tuple[tuple[str, ...], ...] = (
    ("name",),
    ("seed",),
    ("episode", "duration"),
    ("episode", "loops"),
    ("episode", "warmup"),
    ("episode", "warmup_loops"),
    ("vehicle", "mass"),
    ("vehicle", "motor_time_constant"),
    ("vehicle", "rotor_inertia"),
    ("plant", "preset"),
    ("plant", "latency"),
    ("plant", "drag", "kh"),
    ("plant", "drag"),
    ("plant", "drag_model"),
    ("plant", "actuation"),
    ("plant", "motor_lag"),
    ("plant", "rate_loop", "rate_hz"),
    ("plant", "rate_loop", "kp"),
    ("plant", "noise", "position"),
    ("plant", "wind", "mean"),
    ("plant", "wind", "gust_std"),
    ("plant", "wind", "gust_time_constant"),
    ("controller", "variant"),
    ("controller", "rate_hz"),
    ("controller", "drag"),
    ("controller", "gains", "kp_xy"),
    ("trajectory", "kind"),
    ("trajectory", "speed"),
    ("trajectory", "radius"),
    ("trajectory", "terms"),
    ("trajectory", "center"),
    ("trajectory", "ramp"),
    ("heading", "kind"),
    ("heading", "rate"),
    ("crash", "box_min"),
    ("crash", "max_position_error"),
    ("env", "action_mode"),
    ("env", "attitude"),
    ("env", "horizons"),
    ("env", "residual", "collective"),
    ("env", "ctbr", "rates"),
    ("env", "reward", "crash"),
    ("env", "randomize", "mass_scale"),
    ("env", "randomize", "latency"),
    ("env", "randomize", "trajectory_seed"),
    ("no_such_table", "no_such_key"),
)

# JSON number tokens as text: beyond f64, subnormal, beyond u64 and i64, very long.
NUMBERS = (
    "0",
    "-0",
    "-0.0",
    "1",
    "-1",
    "0.5",
    "3",
    "1e308",
    "-1e308",
    "1.7976931348623157e308",
    "1e309",
    "-1e309",
    "1e-300",
    "5e-324",
    "2.2250738585072014e-308",
    "9007199254740993",
    "4294967296",
    "18446744073709551615",
    "18446744073709551616",
    "-9223372036854775809",
    "1" + "0" * 400,
    "0." + "0" * 400 + "1",
    "1e99999999999",
    "123456789" * 60,
)
# Strings that look like numbers (or like nothing) where a number or an enum is expected.
NAN_LIKE = (
    "NaN",
    "nan",
    "-nan",
    "inf",
    "-inf",
    "Infinity",
    "1e999",
    "0x7ff8000000000000",
    "",
    " ",
    "null",
    "true",
    "1,5",
    "\u0661\u0662",
    "residual\u0000",
    "ctbr ",
    "six_d\n",
)
# Not JSON at all, where a value is expected.
BAD_TOKENS = ("NaN", "Infinity", "-Infinity", "undefined", "0x10", "01", "+1", ".5", "1.", "1e", "'a'", "tru")
DEPTHS = (2, 16, 64, 126, 127, 128, 129, 200, 1000, 10_000, 100_000)
# Viewer specs the server refuses: a fuzzer must not make it spawn a viewer, connect out, or
# write files (`_defuse` keeps random bytes from spelling the accepted ones).
BAD_VIEWERS = ("save=", "connect=", "=", "SPAWN", "spawn ", " connect", "save", "x" * 5000, "\u0000")
NAMES = ("", "reference", "a" * 64, "a" * 65, "a b", "r\u00e9", "x\u0000", "-", "." * 64, "\u202e" * 10)


# ---- the server's process ---------------------------------------------------------------


@dataclass(frozen=True)
class ProcStats:
    """Resident memory and thread count of a process, from /proc/PID/status."""

    rss_kib: int
    hwm_kib: int
    threads: int


def proc_stats(pid: int | None) -> ProcStats | None:
    if pid is None:
        return None
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    fields = dict(line.split(":", 1) for line in text.splitlines() if ":" in line)

    def kib(name: str) -> int:
        return int(fields.get(name, "0 kB").split()[0])

    return ProcStats(kib("VmRSS"), kib("VmHWM"), int(fields.get("Threads", "0")))


def proc_alive(pid: int | None) -> bool:
    """Whether the process runs (a dead child stays a zombie until reaped: that counts as dead)."""
    if pid is None:
        return True
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] not in ("Z", "X")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class ServerProcess:
    endpoint: str
    server_id: str
    process: subprocess.Popen[bytes]
    log: Path

    def stderr_tail(self, limit: int = 4000) -> str:
        try:
            return self.log.read_bytes()[-limit:].decode(errors="replace")
        except OSError:
            return ""


@contextlib.contextmanager
def serve(
    binary: str | None = None, *, attempts: int = 6, log_dir: Path | None = None
) -> Iterator[ServerProcess]:
    """Runs `quadzen serve` on a free loopback port for the block, and always stops it. Retries
    a start that fails (the binary may be being rebuilt)."""
    binary = binary or os.environ.get("QUADZEN_SERVER") or quadzen.find_server_binary()
    if not binary:
        raise RuntimeError("no quadzen binary: set $QUADZEN_SERVER or build it with `make build`")
    log_dir = log_dir or Path(tempfile.gettempdir())
    last = ""
    for attempt in range(attempts):
        endpoint = f"tcp/127.0.0.1:{free_port()}"
        server_id = f"fuzz-{uuid.uuid4().hex[:8]}"
        log = log_dir / f"quadzen-{server_id}.log"
        try:
            with log.open("wb") as out:
                proc = subprocess.Popen(
                    [binary, "serve", "--listen", endpoint, "--id", server_id],
                    stdin=subprocess.DEVNULL,
                    stdout=out,
                    stderr=out,
                )
        except OSError as e:
            last = f"{binary}: {e}"
            time.sleep(5.0 * (attempt + 1))
            continue
        server = ServerProcess(endpoint, server_id, proc, log)
        try:
            if _wait_ready(server):
                yield server
                return
            last = f"exited with {proc.returncode}: {server.stderr_tail()}"
        finally:
            if proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait(timeout=10)
        time.sleep(5.0 * (attempt + 1))
    raise RuntimeError(f"`quadzen serve` did not start after {attempts} attempts: {last}")


def _wait_ready(server: ServerProcess, seconds: float = 20.0) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if server.process.poll() is not None:
            return False
        try:
            quadzen.connect(server.endpoint, server_id=server.server_id, timeout=2).close()
            return True
        except quadzen.ServerUnavailable:
            time.sleep(0.05)
    return False


# ---- checks with the real client ----------------------------------------------------------


@dataclass(frozen=True)
class CleanCheck:
    ok: bool
    error: str
    live_handles: int
    live_envs: int


def clean_check(endpoint: str, server_id: str, timeout: float = 10.0, steps: int = 20) -> CleanCheck:
    """A clean `hello`, then make, reset, step and close a real env through the client."""
    try:
        conn = quadzen.connect(endpoint, server_id=server_id, timeout=timeout)
    except Exception as e:
        return CleanCheck(False, f"connect: {type(e).__name__}: {e}", -1, -1)
    try:
        hello = conn.server_hello()
        if hello.protocol_version != _wire.PROTOCOL_VERSION:
            return CleanCheck(False, f"hello: protocol version {hello.protocol_version}", -1, -1)
        env = TrackEnv("circle", connection=conn)
        try:
            env.reset(seed=0)
            for _ in range(steps):
                _, reward, terminated, _, info = env.step(np.zeros(4, np.float32))
                if terminated or not (np.isfinite(reward) and np.isfinite(info["e_p"])):
                    return CleanCheck(
                        False, f"a clean circle step: terminated={terminated} info={info}", -1, -1
                    )
        finally:
            env.close()
        return CleanCheck(True, "", hello.live_handles, hello.live_envs)
    except Exception as e:
        return CleanCheck(False, f"{type(e).__name__}: {e}", -1, -1)
    finally:
        conn.close()


# ---- messages -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Slot:
    """A handle the fuzzer keeps for steps and resets: its envs and the action width."""

    handle: int
    num_envs: int
    action_dim: int


@dataclass(frozen=True)
class Message:
    op: str
    payload: bytes | None
    kind: str
    # The kept handle the message was built for (None: another or none), and whether the
    # message is exactly as the encoder wrote it.
    handle: int | None = None
    clean: bool = False


def _u(width: int, value: int) -> bytes:
    return (value % (1 << (8 * width))).to_bytes(width, "little")


VERSION_WIDTH = len(_wire.encode_hello())
# A close request is the version and the handle.
HANDLE_BITS = 8 * (len(_wire.encode_close(0)) - VERSION_WIDTH)


def _interesting_int(rng: random.Random, width: int) -> int:
    bits = 8 * width
    return rng.choice(
        (
            0,
            1,
            2,
            (1 << (bits - 1)) - 1,
            1 << (bits - 1),
            (1 << bits) - 1,
            (1 << bits) - 2,
            rng.getrandbits(bits),
        )
        + ((1 << 32, 1 << 62, (1 << 62) + 1, MAX_MESSAGE_BYTES, MAX_MESSAGE_BYTES + 1) if width == 8 else ())
    )


def _defuse(payload: bytes) -> bytes:
    """A make must never name an accepted viewer (spawn, connect, save=): the server would start
    a process, connect out, or write a file. Breaking the words keeps the length."""
    for word, safe in ((b"spawn", b"spawN"), (b"connect", b"connecT"), (b"save=", b"savE=")):
        if word in payload:
            payload = payload.replace(word, safe)
    return payload


def _json_str(s: str) -> str:
    return json.dumps(s, ensure_ascii=False)


class Generator:
    """Turns (seed, index) into a hostile message; see `docs/fuzzing.md` for the kinds."""

    def __init__(
        self,
        rng: random.Random,
        client_id: str,
        scenarios: Sequence[str],
        slots: Sequence[Slot],
        wedged: set[int] | None = None,
        kinds: Sequence[str] | None = None,
    ) -> None:
        self.rng = rng
        self.client_id = client_id
        self.scenarios = list(scenarios) or ["circle"]
        # The kept handles; the run replaces the list at its barriers.
        self.slots = list(slots)
        # Handles that `hostile_close` closes (made again at each barrier).
        self.victims: list[Slot] = []
        # Handles whose queries went unanswered (shared with the run): a finding already, and
        # more queries on them would only wait for their timeouts.
        self.wedged = wedged if wedged is not None else set()
        # For arrays too long to draw one value at a time; seeded from the same stream.
        self.np = np.random.default_rng(rng.getrandbits(64))
        self.texts = [p.read_text() for p in sorted((REPO / "scenarios").glob("*.toml"))] or [
            'name = "x"\n[episode]\nduration = 1.0\n[trajectory]\nkind = "hover"\n'
        ]
        self.kinds: tuple[tuple[str, float, Callable[[], Message]], ...] = (
            ("random", 14, self.random_bytes),
            ("valid", 10, self.valid),
            ("mutate", 28, self.mutated),
            ("length", 10, self.forged_length),
            ("version", 5, self.version),
            ("make", 12, self.hostile_make),
            ("step", 12, self.hostile_step),
            ("reset", 6, self.hostile_reset),
            ("close", 3, self.hostile_close),
            ("render", 3, self.hostile_render),
        )
        if kinds:
            unknown = set(kinds) - {k for k, _, _ in self.kinds}
            if unknown:
                raise ValueError(
                    f"unknown message kinds {sorted(unknown)}; known: {[k for k, _, _ in self.kinds]}"
                )
            self.kinds = tuple(k for k in self.kinds if k[0] in kinds)
        self.weights = [w for _, w, _ in self.kinds]

    def next(self) -> Message:
        rng = self.rng
        _, _, make = rng.choices(self.kinds, weights=self.weights)[0]
        msg = make()
        r = rng.random()
        if r < 0.05:
            # Another operation's bytes on this key: every decoder sees every layout.
            msg = Message(rng.choice(OPERATIONS), msg.payload, msg.kind + "+cross")
        elif r < 0.055:
            msg = Message(msg.op, None, msg.kind + "+nopayload")
        if msg.payload is not None and len(msg.payload) > MAX_SEND:
            msg = Message(msg.op, msg.payload[:MAX_SEND], msg.kind + "+cut", msg.handle)
        if msg.op == "make" and msg.payload is not None:
            msg = Message(msg.op, _defuse(msg.payload), msg.kind, msg.handle, msg.clean)
        return msg

    # -- sizes and bytes ---------------------------------------------------------------------

    def big(self) -> int:
        """The length of a long string: mostly 1000, rarely 64 KiB or 1 MiB."""
        r = self.rng.random()
        return 1 << 20 if r < 0.01 else 65_536 if r < 0.1 else 1000

    def length(self) -> int:
        r = self.rng.random()
        if r < 0.002:
            return self.rng.randint(64 << 10, 1 << 20)
        if r < 0.05:
            return self.rng.randint(0, 8192)
        if r < 0.4:
            return self.rng.randint(0, 512)
        return self.rng.randint(0, 48)

    def random_bytes(self) -> Message:
        rng = self.rng
        op = rng.choice(OPERATIONS)
        body = rng.randbytes(self.length())
        if rng.random() < 0.5 and len(body) >= VERSION_WIDTH:
            # A right version in front gets past the version check into the decoder.
            body = _u(VERSION_WIDTH, _wire.PROTOCOL_VERSION) + body[VERSION_WIDTH:]
        return Message(op, body, "random")

    # -- valid messages --------------------------------------------------------------------------

    def slot(self) -> Slot:
        """A kept handle. Only mutated closes (rarely) close one, so most of a window's steps and
        resets run real envs."""
        s = self.slots[self.rng.randrange(len(self.slots))]
        return self.slots[0] if s.handle in self.wedged else s

    def bulk(self) -> np.random.Generator:
        return self.np

    def actions(self, n: int) -> npt.NDArray[np.float32]:
        rng = self.rng
        r = rng.random()
        if r < 0.4:
            a = self.bulk().uniform(-1.5, 1.5, n).astype("<f4")
        elif r < 0.5:
            a = np.zeros(n, "<f4")
        elif r < 0.65:
            # Finite but extreme: clipped by the env, or (before clipping) the physics' problem.
            pool = np.asarray((3.4e38, -3.4e38, 1e-45, -0.0, 1e30, -1e30, 1.0, -1.0, 65504.0), "<f4")
            a = self.bulk().choice(pool, n)
        elif r < 0.8:
            a = np.zeros(n, "<f4")
            if n:
                a[rng.randrange(n)] = rng.choice((np.nan, np.inf, -np.inf))
        else:
            # Any bit pattern: NaNs with payloads, infinities, subnormals.
            a = np.frombuffer(rng.randbytes(4 * n), "<f4").copy()
        return a

    def valid_step(self) -> Message:
        s = self.slot()
        a = self.bulk().uniform(-1.0, 1.0, s.num_envs * s.action_dim).astype("<f4")
        return Message("step", _wire.encode_step(s.handle, a), "valid", s.handle, clean=True)

    def valid_reset(self) -> Message:
        rng = self.rng
        s = self.slot()
        seeds = self.bulk().integers(0, 1 << 64, s.num_envs, np.uint64, endpoint=False).tolist()
        mask = self.bulk().random(s.num_envs) < 0.5
        return Message(
            "reset",
            _wire.encode_reset(
                s.handle, seeds if rng.random() < 0.5 else None, mask if rng.random() < 0.5 else None
            ),
            "valid",
            s.handle,
            clean=True,
        )

    def valid_make(self) -> bytes:
        rng = self.rng
        name, overrides, _, _ = rng.choice(SLOTS)
        if name not in self.scenarios:
            name = rng.choice(self.scenarios)
        return _wire.encode_make(
            client_id=self.client_id,
            scenario=name,
            inline=False,
            overrides_json=json.dumps(overrides) if overrides else "",
            num_envs=rng.choice((1, 1, 2, 4, 16)),
            seed=rng.getrandbits(32),
            autoreset=rng.randrange(3),
        )

    def valid(self) -> Message:
        rng = self.rng
        r = rng.random()
        if r < 0.1:
            return Message("hello", _wire.encode_hello(), "valid")
        if r < 0.2:
            return Message("make", self.valid_make(), "valid")
        if r < 0.7:
            return self.valid_step()
        if r < 0.95:
            return self.valid_reset()
        return Message("close", _wire.encode_close(rng.getrandbits(HANDLE_BITS)), "valid")

    def base(self) -> Message:
        """A valid message of any operation, for the byte-level mutations."""
        rng = self.rng
        r = rng.random()
        if r < 0.1:
            return Message("hello", _wire.encode_hello(), "base")
        if r < 0.35:
            return Message("make", self.valid_make(), "base")
        if r < 0.75:
            return self.valid_step()
        if r < 0.95:
            return self.valid_reset()
        s = self.slot()
        # A slot closed by a mutated close is made again at the next barrier.
        if rng.random() < 0.1:
            return Message("close", _wire.encode_close(s.handle), "base", s.handle)
        return Message("close", _wire.encode_close(rng.getrandbits(HANDLE_BITS)), "base")

    # -- byte-level mutations ----------------------------------------------------------------------

    def mutate(self, b: bytes) -> bytes:
        rng = self.rng
        buf = bytearray(b)
        for _ in range(rng.choice((1, 1, 1, 2, 3, 4, 8))):
            n = len(buf)
            r = rng.randrange(10)
            if r == 0 and n:
                buf[rng.randrange(n)] ^= 1 << rng.randrange(8)
            elif r == 1 and n:
                buf[rng.randrange(n)] = rng.choice((0, 1, 0x7F, 0x80, 0xFE, 0xFF, rng.randrange(256)))
            elif r == 2 and n:
                k = rng.randint(2, 16)
                at = rng.randrange(n)
                buf[at : at + k] = rng.randbytes(min(k, n - at))
            elif r == 3 and n:
                width = rng.choice((2, 4, 8))
                at = rng.randrange(max(1, n - width + 1))
                buf[at : at + width] = _u(width, _interesting_int(rng, width))
            elif r == 4:
                at = rng.randint(0, n)
                buf[at:at] = rng.randbytes(rng.randint(1, 32))
            elif r == 5 and n:
                at = rng.randrange(n)
                del buf[at : at + rng.randint(1, 16)]
            elif r == 6:
                del buf[rng.randint(0, n) :]
            elif r == 7:
                buf += rng.randbytes(rng.choice((1, 2, 4, 8, rng.randint(1, 256), self.length())))
            elif r == 8 and n:
                at = rng.randrange(n)
                chunk = buf[at : at + rng.randint(1, 64)]
                to = rng.randint(0, n)
                buf[to:to] = chunk * rng.randint(1, 8)
            else:
                other = self.base().payload or b""
                buf = buf[: rng.randint(0, n)] + other[rng.randint(0, len(other)) :]
        return bytes(buf)

    def mutated(self) -> Message:
        m = self.base()
        return Message(m.op, self.mutate(m.payload or b""), "mutate", m.handle)

    def forged_length(self) -> Message:
        """A u64 that could be a length (it fits in what follows it) set to a lie: near 2**64,
        just past the end, around the size limit, or a count whose byte size overflows."""
        rng = self.rng
        m = self.base()
        b = bytearray(m.payload or b"")
        probe = bytes(b)
        if m.handle is not None:
            # The server draws kept handles: windows over their bytes must not decide what the
            # seeded stream does next. All-ones bytes never look like a length.
            width = HANDLE_BITS // 8
            probe = probe.replace(m.handle.to_bytes(width, "little"), b"\xff" * width)
        candidates = [
            i for i in range(len(b) - 7) if int.from_bytes(probe[i : i + 8], "little") <= len(b) - i - 8
        ]
        if not candidates:
            return Message(m.op, self.mutate(bytes(b)), "length", m.handle)
        for _ in range(rng.choice((1, 1, 2))):
            at = rng.choice(candidates)
            rest = len(b) - at - 8
            value = rng.choice(
                (
                    (1 << 64) - 1,
                    (1 << 64) - 2,
                    (1 << 64) - rng.randint(1, 1 << 16),
                    1 << 63,
                    (1 << 63) - 1,
                    (1 << 62) + 1,
                    (1 << 61) + 1,
                    1 << 32,
                    (1 << 32) - 1,
                    rest + 1,
                    rest + rng.randint(1, 64),
                    rest * 2 + 1,
                    MAX_MESSAGE_BYTES // 8,
                    MAX_MESSAGE_BYTES // 4,
                    MAX_MESSAGE_BYTES // 4 + 1,
                    MAX_MESSAGE_BYTES - 1,
                    MAX_MESSAGE_BYTES,
                    MAX_MESSAGE_BYTES + 1,
                )
            )
            b[at : at + 8] = _u(8, value)
        return Message(m.op, bytes(b), "length", m.handle)

    def version(self) -> Message:
        rng = self.rng
        m = self.base()
        v = _wire.PROTOCOL_VERSION
        got = rng.choice((0, 1, v - 1, v + 1, v + 2, 99, (1 << 31), (1 << 32) - 1, rng.getrandbits(32)))
        body = m.payload or b""
        if rng.random() < 0.1:
            return Message(m.op, body[: rng.randrange(VERSION_WIDTH)], "version")
        return Message(m.op, _u(VERSION_WIDTH, got) + body[VERSION_WIDTH:], "version", m.handle)

    # -- hostile contents in valid encodings ------------------------------------------------------

    def hostile_string(self) -> str:
        rng = self.rng
        r = rng.random()
        if r < 0.3:
            return rng.choice(NAN_LIKE + NAMES)
        if r < 0.5:
            return "".join(
                chr(rng.choice((rng.randrange(32, 127), rng.randrange(0x80, 0xD800)))) for _ in range(20)
            )
        if r < 0.6:
            return "a" * self.big()
        if r < 0.7:
            return "\u0000" * rng.randint(1, 100)
        name = rng.choice(self.scenarios)
        return rng.choice(
            (name.upper(), name + "\u0000", name[:-1], " " + name, name + "/../" + name, "../" * 8)
        )

    def json_value(self, depth: int = 0) -> str:
        rng = self.rng
        r = rng.random() if depth < 4 else rng.random() * 0.7
        if r < 0.35:
            return rng.choice(NUMBERS)
        if r < 0.5:
            return _json_str(rng.choice(NAN_LIKE))
        if r < 0.55:
            return rng.choice(BAD_TOKENS)
        if r < 0.6:
            return rng.choice(("true", "false", "null"))
        if r < 0.65:
            return _json_str(self.hostile_string())
        if r < 0.7:
            return rng.choice(('"\\ud800"', '"\\u0000"', '"\\uffff"', '"\\"', '"\\x41"'))
        if r < 0.85:
            n = rng.choice((0, 1, 2, 3, 4, 5, 17))
            if rng.random() < 0.02:
                return "[" + ",".join([rng.choice(NUMBERS[:8])] * rng.choice((1000, 100_000))) + "]"
            return "[" + ",".join(self.json_value(depth + 1) for _ in range(n)) + "]"
        keys = [
            rng.choice((*(p[-1] for p in KEY_PATHS), "", "a" * 1000, "\u0000"))
            for _ in range(rng.randint(0, 4))
        ]
        return "{" + ",".join(f"{_json_str(k)}: {self.json_value(depth + 1)}" for k in keys) + "}"

    def nested(self, path: Sequence[str], value: str) -> str:
        out = value
        for key in reversed(path):
            out = "{" + _json_str(key) + ": " + out + "}"
        return out

    def overrides(self) -> str:
        rng = self.rng
        r = rng.random()
        if r < 0.05:
            return rng.choice(("", " ", "\n\t", "{}"))
        if r < 0.4:
            return self.nested(rng.choice(KEY_PATHS), self.json_value())
        if r < 0.5:
            parts = [
                self.nested(rng.choice(KEY_PATHS), self.json_value())[1:-1] for _ in range(rng.randint(2, 6))
            ]
            # Duplicate keys among them: the last one wins, or the parser refuses.
            return "{" + ",".join(parts) + "}"
        if r < 0.65:
            d = rng.choice(DEPTHS)
            inner = rng.choice(
                (("{" + '"a": ') * d + "1" + "}" * d, "[" * d + "]" * d, "[" * d + "1" + "]" * d)
            )
            if rng.random() < 0.5:
                return inner
            return self.nested(rng.choice(KEY_PATHS)[:-1] or ("plant",), inner)
        if r < 0.75:
            good = json.dumps(rng.choice(SLOTS)[1] or {"plant": {"latency": 0.01}})
            return good[: rng.randrange(len(good))] + rng.choice(("", "}", "]", ",", '"', "\\", "}}}}"))
        if r < 0.8:
            return rng.choice(
                ("[1, 2]", "1", '"plant"', "null", "true", "[]", '{"plant": 1}', '{"plant": []}')
            )
        if r < 0.85:
            return "{" + _json_str("k" * self.big()) + ": 1}"
        if r < 0.9:
            return self.nested(rng.choice(KEY_PATHS), _json_str("x" * self.big()))
        return self.json_value()

    def toml(self) -> str:
        rng = self.rng
        text = rng.choice(self.texts)
        r = rng.random()
        if r < 0.3:
            lines = text.splitlines()
            for _ in range(rng.randint(1, 4)):
                if not lines:
                    break
                i = rng.randrange(len(lines))
                if "=" in lines[i] and rng.random() < 0.6:
                    key = lines[i].split("=", 1)[0]
                    lines[i] = (
                        key + "= " + rng.choice((*NUMBERS, *BAD_TOKENS, '"' + rng.choice(NAN_LIKE) + '"'))
                    )
                elif rng.random() < 0.5:
                    del lines[i]
                else:
                    lines.insert(i, lines[rng.randrange(len(lines))])
            return "\n".join(lines)
        if r < 0.45:
            cut = rng.randrange(len(text) + 1)
            return text[:cut] + rng.choice(
                ("", '"', "[", "{", "'''", '"""', "=", "\\u0000", "\x00", "\ud7ff")
            )
        if r < 0.75:
            d = rng.choice(DEPTHS)
            deep = rng.choice(
                (
                    "a = " + "[" * d + "]" * d,
                    "a = " + "{b = " * d + "1" + "}" * d,
                    ".".join(["a"] * d) + " = 1",
                    "[" + ".".join(["a"] * d) + "]",
                    "[[a]]\n" * d,
                    "a = [" + "{b = [" * d + "]}" * d + "]",
                )
            )
            return deep if rng.random() < 0.5 else text + "\n" + deep
        if r < 0.85:
            line = rng.choice(("x = " + rng.choice(NUMBERS), 'name = "' + "a" * self.big() + '"'))
            return text + "\n" + line
        return "".join(chr(rng.randrange(9, 127)) for _ in range(rng.randint(0, 400)))

    def hostile_make(self) -> Message:
        rng = self.rng
        inline = rng.random() < 0.3
        if inline:
            scenario = self.toml()
        elif rng.random() < 0.5:
            scenario = rng.choice(self.scenarios)
        else:
            scenario = self.hostile_string()
        r = rng.random()
        payload = _wire.encode_make(
            client_id=self.client_id if r < 0.8 else self.hostile_string(),
            scenario=scenario,
            inline=inline,
            overrides_json=self.overrides() if rng.random() < 0.8 else "",
            num_envs=rng.choice((1, 1, 2, 3, 8)) if rng.random() < 0.8 else self.env_count(),
            seed=rng.choice((0, 1, (1 << 64) - 1, (1 << 63), rng.getrandbits(64))),
            autoreset=rng.randrange(3) if rng.random() < 0.9 else rng.choice((3, 255)),
            viewer=rng.choice(BAD_VIEWERS) if rng.random() < 0.05 else "",
            view_envs=self.np.integers(0, 1 << 32, rng.choice((1, 3, 17, 1000)), np.uint32).tolist()
            if rng.random() < 0.05
            else [],
            view_run=rng.choice(NAMES) if rng.random() < 0.05 else "",
            recording_id=rng.choice(("", "a" * 256, "a" * 257, "x\n", "\u0007", "r\u00e9"))
            if rng.random() < 0.05
            else "",
        )
        return Message("make", payload, "make")

    def env_count(self) -> int:
        """A `num_envs` at or beyond the limits (4096 is allowed, rarely: it costs a real make)."""
        rng = self.rng
        return rng.choice((0, 4097, 16385, 1 << 31, (1 << 32) - 1, 4096 if rng.random() < 0.05 else 0))

    def handle(self) -> tuple[int | None, Slot]:
        """A kept handle (twice: its number, and the slot), or one that probably does not exist
        (None, and a made-up slot)."""
        rng = self.rng
        r = rng.random()
        if r < 0.75:
            s = self.slot()
            return s.handle, s
        if r < 0.85 and self.victims:
            s = rng.choice(self.victims)
            return s.handle, s
        if r < 0.92:
            return None, Slot(rng.getrandbits(HANDLE_BITS), 1, 4)
        top = 1 << (HANDLE_BITS - 1)
        return None, Slot(rng.choice((0, 1, 2, rng.randrange(1000), 2 * top - 1, top, top - 1)), 1, 4)

    def hostile_step(self) -> Message:
        rng = self.rng
        slot, s = self.handle()
        n = s.num_envs * s.action_dim
        r = rng.random()
        if r < 0.75:
            count = n
        elif r < 0.97:
            count = rng.choice((0, 1, 3, max(0, n - 1), n + 1, n + 4, 2 * n, n // 4 * 4 + 2))
        else:
            count = rng.choice((1 << 12, 1 << 16, 1 << 18 if rng.random() < 0.1 else 1 << 10))
        return Message("step", _wire.encode_step(s.handle, self.actions(count)), "step", slot, clean=True)

    def hostile_reset(self) -> Message:
        rng = self.rng
        slot, s = self.handle()
        envs = s.num_envs
        extreme = np.asarray((0, 1, (1 << 64) - 1, 1 << 63, rng.getrandbits(64)), np.uint64)
        counts = (
            envs,
            envs,
            envs,
            envs,
            0,
            1,
            max(0, envs - 1),
            envs + 1,
            1000,
            1 << 16 if rng.random() < 0.1 else 7,
        )
        seeds = self.bulk().choice(extreme, rng.choice(counts)).tolist() if rng.random() < 0.6 else None
        mask = self.bulk().random(rng.choice(counts)) < 0.5 if rng.random() < 0.6 else None
        return Message("reset", _wire.encode_reset(s.handle, seeds, mask), "reset", slot, clean=True)

    def hostile_config(self) -> tuple[bytes, str]:
        """A make of extreme values under real scenario keys, for the run to keep when the server
        accepts it: steps and resets then run envs of that configuration."""
        rng = self.rng
        paths = [rng.choice(KEY_PATHS[:-1]) for _ in range(rng.randint(1, 3))]
        values = [rng.choice((*NUMBERS, *NUMBERS[:16], _json_str(rng.choice(NAN_LIKE)))) for _ in paths]
        text = "{" + ",".join(self.nested(p, v)[1:-1] for p, v in zip(paths, values, strict=True)) + "}"
        payload = _wire.encode_make(
            client_id=self.client_id,
            scenario=rng.choice(self.scenarios),
            inline=False,
            overrides_json=text,
            num_envs=rng.choice((1, 2, 8)),
            seed=rng.getrandbits(64),
            autoreset=rng.randrange(3),
        )
        return _defuse(payload), text

    def hostile_close(self) -> Message:
        rng = self.rng
        if self.victims and rng.random() < 0.7:
            # Closed early in a window, a victim then meets steps and resets on a closed handle;
            # closed while one is in flight, the race of the two.
            v = rng.choice(self.victims)
            return Message("close", _wire.encode_close(v.handle), "close", v.handle, clean=True)
        top = 1 << (HANDLE_BITS - 1)
        h = rng.choice((0, 1, 2 * top - 1, top, rng.getrandbits(HANDLE_BITS)))
        return Message("close", _wire.encode_close(h), "close")

    def hostile_render(self) -> Message:
        """Frames of kept handles with sides at and beyond the bounds, envs out of range and
        unknown cameras: each costs at most one bounded frame."""
        rng = self.rng
        s = self.slot()
        side = (0, 1, 15, 16, 64, 1024, 1025, 1 << 31, (1 << 32) - 1)
        env = rng.choice((0, 0, 1, 1 << 20, (1 << 32) - 1))
        payload = _wire.encode_render(
            s.handle, env, rng.choice(side), rng.choice(side), rng.choice((0, 1, 2, 255))
        )
        return Message("render", payload, "render", s.handle, clean=True)


# ---- the run --------------------------------------------------------------------------------------


@dataclass
class Summary:
    messages: int = 0
    replies: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0
    messages_per_s: float = 0.0
    rss_kib_start: int | None = None
    rss_kib_before: int | None = None
    # After the first `warmup` messages: the allocator has grown its pools to the working set by
    # then, so growth after it is what a leak would add.
    rss_kib_warm: int | None = None
    rss_kib_after: int | None = None
    rss_kib_peak: int | None = None
    threads_start: int | None = None
    threads_before: int | None = None
    threads_after: int | None = None
    threads_max: int | None = None
    rss_kib_samples: list[tuple[int, int, int]] = field(default_factory=list)
    replies_by_kind: dict[str, dict[str, int]] = field(default_factory=dict)
    setup_replies: dict[str, int] = field(default_factory=dict)
    live_handles_before: int = -1
    live_handles_after: int = -1
    server_alive: bool = True
    clean_before: bool = False
    clean_after: bool = False
    findings: int = 0
    problems: list[str] = field(default_factory=list)
    reproducer: str | None = None
    seed: int = 0
    bytes_sent: int = 0

    @property
    def ok(self) -> bool:
        return not self.problems

    def check_growth(
        self,
        max_threads: int | None = None,
        max_rss_kib: int | None = None,
        max_rss_after_warmup_kib: int | None = None,
    ) -> None:
        """Adds a problem when threads or resident memory grew by more than these bounds: threads
        and RSS over the whole run, RSS after the warm-up."""
        for bound, start, end, what in (
            (max_threads, self.threads_before, self.threads_after, "threads grew by {}"),
            (max_rss_kib, self.rss_kib_before, self.rss_kib_after, "RSS grew by {} KiB"),
            (
                max_rss_after_warmup_kib,
                self.rss_kib_warm,
                self.rss_kib_after,
                "RSS grew by {} KiB after the warm-up",
            ),
        ):
            if bound is not None and start is not None and end is not None and end - start > bound:
                self.problems.append(what.format(end - start) + f" (> {bound})")

    def to_json(self) -> str:
        out = asdict(self)
        out["ok"] = self.ok
        return json.dumps(out, separators=(",", ":"))


class _Query:
    """One query in flight; zenoh calls `on_reply` per reply and `on_done` once at the end."""

    __slots__ = ("index", "msg", "replies", "run")

    def __init__(self, run: _Run, index: int, msg: Message) -> None:
        self.run = run
        self.index = index
        self.msg = msg
        self.replies: list[tuple[bool, bytes]] = []

    def on_reply(self, reply: Any) -> None:
        ok = reply.ok
        if ok is not None:
            self.replies.append((True, bytes(ok.payload.to_bytes())))
        else:
            err = reply.err
            self.replies.append((False, bytes(err.payload.to_bytes()) if err is not None else b""))

    def on_done(self) -> None:
        self.run.finish(self)


_DECODERS: dict[str, Callable[[bytes], Any]] = {
    "hello": _wire.decode_hello_reply,
    "make": _wire.decode_make_reply,
    "reset": _wire.decode_batch_reply,
    "step": _wire.decode_batch_reply,
    "close": _wire.decode_close_reply,
    "render": _wire.decode_render_reply,
}


def _error_name(code: int) -> str:
    name = from_code(code, "").name
    return name if name != ServerError.name else f"code_{code}"


def _hex(b: bytes | None) -> str | None:
    return None if b is None else b.hex()


class _Run:
    def __init__(
        self,
        endpoint: str,
        server_id: str,
        seed: int,
        pid: int | None,
        concurrency: int,
        timeout: float,
        progress: Callable[[str], None] | None,
    ) -> None:
        self.endpoint = endpoint
        self.server_id = server_id
        self.seed = seed
        self.pid = pid
        self.timeout = timeout
        self.concurrency = concurrency
        self.progress = progress
        self.client_id = uuid.uuid4().hex
        self.lock = threading.Lock()
        self.idle = threading.Condition(self.lock)
        self.in_flight: dict[int, _Query] = {}
        self.counts: Counter[str] = Counter()
        self.by_kind: dict[str, Counter[str]] = {}
        self.setup_counts: Counter[str] = Counter()
        self.findings: list[dict[str, Any]] = []
        self.finding_count = 0
        self.silent_in_a_row = 0
        self.window: deque[tuple[int, Message]] = deque(maxlen=WINDOW)
        # Handles fuzzed makes created (closed at the next barrier), kept handles a fuzzed close
        # or a failed step showed gone (made again), kept handles that stopped answering.
        self.made: list[int] = []
        self.dead: set[int] = set()
        self.wedged: set[int] = set()
        self.slots: list[Slot] = []
        self.extra: list[Slot] = []
        self.victims: list[Slot] = []
        self.extra_configs: list[str] = []
        self.session: Any = None
        self.queriers: dict[str, Any] = {}

    def open(self) -> None:
        self.session = zenoh.open(_client_config(self.endpoint))
        self.queriers = {
            op: self.session.declare_querier(
                f"quadzen/v1/{self.server_id}/{op}",
                timeout=self.timeout,
                consolidation=zenoh.ConsolidationMode.NONE,
            )
            for op in OPERATIONS
        }

    # -- synchronous requests (setup and barriers) ------------------------------------------------

    def request(self, op: str, payload: bytes, what: str = "setup") -> tuple[str, bytes]:
        """One query, waited for: ("ok" | "err" | "none", bytes). Retries `busy`; a query
        without reply is a finding."""
        for attempt in range(50):
            replies = self.session.get(
                f"quadzen/v1/{self.server_id}/{op}",
                payload=payload,
                timeout=self.timeout,
                consolidation=zenoh.ConsolidationMode.NONE,
            )
            for reply in replies:
                if reply.ok is not None:
                    self.setup_counts["ok"] += 1
                    return "ok", bytes(reply.ok.payload.to_bytes())
                raw = bytes(reply.err.payload.to_bytes()) if reply.err is not None else b""
                with contextlib.suppress(_wire.WireError, UnicodeDecodeError):
                    name = _error_name(_wire.decode_error_reply(raw).code)
                    self.setup_counts[name] += 1
                    if name == "busy":
                        break
                    if name == "internal":
                        self.finding(-1, Message(op, payload, what), name, raw.decode(errors="replace"))
                return "err", raw
            else:
                self.setup_counts["no_reply"] += 1
                self.finding(-1, Message(op, payload, what), "no_reply", "")
                return "none", b""
            time.sleep(0.01 * (attempt + 1))
        return "err", b"busy"

    def make_slot(self, i: int, scenarios: Sequence[str]) -> Slot:
        name, overrides, n, autoreset = SLOTS[i]
        if name not in scenarios:
            name = scenarios[i % len(scenarios)]
        for over in (overrides, {}):
            payload = _wire.encode_make(
                client_id=self.client_id,
                scenario=name,
                inline=False,
                overrides_json=json.dumps(over) if over else "",
                num_envs=n,
                seed=self.seed + i,
                autoreset=autoreset,
            )
            kind, raw = self.request("make", payload)
            if kind == "ok":
                return _slot(raw)
        raise RuntimeError(f"cannot make the slot {name} x {n}: {kind} {raw[:200]!r}")

    def barrier(self, gen: Generator | None, scenarios: Sequence[str]) -> None:
        """With nothing in flight: closes what fuzzed makes created, makes gone slots again, and
        (with `gen`) replaces the extra slots by the accepted ones of a few extreme makes."""
        self.drain()
        with self.lock:
            made, self.made = self.made, []
            dead, self.dead = self.dead, set()
        for h in made:
            self.request("close", _wire.encode_close(h))
        for i, slot in enumerate(self.slots):
            if slot.handle in dead or slot.handle in self.wedged:
                self.request("close", _wire.encode_close(slot.handle))
                self.slots[i] = self.make_slot(i, scenarios)
        for slot in self.extra + self.victims:
            self.request("close", _wire.encode_close(slot.handle))
        self.extra, self.extra_configs, self.victims = [], [], []
        if gen is None:
            return
        self.victims = [self.make_slot(0, scenarios) for _ in range(2)]
        gen.victims = self.victims
        for _ in range(4):
            payload, text = gen.hostile_config()
            kind, raw = self.request("make", payload, "config")
            if kind == "ok":
                self.extra.append(_slot(raw))
                self.extra_configs.append(text)
        gen.slots = self.slots + self.extra

    def drain(self) -> None:
        with self.idle:
            deadline = time.monotonic() + self.timeout + 30
            while self.in_flight and time.monotonic() < deadline:
                self.idle.wait(0.5)

    # -- asynchronous fuzz queries ---------------------------------------------------------------------

    def finding(self, index: int, msg: Message, outcome: str, text: str) -> None:
        with self.lock:
            self.finding_count += 1
            if len(self.findings) < MAX_FINDINGS:
                self.findings.append(
                    {
                        "index": index,
                        "op": msg.op,
                        "kind": msg.kind,
                        "outcome": outcome,
                        "text": text[:2000],
                        "payload_hex": _hex(msg.payload),
                    }
                )

    def finish(self, q: _Query) -> None:
        msg = q.msg
        outcome, finding, text = "no_reply", True, f"no reply within {self.timeout:g} s"
        if q.replies:
            ok, raw = q.replies[0]
            finding, text = len(q.replies) > 1, f"{len(q.replies)} replies to one query"
            if ok:
                outcome = "ok"
                try:
                    decoded = _DECODERS[msg.op](raw)
                except (_wire.WireError, ValueError, IndexError, UnicodeDecodeError) as e:
                    outcome, finding, text = "undecodable_ok", True, f"{type(e).__name__}: {e}"
                else:
                    if (msg.payload or b"")[:VERSION_WIDTH] != _wire.encode_hello():
                        outcome, finding, text = "ok_other_version", True, "accepted another protocol version"
                    with self.lock:
                        if msg.op == "make":
                            self.made.append(decoded.handle)
                        elif msg.op == "close" and decoded.closed and msg.handle is not None and msg.clean:
                            self.dead.add(msg.handle)
            else:
                try:
                    err = _wire.decode_error_reply(raw)
                except (_wire.WireError, UnicodeDecodeError) as e:
                    outcome, finding, text = "undecodable_error", True, f"{e}: {raw[:200]!r}"
                else:
                    outcome, text = _error_name(err.code), err.message
                    finding = finding or outcome == "internal"
                    if outcome == "unknown_handle" and msg.handle is not None and msg.clean:
                        with self.lock:
                            self.dead.add(msg.handle)
        if outcome == "no_reply" and msg.handle is not None:
            with self.lock:
                self.wedged.add(msg.handle)
        if finding:
            self.finding(q.index, msg, outcome, text)
        with self.idle:
            self.counts[outcome] += 1
            self.by_kind.setdefault(msg.kind.split("+")[0], Counter())[outcome] += 1
            self.silent_in_a_row = self.silent_in_a_row + 1 if outcome == "no_reply" else 0
            self.in_flight.pop(q.index, None)
            self.idle.notify_all()

    def send(self, index: int, msg: Message) -> None:
        q = _Query(self, index, msg)
        with self.idle:
            deadline = time.monotonic() + self.timeout + 30
            while len(self.in_flight) >= self.concurrency:
                if time.monotonic() > deadline:
                    raise TimeoutError("queries stopped finishing")
                self.idle.wait(0.5)
            self.in_flight[index] = q
        self.window.append((index, msg))
        try:
            self.queriers[msg.op].get(
                # Called on Zenoh's own thread: an indirect callback would start a Python
                # thread per query, the fuzzer's largest cost.
                zenoh.handlers.Callback(q.on_reply, q.on_done, indirect=False),
                payload=msg.payload,
            )
        except Exception as e:
            with self.idle:
                self.in_flight.pop(index, None)
                self.counts["send_failed"] += 1
                self.idle.notify_all()
            if self.progress:
                self.progress(f"message {index}: not sent: {e}")

    def save(self, path: Path, reason: str) -> None:
        with self.lock:
            in_flight = sorted(self.in_flight)
            findings = list(self.findings)
        data = {
            "reason": reason,
            "seed": self.seed,
            "server_id": self.server_id,
            "in_flight": in_flight,
            "extra_configs": self.extra_configs,
            "findings": findings,
            "messages": [
                {"index": i, "op": m.op, "kind": m.kind, "payload_hex": _hex(m.payload)}
                for i, m in self.window
            ],
        }
        path.write_text(json.dumps(data, indent=1))


def _slot(make_reply: bytes) -> Slot:
    reply = _wire.decode_make_reply(make_reply)
    return Slot(reply.handle, reply.num_envs, int(np.prod(reply.action.shape)))


def run_fuzz(
    endpoint: str,
    server_id: str,
    messages: int,
    seed: int,
    *,
    pid: int | None = None,
    concurrency: int = 32,
    timeout: float = 10.0,
    settle_s: float = 15.0,
    repro_dir: Path | None = None,
    progress: Callable[[str], None] | None = None,
    kinds: Sequence[str] | None = None,
    warmup: int = BARRIER_EVERY,
) -> Summary:
    """Sends `messages` hostile queries to the server at `endpoint`, at most `concurrency` in
    flight, and checks it before and after. With `pid` (the server's process) it also reads its
    resident memory and threads, and notices at once when it dies. A finding (no reply, an
    `internal` error, a reply the client cannot decode, another version accepted, a dead or
    silent server) is saved with the messages before it to `repro_dir` (when given) and makes
    `Summary.ok` false. `kinds` limits the messages to some kinds of `Generator.kinds`; RSS is
    also read after `warmup` messages (rounded up to a barrier)."""
    s = Summary(seed=seed)
    s.server_alive = proc_alive(pid)
    start = proc_stats(pid)
    s.rss_kib_start, s.threads_start = (start.rss_kib, start.threads) if start else (None, None)
    before = clean_check(endpoint, server_id, timeout)
    s.clean_before, s.live_handles_before = before.ok, before.live_handles
    if not before.ok:
        s.problems.append(f"the server fails a clean request before fuzzing: {before.error}")
        return s
    run = _Run(endpoint, server_id, seed, pid, concurrency, timeout, progress)
    run.open()
    rng = random.Random(seed)
    reason = ""
    t0 = time.perf_counter()
    threads_max = 0
    try:
        # The server frees the handles of this client id when the session goes.
        token = run.session.liveliness().declare_token(f"quadzen/v1/{server_id}/clients/{run.client_id}")
        kind, raw = run.request("hello", _wire.encode_hello())
        scenarios = (_wire.decode_hello_reply(raw).scenarios if kind == "ok" else []) or ["circle"]
        run.slots = [run.make_slot(i, scenarios) for i in range(len(SLOTS))]
        gen = Generator(rng, run.client_id, scenarios, run.slots, run.wedged, kinds)
        st = proc_stats(pid)
        s.rss_kib_before, s.threads_before = (st.rss_kib, st.threads) if st else (None, None)
        threads_max = st.threads if st else 0
        t0 = time.perf_counter()
        sample_every = max(1, messages // 16 // BARRIER_EVERY) * BARRIER_EVERY
        for i in range(messages):
            if i % BARRIER_EVERY == 0:
                run.barrier(gen, scenarios)
                st = proc_stats(pid)
                if st:
                    threads_max = max(threads_max, st.threads)
                    if s.rss_kib_warm is None and i >= warmup:
                        s.rss_kib_warm = st.rss_kib
                    if i and i % sample_every == 0:
                        s.rss_kib_samples.append((i, st.rss_kib, st.threads))
                if progress and i:
                    rate = i / (time.perf_counter() - t0)
                    progress(f"{i} messages, {rate:.0f}/s, {dict(run.counts)}, {st}")
            if (i % 256 == 0 or run.silent_in_a_row) and not proc_alive(pid):
                reason = f"the server died before message {i}"
                break
            if run.silent_in_a_row >= MAX_SILENT_IN_A_ROW:
                reason = f"the server stopped answering ({MAX_SILENT_IN_A_ROW} queries in a row unanswered)"
                break
            msg = gen.next()
            s.bytes_sent += len(msg.payload or b"")
            run.send(i, msg)
            s.messages += 1
        run.drain()
        s.seconds = time.perf_counter() - t0
        if not reason and not proc_alive(pid):
            reason = "the server died"
        if not reason:
            run.barrier(None, scenarios)
            for slot in run.slots:
                run.request("close", _wire.encode_close(slot.handle))
        token.undeclare()
    except Exception as e:
        reason = reason or f"the fuzzer failed at message {s.messages}: {type(e).__name__}: {e}"
        s.seconds = s.seconds or time.perf_counter() - t0
    finally:
        with contextlib.suppress(Exception):
            run.session.close()
    s.messages_per_s = round(s.messages / s.seconds, 1) if s.seconds > 0 else 0.0
    s.seconds = round(s.seconds, 2)
    s.replies = dict(sorted(run.counts.items()))
    s.replies_by_kind = {k: dict(sorted(c.items())) for k, c in sorted(run.by_kind.items())}
    s.setup_replies = dict(sorted(run.setup_counts.items()))
    s.findings = run.finding_count
    s.server_alive = proc_alive(pid)
    if reason:
        s.problems.append(reason)
    if run.finding_count:
        outcomes = Counter(f"{f['op']}:{f['outcome']}" for f in run.findings)
        s.problems.append(f"{run.finding_count} findings, the first {len(run.findings)}: {dict(outcomes)}")
    if (reason or run.finding_count) and repro_dir is not None:
        repro_dir.mkdir(parents=True, exist_ok=True)
        path = repro_dir / f"fuzz-repro-seed{seed}-{int(time.time())}.json"
        run.save(path, reason or "findings")
        s.reproducer = str(path)
    if s.server_alive:
        _settle(pid, s.threads_before, settle_s)
    end = proc_stats(pid)
    if end:
        s.rss_kib_after, s.rss_kib_peak, s.threads_after = end.rss_kib, end.hwm_kib, end.threads
        s.threads_max = max(threads_max, end.threads) if s.threads_before is not None else None
    after = CleanCheck(False, "the server is not running", -1, -1)
    for _ in range(5 if s.server_alive else 0):
        after = clean_check(endpoint, server_id, timeout)
        # The server frees the session's handles when it sees the liveliness token go: soon,
        # but not necessarily before this check.
        if not after.ok or after.live_handles <= s.live_handles_before:
            break
        time.sleep(1.0)
    s.clean_after, s.live_handles_after = after.ok, after.live_handles
    if not s.server_alive:
        s.problems.append("the server is not running after fuzzing")
    elif not after.ok:
        s.problems.append(f"a clean request fails after fuzzing: {after.error}")
    elif after.live_handles > s.live_handles_before:
        s.problems.append(f"handles left behind: {s.live_handles_before} before, {after.live_handles} after")
    return s


def _settle(pid: int | None, threads_before: int | None, seconds: float) -> None:
    """Waits (at most `seconds`) for the server's threads to come back to the count before the
    fuzz: the async runtime keeps an idle blocking thread for 10 s before it ends it."""
    if pid is None or threads_before is None:
        return
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        st = proc_stats(pid)
        if st is None or st.threads <= threads_before:
            return
        time.sleep(0.2)


# ---- replaying a reproducer -------------------------------------------------------------------------


def replay(
    endpoint: str, server_id: str, path: Path, *, pid: int | None = None, timeout: float = 10.0
) -> tuple[int | None, str]:
    """Sends a reproducer's messages one at a time, waiting for each reply. Returns the index of
    the first message the server did not answer or died of (None if none), and what happened."""
    data = json.loads(path.read_text())
    session: Any = zenoh.open(_client_config(endpoint))
    try:
        for m in data["messages"]:
            payload = None if m["payload_hex"] is None else bytes.fromhex(m["payload_hex"])
            replies = list(
                session.get(
                    f"quadzen/v1/{server_id}/{m['op']}",
                    payload=payload,
                    timeout=timeout,
                    consolidation=zenoh.ConsolidationMode.NONE,
                )
            )
            if not proc_alive(pid):
                return int(m["index"]), "the server died"
            if not replies:
                return int(m["index"]), f"no reply within {timeout:g} s"
            r = replies[0]
            if r.err is not None:
                with contextlib.suppress(_wire.WireError, UnicodeDecodeError):
                    err = _wire.decode_error_reply(bytes(r.err.payload.to_bytes()))
                    if _error_name(err.code) == "internal":
                        return int(m["index"]), f"internal error: {err.message}"
        return None, f"{len(data['messages'])} messages answered"
    finally:
        session.close()
