"""The wheel as a user gets it (issue 28): installed into a fresh venv, run from a directory
outside the checkout with HOME empty and no cargo or rustc on PATH. Decoy `quadzen` binaries
wait where the checkout's build would be found ($CARGO_TARGET_DIR, ~/.cache/quadzen/target)
and on PATH: the installed package must start its own binary, never one of those.

The wheel is the one `make wheel` built in the same run ($QUADZEN_WHEEL_DIR), else one built
here with maturin."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
import tomllib

from conftest import BINARY, free_port

REPO = Path(__file__).resolve().parents[1]
VERSION = tomllib.loads((REPO / "Cargo.toml").read_text())["workspace"]["package"]["version"]
DECOY = """#!/bin/sh
echo "$0 $*" >> {marker}
exit 3
"""


def _wheel(tmp: Path) -> Path:
    given = os.environ.get("QUADZEN_WHEEL_DIR")
    if given:
        wheels = sorted(Path(given).glob(f"quadzen-{VERSION}-*.whl"))
        assert len(wheels) == 1, (
            f"expected one quadzen {VERSION} wheel in {given}, found {wheels}; run `make wheel`"
        )
        return wheels[0]
    maturin = shutil.which("maturin") or str(Path(sys.executable).parent / "maturin")
    assert Path(maturin).is_file(), "no maturin to build the wheel: run `make wheel`, or pip install maturin"
    subprocess.run([maturin, "build", "--release", "--quiet", "--out", str(tmp)], cwd=REPO, check=True)
    return next(tmp.glob(f"quadzen-{VERSION}-*.whl"))


@dataclass
class Installed:
    venv: Path
    env: dict[str, str]
    work: Path
    marker: Path

    @property
    def python(self) -> str:
        return str(self.venv / "bin" / "python")

    @property
    def binary(self) -> Path:
        return self.venv / "bin" / "quadzen"

    def run(
        self, *args: str, path: str | None = None, check: bool = True
    ) -> subprocess.CompletedProcess[str]:
        env = dict(self.env, PATH=path or self.env["PATH"])
        proc = subprocess.run(args, cwd=self.work, env=env, capture_output=True, text=True, timeout=120)
        if check:
            assert proc.returncode == 0, f"{args} exited {proc.returncode}:\n{proc.stdout}\n{proc.stderr}"
        return proc

    def python_code(self, code: str, check: bool = True) -> subprocess.CompletedProcess[str]:
        return self.run(self.python, "-c", code, check=check)

    def stop_server(self) -> None:
        """Stops the embedded server a client of this venv started, if it still runs."""
        slug = self.env["QUADZEN_ENDPOINT"].replace("/", "_").replace(":", "_")
        record = Path(self.env["HOME"]) / ".cache/quadzen/servers" / f"{slug}.json"
        if record.is_file():
            pid = json.loads(record.read_text())["pid"]
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, 9)
            record.unlink()

    def decoys_called(self) -> str:
        return self.marker.read_text() if self.marker.exists() else ""


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Installed]:
    tmp = tmp_path_factory.mktemp("wheel")
    wheel = _wheel(tmp / "built")
    # maturin's audit picks the oldest manylinux tag the binary's glibc symbols allow; a plain
    # `linux` tag would mean it linked something outside manylinux's libraries.
    assert "-py3-none-manylinux_" in wheel.name, wheel.name
    venv, home, work = tmp / "venv", tmp / "home", tmp / "work"
    home.mkdir()
    work.mkdir()
    # pip's cache keeps the install to seconds; it and pip's and TLS's settings are all the
    # install takes from the caller's environment.
    pip_env = {k: v for k, v in os.environ.items() if k.startswith(("PIP_", "SSL_CERT", "REQUESTS_CA"))}
    pip_env.setdefault("PIP_CACHE_DIR", str(Path.home() / ".cache" / "pip"))
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(venv / "bin" / "python"), "install", "-q",
         "--disable-pip-version-check", str(wheel)],
        check=True, cwd=work, env={**pip_env, "PATH": "/usr/bin:/bin", "HOME": str(home)},
    )  # fmt: skip
    marker = tmp / "decoys-called"
    decoys = [tmp / "decoy-target" / "release", home / ".cache/quadzen/target/release", tmp / "decoy-bin"]
    for d in decoys:
        d.mkdir(parents=True)
        (d / "quadzen").write_text(DECOY.format(marker=marker))
        (d / "quadzen").chmod(0o755)
    env = {
        # Not activated: the venv's bin is not on PATH, a decoy is.
        "PATH": f"{tmp / 'decoy-bin'}:/usr/bin:/bin",
        "HOME": str(home),
        "CARGO_TARGET_DIR": str(tmp / "decoy-target"),
        "QUADZEN_ENDPOINT": f"tcp/127.0.0.1:{free_port()}",
        "QUADZEN_IDLE_EXIT": "30",
    }
    for tool in ("cargo", "rustc"):
        assert shutil.which(tool, path=f"{venv / 'bin'}:{env['PATH']}") is None, (
            f"{tool} is on the test's PATH"
        )
    inst = Installed(venv, env, work, marker)
    try:
        yield inst
    finally:
        inst.stop_server()


FLY_100_STEPS = """
import json, os, sys
import gymnasium, numpy as np
import quadzen
from quadzen import _embedded

