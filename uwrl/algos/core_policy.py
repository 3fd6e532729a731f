"""What every policy that reads its task core has in common (the quadrotor expert, the depth planner,
a frozen WPNet): built from its config dataclass, attached to the core it flies (``attach_core``: the
evaluator attaches it to its own), nothing learned to save."""
from __future__ import annotations


class CorePolicy:
    """``config_cls``: the algo's config dataclass (a config node of its fields is turned into it)."""

    config_cls: type | None = None

    def __init__(self, cfg, env=None):
        cls = self.config_cls
        self.cfg = cfg if cls is None or isinstance(cfg, cls) else cls(
            **{k: getattr(cfg, k) for k in cls.__dataclass_fields__ if hasattr(cfg, k)})
        self.core = None
        core = getattr(env, "core", env)
        if core is not None:
            self.attach_core(core)

    def attach_core(self, core) -> None:   # pragma: no cover - each policy checks and reads its core
        raise NotImplementedError

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, sd: dict) -> None:
        pass


def require_waypoint_core(core, algo: str) -> None:
    """One-line error unless ``core`` takes waypoints (task=quad_waypoint)."""
    if not getattr(core, "waypoint_mode", False):
        raise ValueError(f"algo={algo} sends waypoints: it flies task=quad_waypoint, got task core "
                         f"{type(core).__name__} (fix: task=quad_waypoint)")
