"""Simulator backends: physics and rendering only (no rewards, no torch)."""
from uwrl.sim import arm2d  # noqa: F401
from uwrl.sim import underwater  # noqa: F401,E402
from uwrl.registry import SIMS  # noqa: E402
from uwrl.sim.hydrodynamics import make_fossen  # noqa: E402

SIMS.register("fossen")(make_fossen)
