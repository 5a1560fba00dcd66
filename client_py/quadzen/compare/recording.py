"""One rerun recording of a whole comparison: every policy's flight a ``<run>`` of the same
scenes (docs/viewer.md). The server logs each policy's envs to a file of its own under one
recording id; the files are then merged with the ``rerun`` binary that rerun-sdk ships,
together with a blueprint that shows every scene (each handle's own shows only its scene)."""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import uuid
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from quadzen.compare.policies import PolicyError

# The server's rerun application id: a blueprint applies to the recordings of its application.
APPLICATION_ID = "quadzen serve"


def _blueprint(scenes: Sequence[str]) -> Any:
    """The server's default layout (server/node/src/viz/blueprint.rs), for several scenes."""
    import rerun.blueprint as rrb

    def plots(s: str) -> Any:
        return rrb.Horizontal(
            rrb.TimeSeriesView(name=f"|E_p| and per-axis error: {s}", origin=f"plots/{s}/error"),
            rrb.Tabs(
                rrb.TimeSeriesView(name="c_cmd vs c", origin=f"plots/{s}/thrust"),
                rrb.TimeSeriesView(name="w_des vs w", origin=f"plots/{s}/rates"),
                rrb.TimeSeriesView(name="rotor thrusts", origin=f"plots/{s}/rotors"),
                rrb.TimeSeriesView(name="reward", origin=f"plots/{s}/reward"),
            ),
        )

    views = rrb.Horizontal(*(rrb.Spatial3DView(name=f"3D: {s}", origin=f"world/{s}") for s in scenes))
    bottom = plots(scenes[0]) if len(scenes) == 1 else rrb.Tabs(*(plots(s) for s in scenes))
    return rrb.Blueprint(rrb.Vertical(views, bottom, row_shares=[3.0, 2.0]))


def _rerun_binary() -> str:
    beside = Path(sys.executable).with_name("rerun")
    found = str(beside) if beside.is_file() else shutil.which("rerun")
    if found is None:
        raise PolicyError("saving a comparison to .rrd needs the rerun binary: pip install rerun-sdk==0.36.3")
    return found


class Recording:
    """Collects the per-policy files and merges them into ``path`` at ``finish``."""

    def __init__(self, path: Path) -> None:
        if path.suffix != ".rrd":
            raise ValueError(f"rerun={str(path)!r}: the recording must be a .rrd file")
        self.path = path
        self.recording_id = f"quadzen-compare-{uuid.uuid4()}"
        self._dir = tempfile.TemporaryDirectory(prefix="quadzen-compare-")
        self._parts: list[Path] = []

    def part(self, policy: str, scenario: str) -> Path:
        """Where the server saves this policy's flight of this scenario."""
        safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in f"{scenario}-{policy}")
        part = Path(self._dir.name) / f"{len(self._parts):03d}-{safe}.rrd"
        self._parts.append(part)
        return part

    def _layout(self, scenes: Sequence[str]) -> Path:
        """A file that activates the all-scenes blueprint; merged last, so that it wins over
        the one-scene blueprint each handle sent."""
        import rerun as rr

        path = Path(self._dir.name) / "layout.rrd"
        rec = rr.RecordingStream(APPLICATION_ID, recording_id=self.recording_id)
        rec.save(path)
        rec.send_blueprint(_blueprint(scenes), make_active=True, make_default=True)
        rec.flush()
        rec.disconnect()
        return path

    def finish(self, scenes: Sequence[str]) -> None:
        parts = [p for p in self._parts if p.is_file()]
        if not parts:
            raise PolicyError("the server saved no recording (see the UserWarning above)")
        parts.append(self._layout(scenes))
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self.path.open("wb") as out:
            done = subprocess.run(
                [_rerun_binary(), "rrd", "merge", *map(str, parts)],
                stdout=out,
                stderr=subprocess.PIPE,
                check=False,
            )
        if done.returncode != 0:
            raise PolicyError(f"rerun rrd merge failed: {done.stderr.decode(errors='replace').strip()}")
        self._dir.cleanup()
