"""The comparison's figure: |E_p| over time per policy with the reference speed, as P Fig. 6-7."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from quadzen.compare.policies import PolicyError

if TYPE_CHECKING:
    from quadzen.compare.report import Comparison

# The paper's figures: no-drag blue, drag-aware red; learned policies take the next colours.
_COLOURS = {"no-drag": "tab:blue", "drag-aware": "tab:red"}
_PALETTE = ("tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")


def plot_errors(comparison: Comparison, path: Path, seed: int) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as e:
        raise PolicyError("plotting needs matplotlib: pip install 'quadzen[compare]'") from e
    if seed not in comparison.seeds:
        raise PolicyError(f"seed {seed} was not flown; the comparison has {comparison.seeds}")
    scenarios = comparison.scenarios
    fig, axes = plt.subplots(len(scenarios), 1, figsize=(10, 3.2 * len(scenarios)), squeeze=False)
    others = iter(_PALETTE)
    colours = {p: _COLOURS.get(p) or next(others, "tab:gray") for p in comparison.policies}
    for ax, scenario in zip(axes[:, 0], scenarios, strict=True):
        flights = [f for f in comparison.flights if f.scenario == scenario and f.seed == seed]
        for f in flights:
            label = f.policy + (" (crashed)" if f.crash else "")
            ax.plot(f.t, 100.0 * f.e_p, color=colours[f.policy], lw=1.0, label=label)
        ax.set_ylabel("|E_p| [cm]")
        ax.set_title(f"{scenario}, seed {seed}")
        ax.grid(alpha=0.3)
        ax.set_ylim(0.0, 1.3 * max(100.0 * float(f.e_p.max()) for f in flights))
        speed = ax.twinx()
        ref = max(flights, key=lambda f: len(f.t))
        speed.plot(ref.t, ref.ref_speed, color="black", ls="--", lw=0.8, label="reference speed")
        speed.set_ylabel("reference speed [m/s]")
        speed.set_ylim(0.0, 1.15 * max(float(ref.ref_speed.max()), 0.1))
        lines = ax.get_legend_handles_labels()
        extra = speed.get_legend_handles_labels()
        ax.legend(
            lines[0] + extra[0],
            lines[1] + extra[1],
            loc="upper right",
            fontsize=8,
            ncol=len(lines[1]) + 1,
            framealpha=0.8,
        )
    axes[-1, 0].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
