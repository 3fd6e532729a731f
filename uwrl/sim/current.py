"""Ocean current: constant world velocity plus a first-order Gauss-Markov process.

Per vehicle i and world axis k (NED, m/s)::

    v_c[i, k](t) = mean[i, k] + b[i, k](t)
    db = -b / tau dt + sigma sqrt(2 / tau) dW          (Ornstein-Uhlenbeck)

discretised exactly for any step dt::

    b[t + dt] = phi b[t] + sigma sqrt(1 - phi^2) xi,    phi = exp(-dt / tau),  xi ~ N(0, 1)

so the stationary std is ``sigma`` and the autocorrelation is ``exp(-|lag| / tau)``
(correlation time ``tau``). ``reset`` draws b from the stationary law N(0, sigma^2), so
statistics hold from the first sample. ``std = 0`` gives a constant current. The model
acts on the vehicle through the relative velocity nu_r = nu - nu_c (see hydrodynamics).
"""
from __future__ import annotations

import numpy as np

__all__ = ["CurrentModel"]


class CurrentModel:
    """Batched current for n vehicles. ``velocity`` is (n, 3) in world NED, m/s."""

    def __init__(
        self,
        n: int,
        mean=(0.0, 0.0, 0.0),
        std=0.0,
        tau: float = 10.0,
        rng: np.random.Generator | int | None = None,
    ):
        if int(n) < 1:
            raise ValueError(f"current: n must be >= 1, got {n} (fix: one row per vehicle)")
        self.n = int(n)
        self.mean = np.broadcast_to(np.asarray(mean, dtype=np.float64), (self.n, 3)).copy()
        std = np.asarray(std, dtype=np.float64)
        if np.any(std < 0):
            raise ValueError(f"current: std must be >= 0, got {std} (fix: a standard deviation in m/s)")
        self.std = np.broadcast_to(std, (3,)).copy()  # per world axis
        tau = float(tau)
        if not np.isfinite(tau) or tau <= 0:
            raise ValueError(f"current: tau must be a finite correlation time > 0 s, got {tau} (fix: e.g. tau=10.0)")
        self.tau = tau
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self.b = np.zeros((self.n, 3))
        self.reset()

    def reset(self, idx=None) -> None:
        """Redraw the stochastic part from its stationary law, for all vehicles or rows ``idx``."""
        if idx is None:
            self.b = self.rng.standard_normal((self.n, 3)) * self.std
        else:
            rows = np.arange(self.n)[idx]
            self.b[rows] = self.rng.standard_normal((rows.size, 3)) * self.std

    def step(self, dt: float) -> None:
        """Advance the Gauss-Markov part by dt seconds (exact)."""
        phi = np.exp(-float(dt) / self.tau)
        self.b = phi * self.b + self.std * np.sqrt(1.0 - phi * phi) * self.rng.standard_normal((self.n, 3))

    @property
    def velocity(self) -> np.ndarray:
        """Current velocity in world NED (n, 3), m/s."""
        return self.mean + self.b
