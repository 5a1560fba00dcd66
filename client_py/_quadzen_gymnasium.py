"""quadzen's gymnasium ids, registered in every process of an environment that has quadzen
installed, so ``gymnasium.make("quadzen/Track-v0")`` works in a worker, a CLI or a notebook that
never imported quadzen.

gymnasium 1.x no longer reads the ``gymnasium.envs`` entry-point group (its plugin loader was
removed in 1.0), so the wheel also ships ``quadzen_gymnasium.pth``: at interpreter start-up it
imports this module, which costs a few microseconds and imports nothing else; it waits for
``gymnasium.envs`` to be imported and then registers the ids, as strings, so quadzen itself is
imported only when an env is made. ``import quadzen`` registers them too (a source checkout's
editable install has no ``.pth``). It is a top-level module, outside the ``quadzen`` package,
because importing anything inside that package imports the whole client (Zenoh included).
"""

from __future__ import annotations

import sys

# This module runs at every interpreter start-up: import nothing for the annotations.
TYPE_CHECKING = False
if TYPE_CHECKING:
    from collections.abc import Sequence
    from types import ModuleType
    from typing import Any

#: What ``gymnasium.register`` gets for each id.
ENVS: tuple[dict[str, str], ...] = (
    {
        "id": "quadzen/Track-v0",
        "entry_point": "quadzen.env:TrackEnv",
        "vector_entry_point": "quadzen.vector:TrackVectorEnv",
    },
)


def register_envs() -> None:
    """Registers every id of ``ENVS`` that gymnasium does not have yet (also the
    ``gymnasium.envs`` entry point, for tools that read that group)."""
    from gymnasium.envs.registration import register, registry

    for spec in ENVS:
        if spec["id"] not in registry:
            register(
                id=spec["id"], entry_point=spec["entry_point"], vector_entry_point=spec["vector_entry_point"]
            )


class _RegisterAfter:
    """The loader of ``gymnasium.envs``, which registers ``ENVS`` once that module has run."""

    def __init__(self, loader: Any) -> None:
        self._loader = loader

    def create_module(self, spec: Any) -> ModuleType | None:
        module: ModuleType | None = self._loader.create_module(spec)
        return module

    def exec_module(self, module: ModuleType) -> None:
        self._loader.exec_module(module)
        # Never let a registration problem break `import gymnasium`: the ids are then
        # missing, and `gymnasium.make` says so, as it would without this hook.
        try:
            register_envs()
        except Exception as e:
            print(f"quadzen: could not register its gymnasium ids: {e!r}", file=sys.stderr)

    def __getattr__(self, name: str) -> Any:
        # get_data, get_resource_reader, is_package, ...: the real loader's.
        return getattr(self._loader, name)


class _WaitForGymnasium:
    """A meta-path finder that only watches for ``gymnasium.envs``, then leaves ``sys.meta_path``."""

    def find_spec(self, name: str, path: Sequence[str] | None, target: ModuleType | None = None) -> Any:
        if name != "gymnasium.envs":
            return None
        sys.meta_path[:] = [f for f in sys.meta_path if f is not self]
        for finder in sys.meta_path:
            find = getattr(finder, "find_spec", None)
            spec = find(name, path, target) if find else None
            if spec is not None:
                if spec.loader is not None:
                    spec.loader = _RegisterAfter(spec.loader)
                return spec
        return None


def install() -> None:
    """Registers now if gymnasium is already imported, else as soon as it is."""
    if "gymnasium.envs" in sys.modules:
        register_envs()
    elif not any(isinstance(f, _WaitForGymnasium) for f in sys.meta_path):
        sys.meta_path.insert(0, _WaitForGymnasium())
