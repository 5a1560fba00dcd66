"""The per-flight numbers of a comparison, as in P Table I plus crash and control effort."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadzen.compare.rollout import FlightLog

G = 9.81


@dataclass(frozen=True)
class FlightMetrics:
    """One flight's tracking and effort. Errors in cm over the measured steps, after the
    warm-up, as `quadzen eval` measures them: E_a is the RMS of |E_p| (P (39)), max and std as
    in P Table I. A flight that crashed, or measured nothing, has NaN there: an error over the
    steps before a crash would rank the crash among the best.
    Effort, over every step flown: RMS of the commanded body rate |w_des| (rad/s), and of the
    collective's departure from hover, c_cmd - g (m/s^2)."""

    e_a: float
    e_max: float
    e_std: float
    crashed: bool
    effort_rates: float
    effort_thrust: float

    @staticmethod
    def of(f: FlightLog) -> FlightMetrics:
        e = f.e_p[f.warmup :].astype(np.float64) * 100.0
        c = f.command.astype(np.float64)
        scored = f.crash == 0 and e.size > 0
        nan = float("nan")
        return FlightMetrics(
            e_a=float(np.sqrt((e**2).mean())) if scored else nan,  # P (39)
            e_max=float(e.max()) if scored else nan,
            e_std=float(e.std()) if scored else nan,
            crashed=f.crash != 0,
            effort_rates=float(np.sqrt((c[:, 1:] ** 2).sum(axis=1).mean())),
            effort_thrust=float(np.sqrt(((c[:, 0] - G) ** 2).mean())),
        )


#: The tracking columns, which crashed flights do not have.
TRACKING = ("e_a", "e_max", "e_std")

# Column key, header, unit: the order of tables and files.
COLUMNS = (
    ("e_a", "E_a", "cm"),
    ("e_max", "max |E_p|", "cm"),
    ("e_std", "std |E_p|", "cm"),
    ("crash_rate", "crashes", "-"),
    ("effort_rates", "RMS |w_cmd|", "rad/s"),
    ("effort_thrust", "RMS c_cmd-g", "m/s^2"),
)
