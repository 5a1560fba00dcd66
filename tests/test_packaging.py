"""One version and one set of dependencies for the wheel, the development install, the crate and
the server binary (issue 28). Reads files only; tests/test_wheel.py installs the real wheel."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import gymnasium
import tomllib

import _quadzen_gymnasium
import quadzen

from conftest import BINARY

REPO = Path(__file__).resolve().parents[1]


def _toml(path: str) -> dict[str, Any]:
    with (REPO / path).open("rb") as f:
        return tomllib.load(f)


def cargo_version() -> str:
    version: str = _toml("Cargo.toml")["workspace"]["package"]["version"]
    return version


def test_the_wheel_and_the_development_install_declare_the_same_package() -> None:
    wheel, dev = _toml("pyproject.toml")["project"], _toml("client_py/pyproject.toml")["project"]
    for key in ("name", "description", "requires-python", "license", "dependencies", "optional-dependencies"):
        assert wheel[key] == dev[key], (
            f"pyproject.toml and client_py/pyproject.toml differ in [project] {key}"
        )
    assert wheel["entry-points"] == dev["entry-points"]
    assert wheel["dynamic"] == ["version"], "the wheel's version must come from Cargo.toml"
    assert set(dev["optional-dependencies"]) == {"train", "compare", "test"}


def test_one_version_for_wheel_crate_binary_and_client() -> None:
    version = cargo_version()
    assert _toml("server/node/Cargo.toml")["package"]["version"] == {"workspace": True}
    assert _toml("client_py/pyproject.toml")["project"]["version"] == version
    assert quadzen.__version__ == version
    assert BINARY, "no quadzen binary; run `make build`"
    out = subprocess.run([BINARY, "--version"], capture_output=True, text=True, check=True).stdout
    assert out.startswith(f"quadzen {version} (build "), out


def test_the_maturin_build_packs_the_server_binary_with_the_python_sources() -> None:
    maturin = _toml("pyproject.toml")["tool"]["maturin"]
    assert maturin["bindings"] == "bin"
    assert (REPO / maturin["manifest-path"]).is_file()
    assert (REPO / maturin["python-source"] / "quadzen" / "__init__.py").is_file()
    wheel_files = {i["path"] for i in maturin["include"] if i["format"] == "wheel"}
    assert wheel_files == {"_quadzen_gymnasium.py", "quadzen_gymnasium.pth"}
    pth = (REPO / "client_py" / "quadzen_gymnasium.pth").read_text()
    # site.py runs a .pth line only if it starts with `import`.
    assert pth.startswith("import _quadzen_gymnasium;"), pth


def test_the_ids_registered_are_those_the_hook_registers() -> None:
    ids = {spec["id"] for spec in _quadzen_gymnasium.ENVS}
    assert ids == {"quadzen/Track-v0"}
    for spec in _quadzen_gymnasium.ENVS:
        registered = gymnasium.spec(spec["id"])
        assert registered.entry_point == spec["entry_point"]
        assert registered.vector_entry_point == spec["vector_entry_point"]


def test_the_hook_registers_when_gymnasium_is_imported_after_it() -> None:
    code = (
        "import sys, _quadzen_gymnasium; _quadzen_gymnasium.install(); import gymnasium; "
        "assert 'quadzen/Track-v0' in gymnasium.registry; assert 'quadzen' not in sys.modules; "
        "assert not any(isinstance(f, _quadzen_gymnasium._WaitForGymnasium) for f in sys.meta_path)"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO / "client_py")


def test_a_checkouts_editable_install_is_no_wheel_and_may_use_the_checkouts_build() -> None:
    from quadzen import _embedded

    assert _embedded.source_checkout() == REPO
    assert _embedded.wheel_binary() is None, "the editable install must not look like a wheel"