assert quadzen.__file__.startswith(sys.prefix), quadzen.__file__
env = gymnasium.make("quadzen/Track-v0", scenario="circle", render_mode="rgb_array")
obs, info = env.reset(seed=0)
for _ in range(100):
    obs, reward, terminated, truncated, info = env.step(np.zeros(4, np.float32))
frame = env.render()
record = _embedded.record(os.environ["QUADZEN_ENDPOINT"])
print(json.dumps({"binary": record.binary, "frame": list(frame.shape), "t": float(info["t"]),
                  "finite": bool(np.isfinite(obs).all()), "version": quadzen.__version__}))
env.close()
"""


def test_the_installed_wheel_starts_its_own_binary_and_flies(installed: Installed) -> None:
    out = json.loads(installed.python_code(FLY_100_STEPS).stdout.strip().splitlines()[-1])
    assert installed.decoys_called() == "", "the installed package started a binary outside the wheel"
    assert Path(out["binary"]) == installed.binary.resolve()
    assert out["frame"][2] == 3 and out["frame"][0] > 0 and out["frame"][1] > 0
    assert out["t"] > 0 and out["finite"]
    assert out["version"] == VERSION


def test_the_wheels_binary_is_on_the_venvs_path_with_the_checkouts_build_id(installed: Installed) -> None:
    path = f"{installed.venv / 'bin'}:/usr/bin:/bin"
    version = installed.run("quadzen", "--version", path=path).stdout.strip()
    assert version.startswith(f"quadzen {VERSION} (build "), version
    if BINARY:
        # Built from the same tree as `make build`'s binary: the same build id.
        ours = subprocess.run(
            [BINARY, "--version"], capture_output=True, text=True, check=True
        ).stdout.strip()
        assert version == ours
    fly = installed.run("quadzen", "fly", "-s", "circle", path=path)
    assert "E_a" in fly.stdout + fly.stderr, fly.stdout
    assert installed.decoys_called() == ""


def test_a_process_that_never_imports_quadzen_knows_the_id(installed: Installed) -> None:
    code = (
        "import sys, gymnasium\n"
        "assert 'quadzen' not in sys.modules\n"
        "assert 'quadzen/Track-v0' in gymnasium.registry, 'the id is not registered'\n"
        "assert 'quadzen' not in sys.modules, 'registering imported quadzen'\n"
        "env = gymnasium.make('quadzen/Track-v0', scenario='hover')\n"
        "env.reset(seed=1)\n"
        "env.close()\n"
    )
    installed.python_code(code)
    assert installed.decoys_called() == ""


def test_an_installed_wheel_with_its_binary_of_another_build_or_missing_says_so(installed: Installed) -> None:
    installed.python_code(FLY_100_STEPS)  # a server of the wheel's build stays up, idle
    real = installed.binary.with_name("quadzen.real")
    installed.binary.rename(real)
    try:
        # What a pip upgrade looks like while the old server still runs: another build in bin/.
        installed.binary.write_text(
            "#!/bin/sh\n"
            f'[ "$1" = --version ] && {{ echo "quadzen {VERSION} (build 0123456789abcdef)"; exit 0; }}\n'
            f'exec {real} "$@"\n'
        )
        installed.binary.chmod(0o755)
        make = "import gymnasium; gymnasium.make('quadzen/Track-v0')"
        other = installed.python_code(make, check=False)
        assert other.returncode != 0
        assert "quadzen.errors.ServerBuildMismatch" in other.stderr, other.stderr
        assert "is build 0123456789abcdef" in other.stderr and "kill " in other.stderr, other.stderr

        installed.stop_server()
        installed.binary.unlink()
        missing = installed.python_code(make, check=False)
        assert missing.returncode != 0
        assert "quadzen.errors.ServerUnavailable" in missing.stderr, missing.stderr
        assert str(installed.binary) in missing.stderr and "pip install --force-reinstall" in missing.stderr
        assert installed.decoys_called() == "", "with its binary gone, the package started another"
    finally:
        installed.binary.unlink(missing_ok=True)
        real.rename(installed.binary)
