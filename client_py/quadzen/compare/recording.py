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
from typing import IO

from quadzen._embedded import find_server_binary
from quadzen.compare.policies import PolicyError


def _binary(name: str, hint: str) -> str:
    beside = Path(sys.executable).with_name(name)
    found = str(beside) if beside.is_file() else shutil.which(name)
    if found is None:
        raise PolicyError(f"saving a comparison to .rrd needs the {name} binary: {hint}")
    return found


def _run(argv: list[str], what: str, stdout: IO[bytes] | None = None) -> None:
    done = subprocess.run(argv, stdout=stdout, stderr=subprocess.PIPE, check=False)
    if done.returncode != 0:
        raise PolicyError(f"{what} failed: {done.stderr.decode(errors='replace').strip()}")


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
        """A file that activates the all-scenes blueprint, written by the server binary (the
        layout is the server's knowledge); merged last, so that it wins over the one-scene
        blueprint each handle sent."""
        path = Path(self._dir.name) / "layout.rrd"
        server = find_server_binary()
        if server is None:
            raise PolicyError("the layout of a merged recording comes from the quadzen binary; none found")
        scene_args = [a for s in scenes for a in ("--scene", s)]
        _run(
            [server, "blueprint", *scene_args, "--out", str(path), "--recording-id", self.recording_id],
            "quadzen blueprint",
        )
        return path

    def finish(self, scenes: Sequence[str]) -> None:
        parts = [p for p in self._parts if p.is_file()]
        if not parts:
            raise PolicyError("the server saved no recording (see the UserWarning above)")
        parts.append(self._layout(scenes))
        self.path.parent.mkdir(parents=True, exist_ok=True)
        rerun = _binary("rerun", "pip install rerun-sdk==0.36.3")
        with self.path.open("wb") as out:
            _run([rerun, "rrd", "merge", *map(str, parts)], "rerun rrd merge", stdout=out)
        self._dir.cleanup()
