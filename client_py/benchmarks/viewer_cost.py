"""What viewing costs: the same long flight with and without logging to rerun, alternated in
one run so that the ratio is fair on a shared machine.

    python client_py/benchmarks/viewer_cost.py [--duration 600] [--repeats 5]

It flies `quadzen fly` on the circle scenario stretched to `--duration` seconds of simulated
flight (55 Hz control, 1 kHz rate loop), plain and with `--rerun save=...`, and prints the
median wall time per control step of each and their ratio.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--duration", type=float, default=600.0, help="simulated seconds per flight")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    binary = os.environ.get("QUADZEN_SERVER", str(Path.home() / ".cache/quadzen/target/release/quadzen"))
    text = (REPO / "scenarios" / "circle.toml").read_text()
    text = text.replace("loops = 10\nwarmup_loops = 1", f"duration = {args.duration}")
    steps = round(args.duration * 55)
    with tempfile.TemporaryDirectory() as tmp:
        scenario = Path(tmp) / "long_circle.toml"
        scenario.write_text(text)
        rrd = Path(tmp) / "flight.rrd"
        plain: list[float] = []
        viewed: list[float] = []
        for _ in range(max(1, args.repeats)):
            for extra, out in (([], plain), (["--rerun", f"save={rrd}"], viewed)):
                start = time.perf_counter()
                subprocess.run(
                    [binary, "fly", "--scenario", str(scenario), *extra], check=True, capture_output=True
                )
                out.append(time.perf_counter() - start)
        size = rrd.stat().st_size
    p, v = statistics.median(plain), statistics.median(viewed)
    print(f"{steps} control steps per flight, {args.repeats} flights each, medians:")
    print(f"  plain            {p:7.3f} s   {1e6 * p / steps:6.2f} us/step")
    print(f"  viewed (.rrd)    {v:7.3f} s   {1e6 * v / steps:6.2f} us/step   ({size / 1e6:.1f} MB)")
    print(f"  ratio viewed/plain: {v / p:.2f} (target <= 2)")


if __name__ == "__main__":
    main()
