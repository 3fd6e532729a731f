"""The config schema of every component, read from the registries (uwrl.registry): a component's
own schema with its ``name``, plus what its group adds (a perception model: its checkpoint and how
it runs in the observation path). uwrl.config stores them in Hydra's ConfigStore; the builders
give a loaded config node its schema back (uwrl.build.typed)."""
from __future__ import annotations

import dataclasses
from typing import Any, Optional

from uwrl.algos.init_from import WeightsFrom
from uwrl.perception.observe import PerceptionInLoop
from uwrl.registry import DATASETS, GROUP_REGISTRIES, Entry


# what every node of a group carries beside its component's own schema
GROUP_BASES = {"perception": (PerceptionInLoop,), "algo": (WeightsFrom,)}


def node_schema(group: str, entry: Entry) -> Optional[type]:
    """The entry's schema with ``name`` and what its group adds (``in_loop=False``: nothing added)."""
    extra = GROUP_BASES.get(group, ()) if entry.info.get("in_loop", True) else ()
    bases = tuple(b for b in extra if entry.schema is None or not issubclass(entry.schema, b))
    schema = entry.node_schema()
    if schema is None or not bases:
        return schema
    return dataclasses.make_dataclass(schema.__name__, [], bases=(schema, *bases), namespace={"__doc__": schema.__doc__})


def schemas() -> dict[str, dict[str, type]]:
    """group -> name -> the config node's dataclass, from the registries (read when called, so a
    component declared after import, e.g. by a test, is included)."""
    out = {g: {e.name: node_schema(g, e) for e in reg.entries() if e.schema is not None}
           for g, reg in GROUP_REGISTRIES.items()}
    out["dataset"] = {e.name: e.schema for e in DATASETS.entries()}   # presets, by simulator
    return out


def schema_of(group: str, node: Any) -> Optional[type]:
    """The schema of a group's config node (by its ``name``; a dataset preset by its simulator)."""
    items = schemas().get(group, {})
    return items.get(node.get("name")) or items.get(node.get("simulator"))
