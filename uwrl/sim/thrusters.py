"""Thrusters: allocation matrix, thrust curve with saturation, first-order response.

* Allocation: ``tau = f @ B.T`` (equivalently ``tau = B f``) with column i of the
  (6, n_thr) matrix ``B`` equal to ``[d_i; r_i x d_i]`` (d_i unit direction, r_i position,
  both in body FRD relative to CO). tau is (X, Y, Z, K, M, N) in N and N m.
* Thrust curve: the command is saturated to [-1, 1], then mapped to newtons with an
  asymmetric map: ``linear`` -> ``c*F_fwd`` (c >= 0) / ``c*F_rev`` (c < 0); ``quadratic``
  -> ``c|c|*F_fwd`` / ``c|c|*F_rev``. F_fwd, F_rev are per-thruster maxima (> 0).
* Response: ``f_dot = (f_cmd - f) / T`` per thruster, solved exactly:
  ``f(t) = f_cmd + (f0 - f_cmd) exp(-t / T)`` (T = 0 -> instantaneous).
"""
from __future__ import annotations

import numpy as np

from .frames import cross
from .vehicles import VehicleParams

__all__ = ["ThrusterModel"]


class ThrusterModel:
    """Static description + pure functions of one vehicle's thruster set (batched over rows)."""

    def __init__(
        self,
        positions,
        directions,
        forward_max,
        reverse_max,
        time_constant,
        curve: str = "linear",
    ):
        self.positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
        self.directions = d / np.linalg.norm(d, axis=1, keepdims=True)
        self.n = self.positions.shape[0]
        self.forward_max = np.broadcast_to(np.asarray(forward_max, np.float64), (self.n,)).copy()
        self.reverse_max = np.broadcast_to(np.asarray(reverse_max, np.float64), (self.n,)).copy()
        self.time_constant = np.broadcast_to(np.asarray(time_constant, np.float64), (self.n,)).copy()
        if curve not in ("linear", "quadratic"):
            raise ValueError(f"thrust curve '{curve}' unknown (fix: use 'linear' or 'quadratic')")
        self.curve = curve
        #: (6, n_thr) allocation matrix, tau = B @ f
        self.B = np.concatenate([self.directions, cross(self.positions, self.directions)], axis=1).T.copy()
        self._B_pinv = np.linalg.pinv(self.B)

    @classmethod
    def from_params(cls, p: VehicleParams) -> "ThrusterModel":
        return cls(
            p.thruster_positions, p.thruster_directions, p.thrust_forward_max,
            p.thrust_reverse_max, p.thruster_time_constant, p.thrust_curve,
        )

    # ------------------------------------------------------------------ curve
    def thrust_curve(self, cmd) -> np.ndarray:
        """Command (..., n_thr), saturated to [-1, 1] -> steady-state thrust in N."""
        c = np.clip(np.asarray(cmd, dtype=np.float64), -1.0, 1.0)
        shape = c * np.abs(c) if self.curve == "quadratic" else c
        return np.where(c >= 0.0, shape * self.forward_max, shape * self.reverse_max)

    def command_for(self, thrust) -> np.ndarray:
        """Inverse of :meth:`thrust_curve` (thrust in N -> command), saturated to [-1, 1]."""
        f = np.asarray(thrust, dtype=np.float64)
        x = np.where(f >= 0.0, f / self.forward_max, f / self.reverse_max)
        if self.curve == "quadratic":
            x = np.sign(x) * np.sqrt(np.abs(x))
        return np.clip(x, -1.0, 1.0)

    # ------------------------------------------------------------- allocation
    def wrench(self, thrust) -> np.ndarray:
        """Thrust per thruster (..., n_thr) in N -> body wrench (..., 6) in FRD."""
        return np.asarray(thrust, dtype=np.float64) @ self.B.T

    def allocate(self, tau) -> np.ndarray:
        """Least-norm thrusts (..., n_thr) producing wrench tau (..., 6) (pseudo-inverse; no saturation)."""
        return np.asarray(tau, dtype=np.float64) @ self._B_pinv.T

    # --------------------------------------------------------------- response
    def decay(self, dt: float) -> np.ndarray:
        """exp(-dt / T) per thruster (0 where T == 0)."""
        T = self.time_constant
        with np.errstate(divide="ignore"):
            return np.where(T > 0.0, np.exp(-dt / np.where(T > 0.0, T, 1.0)), 0.0)

    def response(self, f0, f_cmd, dt: float) -> np.ndarray:
        """Exact first-order response after dt seconds from f0 toward f_cmd (both (..., n_thr))."""
        a = self.decay(dt)
        return f_cmd + (np.asarray(f0, np.float64) - f_cmd) * a
