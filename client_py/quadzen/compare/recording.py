"""One rerun recording of a whole comparison: every policy's flight a ``<run>`` of the same
scenes (docs/viewer.md). The server logs each policy's envs to a file of its own under one
recording id; the files are then merged with the ``rerun`` binary that rerun-sdk ships."""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import uuid
from pathlib import Path

from quadzen.compare.policies import PolicyError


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

    def finish(self) -> None:
        parts = [p for p in self._parts if p.is_file()]
        if not parts:
            raise PolicyError("the server saved no recording (see the UserWarning above)")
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
