"""Scripted exploration policy for dataset recording: a wandering vehicle that avoids obstacles
with the ground-truth depth of its camera (no learning, no look-ahead beyond one frame).

The policy acts once per recorded frame and its velocity command (surge m/s, yaw rate rad/s,
heave rate m/s, body FRD / NED: + yaw turns to starboard, + heave goes down) is held by the
:class:`~uwrl.control.VelocityController` over the control steps until the next frame. See
:class:`uwrl.data.settings.WanderPolicyConfig` for the rule and its settings.
"""
from __future__ import annotations

import math

import numpy as np

from uwrl.sim.frames import wrap_angle

from .settings import WanderPolicyConfig

__all__ = ["WanderPolicy", "free_distances"]


def free_distances(depth: np.ndarray, far: float) -> tuple[float, float, float]:
    """(left, centre, right) free distance (m): the 10th percentile of the planar depth in each
    third of the image columns, over the rows between 30 % and 70 % of the height (around the
    horizon of a forward-looking camera: the obstacles, not the seafloor); nothing hit = ``far``."""
    d = np.asarray(depth, np.float32)
    H, W = d.shape
    band = d[int(0.3 * H): max(int(0.3 * H) + 1, int(math.ceil(0.7 * H)))]
    band = np.where(np.isfinite(band), band, np.float32(far))
    cols = np.array_split(np.arange(W), 3)
    return tuple(float(np.percentile(band[:, c], 10)) for c in cols)


class WanderPolicy:
    """``reset(rng)`` per sequence, then ``__call__(depth, eta)`` once per frame -> (surge, yaw rate, heave rate)."""

    def __init__(self, cfg: WanderPolicyConfig, dt: float, far: float, field_size: tuple[float, float]):
        self.cfg, self.dt, self.far = cfg, float(dt), float(far)
        self.half = (0.5 * field_size[0], 0.5 * field_size[1])
        self.rng = np.random.default_rng(0)
        self.yaw_walk = 0.0
        self.heave_walk = 0.0
        self.turning = 0          # 0 cruising, +1 / -1 turning to starboard / port
        self.mode = "cruise"

    def reset(self, rng: np.random.Generator) -> None:
        c = self.cfg
        self.rng = rng
        self.yaw_walk = float(rng.normal(0.0, c.yaw_noise)) if c.yaw_noise > 0 else 0.0
        self.heave_walk = float(rng.normal(0.0, c.heave_noise)) if c.heave_noise > 0 else 0.0
        self.turning = 0
        self.mode = "cruise"

    def _ou(self, x: float, std: float, tau: float) -> float:
        """One exact Ornstein-Uhlenbeck step of length dt (stationary std ``std``)."""
        if std <= 0:
            return 0.0
        a = math.exp(-self.dt / tau)
        return a * x + std * math.sqrt(1.0 - a * a) * float(self.rng.normal())

    def __call__(self, depth: np.ndarray, eta: np.ndarray) -> tuple[float, float, float]:
        c = self.cfg
        left, centre, right = free_distances(depth, self.far)
        self.yaw_walk = self._ou(self.yaw_walk, c.yaw_noise, c.yaw_tau)
        self.heave_walk = self._ou(self.heave_walk, c.heave_noise, c.heave_tau)
        if self.turning == 0 and centre < c.turn_distance:
            self.turning = 1 if right >= left else -1
        elif self.turning != 0 and centre > c.clear_distance:
            self.turning = 0
        n, e, psi = float(eta[0]), float(eta[1]), float(eta[5])
        if self.turning:
            self.mode = "turn"
            return c.turn_speed, self.turning * c.max_yaw_rate, self.heave_walk
        yaw = self.yaw_walk + c.avoid_gain * (right - left) / max(right + left, 1e-6)
        if abs(n) > self.half[0] - c.boundary_margin or abs(e) > self.half[1] - c.boundary_margin:
            self.mode = "return"
            err = float(wrap_angle(math.atan2(-e, -n) - psi))      # bearing of the field's centre
            yaw += 1.0 * err
        else:
            self.mode = "cruise"
        # slow down as the way ahead closes in (full speed from clear_distance on)
        frac = (centre - c.turn_distance) / max(c.clear_distance - c.turn_distance, 1e-6)
        surge = c.cruise_speed * float(np.clip(0.4 + 0.6 * frac, 0.4, 1.0))
        return surge, float(np.clip(yaw, -c.max_yaw_rate, c.max_yaw_rate)), self.heave_walk
