"""quadzen against rotorpy at scale (issue 15, target 4): env-steps per second of quadzen's native
vector env over Zenoh and of rotorpy 3.0's batched ``QuadrotorEnv``, in one run, for N = 1, 64,
1024, on 127.0.0.1 only.

    make bench-rotorpy                      # makes its own venv with rotorpy, then runs this
    ~/.cache/quadzen/venv-rotorpy/bin/python client_py/benchmarks/rotorpy_compare.py --rounds 5

rotorpy (and torch) live in a venv of their own, ``$QUADZEN_CACHE/venv-rotorpy``, never in the
project's venv or ``make test``; ``make bench-rotorpy`` creates it when missing.

What is stepped:

- **quadzen**: ``TrackVectorEnv(N, "train_random")`` (what ``gymnasium.make_vec("quadzen/Track-v0",
  vectorization_mode="vector_entry_point")`` returns) against a ``quadzen serve`` started here,
  zero actions (a zero residual: the drag-aware flatness controller flies the random
  trajectory), next-step autoreset. Each env step is one control step at the scenario's
  55 Hz: 18 RK4 steps of 1/990 s of the realistic plant (rotor-speed drag, first-order motors,
  gyroscopic terms) under the 990 Hz rate loop, plus the trajectory, the controller, wind gusts,
  sensor noise, the 20 ms latency queue, the observation, reward and autoreset. The same
  scenario with ``controller.rate_hz = 100`` (10 RK4 steps of 1 ms an env step) is measured too,
  so that an env step covers the same 10 ms of simulated time as rotorpy's.
- **rotorpy**: ``rotorpy.learning.quadrotor_environments.QuadrotorEnv`` (torch, CPU, float64),
  crazyflie parameters, ``control_mode="cmd_ctbr"``, ``sim_rate=100``, ``aero=True``, RK4
  (``torchdiffeq``, the env's fixed choice), no wind, 20 s episodes (as train_random's), random
  initial positions as its default reset; the action commands hover: the collective thrust
  m g, zero body rates. Each env step is one RK4 step of 10 ms with the CTBR rate loop and the
  motor commands held over the step, motor lag and aerodynamic drag (parasitic and rotor drag,
  flapping) in the derivative, plus its observation, hover reward and autoreset.

Both may use both cores: the quadzen server steps batches of 32 envs or more on a thread per
core; rotorpy is measured with torch on 1 intra-op thread and on one per core (``--torch-threads``),
and quadzen is compared with the faster of the two in each round (on a loaded machine torch's
threads wait for each other: at load average 10, one thread ran N = 1024 5.5 times faster than
two). Each measurement is a bounded
loop (``--seconds``, at most ``--max-calls`` calls) after a warm-up; in each round every
configuration is measured once per N, with the order of the simulators reversed every other
round, so that both see the same machine load. The tables give the median over the rounds and
the range; the ratio is the median of the per-round ratios (each quadzen figure against the
rotorpy figure of its own round).

The server binary is ``$QUADZEN_SERVER`` or ``~/.cache/quadzen/target/release/quadzen``.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import os
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from throughput import (
    SERVER,
    SERVER_ID,
    bounded_loop,
    connect_when_up,
    cpu_seconds,
    free_port,
    machine,
    process,
)

from quadzen.vector import TrackVectorEnv

SCENARIO = "train_random"
NS = (1, 64, 1024)
QUADZEN_HZ = 55.0  # train_random's controller.rate_hz
ROTORPY_HZ = 100.0
EPISODE_S = 20.0  # train_random's episode.duration, also rotorpy's max_time here
Float32s = npt.NDArray[np.float32]


@dataclass(frozen=True)
class Sim:
    """One configuration to measure: how to make its env for N and how fast its clock runs."""

    label: str
    control_hz: float
    make: Callable[[int], Callable[[], object]]
    #: Whether the work runs in a quadzen server (whose CPU is then counted too).
    served: bool
    #: Called before each measurement (rotorpy: sets torch's intra-op threads).
    before: Callable[[], None] | None = None


@dataclass
class Sample:
    rate: float  # env-steps/s
    cores: float  # CPU seconds (this process + server) per wall second


@dataclass
class Results:
    by: dict[tuple[str, int], list[Sample]] = field(default_factory=dict)

    def add(self, label: str, n: int, s: Sample) -> None:
        self.by.setdefault((label, n), []).append(s)

    def rates(self, label: str, n: int) -> list[float]:
        return [s.rate for s in self.by[(label, n)]]

    def cores(self, label: str, n: int) -> float:
        return statistics.median(s.cores for s in self.by[(label, n)])

    def cpu_us(self, label: str, n: int) -> list[float]:
        """CPU microseconds per env-step, each round (all the processes doing the work)."""
        return [s.cores / s.rate * 1e6 for s in self.by[(label, n)]]


def measure(
    step: Callable[[], object], n: int, server_pid: int | None, *, seconds: float, max_calls: int
) -> Sample:
    """Env-steps/s of ``step`` (``n`` envs a call) over a bounded loop after a warm-up, and the
    cores it kept busy (this process, plus the server when ``server_pid`` is given)."""
    for _ in range(max(3, 100 // n)):
        step()
    c0 = time.process_time()
    s0 = cpu_seconds(server_pid) if server_pid is not None else 0.0
    calls, wall = bounded_loop(step, max_calls=max_calls, seconds=seconds)
    cpu = time.process_time() - c0
    if server_pid is not None:
        cpu += cpu_seconds(server_pid) - s0
    return Sample(calls * n / wall, cpu / wall)


# ---- rotorpy ------------------------------------------------------------------------------


def rotorpy_sims(thread_counts: Sequence[int]) -> list[Sim]:
    """rotorpy's batched env, one ``Sim`` per torch thread count, all stepping the same env of
    each N (made once)."""
    import torch
    from rotorpy.learning.quadrotor_environments import QuadrotorEnv
    from rotorpy.vehicles.crazyflie_params import quad_params

    params: dict[str, Any] = dict(quad_params)
    mass, k_eta = float(params["mass"]), float(params["k_eta"])
    w_min, w_max = float(params["rotor_speed_min"]), float(params["rotor_speed_max"])
    rotors = int(params["num_rotors"])
    # rotorpy maps action[0] in [-1, 1] linearly onto [rotors k_eta w_min^2, rotors k_eta w_max^2].
    t_min, t_max = rotors * k_eta * w_min**2, rotors * k_eta * w_max**2
    hover_thrust = mass * 9.81
    a_thrust = 2.0 * (hover_thrust - t_min) / (t_max - t_min) - 1.0
    hover_speed = float(np.sqrt(hover_thrust / (rotors * k_eta)))

    made: dict[int, Callable[[], object]] = {}

    def make(n: int) -> Callable[[], object]:
        if n in made:
            return made[n]
        cpu = torch.device("cpu")
        x0 = {
            "x": torch.zeros(n, 3, device=cpu).double(),
            "v": torch.zeros(n, 3, device=cpu).double(),
            "q": torch.tensor([0, 0, 0, 1], device=cpu).repeat(n, 1).double(),
            "w": torch.zeros(n, 3, device=cpu).double(),
            "wind": torch.zeros(n, 3, device=cpu).double(),
            "rotor_speeds": torch.full((n, rotors), hover_speed, device=cpu).double(),
        }
        env = QuadrotorEnv(
            n,
            initial_states=x0,
            control_mode="cmd_ctbr",
            quad_params=params,
            device=cpu,
            max_time=EPISODE_S,
            sim_rate=int(ROTORPY_HZ),
            aero=True,
            render_mode="None",
        )
        env.reset(seed=0)
        action = np.zeros((n, 4), dtype=np.float32)
        action[:, 0] = a_thrust

        def step() -> object:
            return env.step(action)

        made[n] = step
        return step

    def threads(k: int) -> Callable[[], None]:
        return lambda: torch.set_num_threads(k)

    return [
        Sim(f"rotorpy 100 Hz, {k} thread{'s' * (k > 1)}", ROTORPY_HZ, make, False, threads(k))
        for k in thread_counts
    ]


def best_of(res: Results, sims: Sequence[Sim], ns: Sequence[int], rounds: int) -> Sim:
    """A ``Sim`` whose sample in each round and N is the fastest of ``sims``'."""
    best = Sim("rotorpy 100 Hz, best", ROTORPY_HZ, sims[0].make, False)
    for n in ns:
        for r in range(rounds):
            res.add(best.label, n, max((res.by[(s.label, n)][r] for s in sims), key=lambda x: x.rate))
    return best


