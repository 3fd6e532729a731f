"""Settings dataclasses from plain mappings (dicts, OmegaConf nodes): one rule for all of sim/."""
from __future__ import annotations

from dataclasses import fields
from typing import Any, Mapping


def dataclass_from_mapping(cls, m: Mapping[str, Any] | Any | None, label: str):
    """``cls(**m)``; None gives the defaults, an instance passes through, an unknown key is a
    one-line error that lists the known ones."""
    if m is None:
        return cls()
    if isinstance(m, cls):
        return m
    m = dict(m)
    known = {f.name for f in fields(cls)}
    extra = sorted(set(m) - known)
    if extra:
        raise ValueError(f"{label}: unknown key(s) {', '.join(extra)} (fix: use {', '.join(sorted(known))})")
    return cls(**m)
