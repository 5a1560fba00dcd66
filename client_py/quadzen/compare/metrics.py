"""The per-flight numbers of a comparison, as in P Table I plus crash and control effort."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadzen.compare.rollout import FlightLog

G = 9.81


@dataclass(frozen=True)
class FlightMetrics:
    """One flight's tracking and effort. Errors in cm over the steps flown (up to a crash): E_a
    is the RMS of |E_p| (P (39)), max and std as in P Table I.
    Effort: RMS of the commanded body rate |w_des| (rad/s), and of the collective's departure
    from hover, c_cmd - g (m/s^2)."""

    e_a: float
    e_max: float
    e_std: float
    crashed: bool
    effort_rates: float
    effort_thrust: float

    @staticmethod
    def of(f: FlightLog) -> FlightMetrics:
        e = f.e_p.astype(np.float64) * 100.0
        c = f.command.astype(np.float64)
        return FlightMetrics(
            e_a=float(np.sqrt((e**2).mean())),  # P (39)
            e_max=float(e.max()),
            e_std=float(e.std()),
            crashed=f.crash != 0,
            effort_rates=float(np.sqrt((c[:, 1:] ** 2).sum(axis=1).mean())),
            effort_thrust=float(np.sqrt(((c[:, 0] - G) ** 2).mean())),
        )


# Column key, header, unit: the order of tables and files.
COLUMNS = (
    ("e_a", "E_a", "cm"),
    ("e_max", "max |E_p|", "cm"),
    ("e_std", "std |E_p|", "cm"),
    ("crash_rate", "crashes", "-"),
    ("effort_rates", "RMS |w_cmd|", "rad/s"),
    ("effort_thrust", "RMS c_cmd-g", "m/s^2"),
)
