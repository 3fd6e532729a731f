"""What a task core checks of the sims it is given."""
from __future__ import annotations


def per_env_sims(sim, n: int, cls: type, prefix: str) -> list | None:
    """``sim`` when it is one ``cls`` per env (a list, as ``uwrl.build.make_sims`` builds them),
    checked; None when it is not a list (direct use: one sim, a config or nothing)."""
    if not isinstance(sim, (list, tuple)):
        return None
    given = list(sim)
    if len(given) != n or not all(isinstance(g, cls) for g in given):
        raise ValueError(f"{prefix}sim: a list of {n} {cls.__name__} (one per env) expected, got {len(given)} "
                         f"(fix: build them with uwrl.build.make_sims)")
    return given