# ---- quadzen ------------------------------------------------------------------------------


def quadzen_maker(
    conn: Any, overrides: dict[str, Any] | None, keep: list[TrackVectorEnv]
) -> Callable[[int], Callable[[], object]]:
    def make(n: int) -> Callable[[], object]:
        env = TrackVectorEnv(n, SCENARIO, overrides=overrides, connection=conn, server_id=SERVER_ID, seed=0)
        keep.append(env)
        env.reset(seed=0)
        action: Float32s = np.zeros((n, 4), dtype=np.float32)

        def step() -> object:
            return env.step(action)

        return step

    return make


# ---- main ---------------------------------------------------------------------------------


def versions() -> str:
    out = []
    for dist in ("rotorpy", "torch", "torchdiffeq", "numpy"):
        try:
            out.append(f"{dist} {importlib.metadata.version(dist)}")
        except importlib.metadata.PackageNotFoundError:
            out.append(f"{dist} ?")
    import torch

    return ", ".join(out) + f"; torch's default intra-op threads {torch.get_num_threads()}"


def span(xs: Sequence[float], fmt: str = ",.0f") -> str:
    return f"{min(xs):{fmt}} to {max(xs):{fmt}}"


def report(
    ns: Sequence[int], rounds: int, quadzens: Sequence[Sim], rotorpys: Sequence[Sim], res: Results
) -> None:
    rp = best_of(res, rotorpys, ns, rounds)
    sims = [*quadzens, *rotorpys, rp]
    print()
    print(
        f"rotorpy is measured with torch on {', '.join(str(s.label.split(', ')[1]) for s in rotorpys)}; "
        "the tables compare quadzen with the faster of these in each round"
    )
    print()
    print(
        f"env-steps/s, median of {rounds} rounds (range); ratio = median of the per-round ratios "
        "quadzen / rotorpy (range)"
    )
    for q in quadzens:
        print()
        print(f"{q.label} against {rp.label}")
        print()
        print("| N | quadzen env-steps/s | rotorpy | ratio | quadzen range | rotorpy range | ratio range |")
        print("|---:|---:|---:|---:|---:|---:|---:|")
        for n in ns:
            qr, rr = res.rates(q.label, n), res.rates(rp.label, n)
            ratios = [a / b for a, b in zip(qr, rr, strict=True)]
            print(
                f"| {n} | {statistics.median(qr):,.0f} | {statistics.median(rr):,.0f} | "
                f"{statistics.median(ratios):.1f}x | {span(qr)} | {span(rr)} | {span(ratios, '.1f')} |"
            )
    print()
    print("Simulated seconds per wall second (env-steps/s over the control rate), medians, and cores busy")
    print("(CPU seconds per wall second: this process, plus the server for quadzen)")
    print()
    print("| N | " + " | ".join(f"{s.label}: sim s/s | cores" for s in sims) + " |")
    print("|---:|" + "---:|---:|" * len(sims))
    for n in ns:
        cells = []
        for s in sims:
            cells.append(f"{statistics.median(res.rates(s.label, n)) / s.control_hz:,.1f}")
            cells.append(f"{res.cores(s.label, n):.2f}")
        print(f"| {n} | " + " | ".join(cells) + " |")
    print()
    print(
        "CPU time per env-step, µs, median of the rounds (less sensitive than wall time to how the "
        "cores are shared with other tenants); ratio = rotorpy / quadzen, median of the per-round ratios"
    )
    print()
    print(
        "| N | "
        + " | ".join(s.label for s in sims)
        + " | "
        + " | ".join(f"ratio, {q.label}" for q in quadzens)
        + " |"
    )
    print("|---:|" + "---:|" * (len(sims) + len(quadzens)))
    for n in ns:
        cells = [f"{statistics.median(res.cpu_us(s.label, n)):,.1f}" for s in sims]
        for q in quadzens:
            ratios = [b / a for a, b in zip(res.cpu_us(q.label, n), res.cpu_us(rp.label, n), strict=True)]
            cells.append(f"{statistics.median(ratios):.1f}x")
        print(f"| {n} | " + " | ".join(cells) + " |")
    print()
    print("Each round, env-steps/s (a disturbed round shows up here)")
    print()
    print("| round | N | " + " | ".join(s.label for s in sims) + " |")
    print("|---:|---:|" + "---:|" * len(sims))
    for r in range(rounds):
        for n in ns:
            cells = [f"{res.rates(s.label, n)[r]:,.0f}" for s in sims]
            print(f"| {r + 1} | {n} | " + " | ".join(cells) + " |")
    print()
    q = sims[0]
    for n, target in ((1024, 20.0), (1, 10.0)):
        if n in ns:
            ratios = [a / b for a, b in zip(res.rates(q.label, n), res.rates(rp.label, n), strict=True)]
            ratio = statistics.median(ratios)
            verdict = "met" if ratio >= target else f"MISSED: {ratio / target:.2f} of the target"
            print(f"N = {n}: {q.label} / rotorpy = {ratio:.1f}x (target >= {target:.0f}x: {verdict})")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ns", default=",".join(map(str, NS)), help="comma-separated N list")
    p.add_argument("--rounds", type=int, default=5, help="rounds; each measures everything once")
    p.add_argument("--seconds", type=float, default=2.0, help="time budget of each measurement, s")
    p.add_argument("--max-calls", type=int, default=20000, help="most timed calls of each measurement")
    p.add_argument(
        "--torch-threads",
        default=None,
        help="torch intra-op thread counts to measure rotorpy with, comma-separated (default: 1,cores)",
    )
    p.add_argument("--no-100hz", action="store_true", help="skip quadzen at controller.rate_hz = 100")
    args = p.parse_args()
    ns = [int(x) for x in args.ns.split(",")]
    rounds: int = max(1, min(args.rounds, 20))
    seconds: float = max(0.1, min(args.seconds, 30.0))
    max_calls: int = args.max_calls
    if not Path(SERVER).is_file():
        print(f"no server binary at {SERVER}: set $QUADZEN_SERVER or build it", file=sys.stderr)
        return 2
    cores = os.cpu_count() or 1
    thread_counts = (
        [int(x) for x in args.torch_threads.split(",")] if args.torch_threads else sorted({1, cores})
    )
    rotorpys = rotorpy_sims(thread_counts)

    print(f"# machine: {machine()}")
    print(f"# {versions()}")
    print(f"# server: {SERVER}; scenario {SCENARIO}; {rounds} rounds of {seconds:g} s per measurement")

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    res = Results()
    keep: list[TrackVectorEnv] = []
    with process([SERVER, "serve", "--listen", endpoint, "--id", SERVER_ID], "quadzen serve") as serve:
        conn = connect_when_up(endpoint, serve)
        try:
            sims = [Sim(f"quadzen {QUADZEN_HZ:g} Hz", QUADZEN_HZ, quadzen_maker(conn, None, keep), True)]
            if not args.no_100hz:
                at_100 = {"controller": {"rate_hz": ROTORPY_HZ}}
                sims.append(Sim("quadzen 100 Hz", ROTORPY_HZ, quadzen_maker(conn, at_100, keep), True))
            quadzens = list(sims)
            sims += rotorpys
            steps = {(s.label, n): s.make(n) for s in sims for n in ns}
            for r in range(rounds):
                print(f"# round {r + 1}/{rounds}", file=sys.stderr)
                order = sims if r % 2 == 0 else list(reversed(sims))
                for n in ns:
                    for s in order:
                        pid = serve.pid if s.served else None
                        if s.before is not None:
                            s.before()
                        sample = measure(steps[(s.label, n)], n, pid, seconds=seconds, max_calls=max_calls)
                        res.add(s.label, n, sample)
        finally:
            for env in keep:
                env.close()
            conn.close()
    report(ns, rounds, quadzens, rotorpys, res)
    print(f"# load average after the run: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
