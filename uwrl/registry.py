"""Name -> builder registries. A config file's name (``conf/<group>/<name>.yaml``) is its key."""
from __future__ import annotations

from typing import Any, Callable


class RegistryError(KeyError):
    """Unknown name; the message lists the known ones."""

    def __str__(self) -> str:  # KeyError quotes its message; we want it plain
        return str(self.args[0])


class Registry:
    def __init__(self, group: str):
        self.group = group
        self._items: dict[str, Any] = {}

    def register(self, name: str) -> Callable[[Any], Any]:
        def deco(obj: Any) -> Any:
            if name in self._items:
                raise ValueError(f"{self.group} '{name}' registered twice")
            self._items[name] = obj
            return obj

        return deco

    def get(self, name: str) -> Any:
        if name not in self._items:
            known = ", ".join(sorted(self._items)) or "(none)"
            raise RegistryError(f"unknown {self.group} '{name}'; known: {known}")
        return self._items[name]

    def names(self) -> list[str]:
        return sorted(self._items)

    def __contains__(self, name: str) -> bool:
        return name in self._items


SIMS = Registry("sim")
TASKS = Registry("task")
PERCEPTION = Registry("perception")
ALGOS = Registry("algo")
NETWORKS = Registry("network")

# config group -> registry whose keys must match that group's file names
GROUP_REGISTRIES = {"sim": SIMS, "task": TASKS, "perception": PERCEPTION, "algo": ALGOS}


def load_all() -> None:
    """Import every module that registers something (the registries are filled on import)."""
    import uwrl.algos  # noqa: F401
    import uwrl.envs  # noqa: F401
    import uwrl.perception  # noqa: F401
    import uwrl.sim  # noqa: F401
