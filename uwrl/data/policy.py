"""Scripted exploration policy for dataset recording: a wandering vehicle that avoids obstacles
with the ground-truth depth of its camera (no learning, no look-ahead beyond one frame).

The policy acts once per recorded frame and its velocity command (surge m/s, yaw rate rad/s,
heave rate m/s, body FRD / NED: + yaw turns to starboard, + heave goes down) is held by the
:class:`~uwrl.control.VelocityController` over the control steps until the next frame. See
:class:`WanderPolicyConfig` for the rule and its settings.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from uwrl.sim.frames import wrap_angle

from .settings import finite, need

__all__ = ["WanderPolicy", "WanderPolicyConfig", "free_distances"]


@dataclass
class WanderPolicyConfig:
    """The scripted exploration policy (``uwrl.data.policy.WanderPolicy``), acting at the frame rate.

    ``wander``: cruise at ``cruise_speed`` with a smooth random walk of the yaw rate (an
    Ornstein-Uhlenbeck process: std ``yaw_noise``, correlation time ``yaw_tau``) and of the heave
    rate (``heave_noise``, ``heave_tau``); obstacles are avoided with the ground-truth depth of the
    left camera (free distance = 10th percentile of the depth in the left / centre / right thirds
    of the rows around the horizon): below ``turn_distance`` ahead it slows to ``turn_speed`` and
    turns at ``max_yaw_rate`` toward the freer side until ``clear_distance`` is free ahead; a
    left/right imbalance adds ``avoid_gain`` x (right - left) / (right + left) to the yaw rate; more
    than ``boundary_margin`` past the field's inner edge it steers back toward the centre.
    """

    kind: str = "wander"
    cruise_speed: float = 0.5         # m/s
    turn_speed: float = 0.1           # m/s while turning away from an obstacle
    max_yaw_rate: float = 0.6         # rad/s (body FRD r, + = starboard)
    yaw_noise: float = 0.2            # rad/s, stationary std of the yaw-rate walk
    yaw_tau: float = 2.0              # s
    heave_noise: float = 0.08         # m/s, stationary std of the heave-rate walk (NED, + = down)
    heave_tau: float = 3.0            # s
    turn_distance: float = 2.0        # m free ahead below which it turns away
    clear_distance: float = 3.5       # m free ahead above which it cruises again
    avoid_gain: float = 0.3           # rad/s at full left/right imbalance
    boundary_margin: float = 3.0      # m inside the field's edge before it steers back to the centre
    depth_margin: float = 0.5         # m: the depth reference stays this far inside the scene's band
    start_clearance: float = 1.5      # m: a sequence starts this far from every obstacle footprint

    def check(self) -> None:
        need(self.kind == "wander", f"policy.kind must be wander (got {self.kind!r}) (fix: policy.kind=wander)")
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "kind":
                continue
            need(finite(v) and v >= 0, f"policy.{f.name} must be a finite number >= 0 (got {v!r}) "
                                     f"(fix: e.g. policy.{f.name}={getattr(WanderPolicyConfig, f.name)})")
        need(self.cruise_speed > 0 and self.yaw_tau > 0 and self.heave_tau > 0,
             "policy.cruise_speed, yaw_tau and heave_tau must be > 0 (fix: e.g. the defaults 0.5, 2.0, 3.0)")
        need(self.turn_distance < self.clear_distance,
             f"policy.turn_distance ({self.turn_distance}) must be < policy.clear_distance ({self.clear_distance}) "
             f"(fix: e.g. 2.0 and 3.5 m)")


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
