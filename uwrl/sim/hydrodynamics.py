"""Fossen 6-DOF underwater-vehicle model, batched over N vehicles (NumPy, float64).

Equations (Fossen 2011, "Handbook of Marine Craft Hydrodynamics and Motion Control")::

    eta_dot = J(eta) nu                                           (kinematics, eq. 2.40)
    M_RB nu_dot + C_RB(nu) nu + M_A nu_r_dot + C_A(nu_r) nu_r
                + D(nu_r) nu_r + g(eta) = tau                     (eq. 10.1-style, relative velocity)

* eta = (x, y, z, phi, theta, psi): position in world NED (m) and ZYX Euler angles (rad).
* nu = (u, v, w, p, q, r): body FRD linear (m/s) and angular (rad/s) velocity about CO.
* nu_c = (R^T v_c, 0, 0, 0): current in body axes (v_c world NED, irrotational), and
  nu_r = nu - nu_c. With v_c constant in the world over a physics step,
  nu_c_dot = (-omega x R^T v_c, 0), so the equation solved for nu_dot is::

      M nu_dot = tau - C_RB(nu) nu - C_A(nu_r) nu_r - D(nu_r) nu_r - g(eta) + M_A nu_c_dot

  with **M = M_RB + M_A** (added mass is inside the mass matrix, constant, inverted once;
  nothing is lagged, so Z_wdot > m is stable at any usual step).
* M_RB about CO with CG offset r_g (eq. 3.44); I_b = I_g - m S(r_g)^2.
* C_RB(nu) nu = [m (w x v + w x (w x r_g)); w x I_b w + m r_g x (w x v)], i.e. the
  linear-velocity-independent skew-symmetric parametrisation (eq. 3.57-3.63).
* C_A(nu_r) = [[0, -S(a1)], [-S(a1), -S(a2)]] with (a1, a2) = M_A nu_r (eq. 6.43/6.46,
  Kirchhoff form, skew-symmetric). Its yaw row gives the Munk moment
  N = (Y_vdot - X_udot) u_r v_r (derivatives negative).
* D(nu_r) = diag(d_lin) + diag(d_quad) |nu_r| (magnitudes from the vehicle YAML).
* g(eta) from W = m g at r_g and B = rho g V at r_b (eq. 4.6, written with R^T e3).
* Thrusters: tau = B f (see :mod:`uwrl.sim.thrusters`), f first-order toward the curve
  value of the command (exact exponential, evaluated at each RK4 stage time).

Integration: classic RK4 with a fixed physics step ``1/physics_hz``; ``step`` advances one
control period = ``physics_hz/control_hz`` (a checked integer) physics steps with the
thruster command held. Orientation is integrated internally as a **unit quaternion**
(x, y, z, w), q_dot = 0.5 q (x) (omega, 0), renormalised after every physics step, so
there is no Euler singularity at pitch +-90 deg; ``eta`` is reported with ZYX Euler angles
(:func:`uwrl.sim.frames.quat_to_euler`, phi/psi ill-defined exactly at gimbal lock).
The current is held constant over each physics step and advanced (exactly) after it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uwrl.registry import SIMS

from .current import CurrentModel
from .frames import cross, euler_to_quat, euler_to_rotmat, quat_multiply, quat_normalize, quat_to_euler, quat_to_rotmat, skew
from .thrusters import ThrusterModel
from .vehicles import VehicleParams

__all__ = [
    "FossenModel", "check_rates",
    "coriolis_rb", "coriolis_added", "damping", "restoring",
    "coriolis_rb_matrix", "coriolis_added_matrix",
]


# --------------------------------------------------------------------- settings
def check_rates(physics_hz: float, control_hz: float) -> int:
    """Return the number of physics substeps per control period, or raise a one-line ValueError."""
    try:
        ph, ch = float(physics_hz), float(control_hz)
    except (TypeError, ValueError):
        raise ValueError(
            f"physics_hz={physics_hz!r} and control_hz={control_hz!r} must be numbers (fix: e.g. physics_hz=240, control_hz=20)"
        ) from None
    if not (math.isfinite(ph) and math.isfinite(ch) and ph > 0 and ch > 0):
        raise ValueError(
            f"physics_hz={physics_hz} and control_hz={control_hz} must be positive finite rates (fix: e.g. physics_hz=240, control_hz=20)"
        )
    ratio = ph / ch
    k = round(ratio)
    if k < 1 or abs(ratio - k) > 1e-9 * max(1.0, ratio):
        hint = ", ".join(f"{ph / j:g}" for j in (1, 2, 3, 4, 6, 8, 12) if ph / j <= ph)
        raise ValueError(
            f"physics_hz={physics_hz:g} is not an integer multiple of control_hz={control_hz:g} (ratio {ratio:.4g}) "
            f"(fix: set control_hz to physics_hz/k for an integer k, e.g. {hint})"
        )
    return int(k)


# -------------------------------------------------------------- force terms (pure)
def coriolis_rb(mass: float, r_g: np.ndarray, I_b: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """C_RB(nu) nu, (N, 6). I_b is the inertia about CO."""
    v, w = nu[..., :3], nu[..., 3:]
    wxv = cross(w, v)
    rg = np.broadcast_to(r_g, v.shape)
    lin = mass * (wxv + cross(w, cross(w, rg)))
    ang = cross(w, w @ I_b.T) + mass * cross(rg, wxv)
    return np.concatenate([lin, ang], axis=-1)


def coriolis_added(M_A: np.ndarray, nu_r: np.ndarray) -> np.ndarray:
    """C_A(nu_r) nu_r = [w x a1; v x a1 + w x a2], (a1, a2) = M_A nu_r, (N, 6)."""
    a = nu_r @ M_A.T
    a1, a2 = a[..., :3], a[..., 3:]
    v, w = nu_r[..., :3], nu_r[..., 3:]
    return np.concatenate([cross(w, a1), cross(v, a1) + cross(w, a2)], axis=-1)


def damping(d_lin: np.ndarray, d_quad: np.ndarray, nu_r: np.ndarray) -> np.ndarray:
    """D(nu_r) nu_r = (d_lin + d_quad |nu_r|) * nu_r (diagonal, magnitudes), (N, 6)."""
    return (d_lin + d_quad * np.abs(nu_r)) * nu_r


def restoring(W: float, B: float, r_g: np.ndarray, r_b: np.ndarray, R: np.ndarray) -> np.ndarray:
    """g(eta) (Fossen eq. 4.6) from body->world rotations R (N, 3, 3), (N, 6)."""
    e3b = R[..., 2, :]  # R^T e3: world "down" in body axes
    f = (W - B) * e3b
    m = cross(W * np.asarray(r_g) - B * np.asarray(r_b), e3b)
    return -np.concatenate([f, m], axis=-1)


def coriolis_rb_matrix(p: VehicleParams, nu) -> np.ndarray:
    """C_RB(nu) as matrices (N, 6, 6) (for analysis/tests; the model uses the vector form)."""
    nu = np.atleast_2d(np.asarray(nu, np.float64))
    w = nu[:, 3:]
    Sw = skew(w)
    Sg = skew(p.r_g)
    C = np.zeros((nu.shape[0], 6, 6))
    C[:, :3, :3] = p.mass * Sw
    C[:, :3, 3:] = -p.mass * Sw @ Sg
    C[:, 3:, :3] = p.mass * Sg @ Sw
    C[:, 3:, 3:] = -skew(w @ p.inertia_co.T)
    return C


def coriolis_added_matrix(p: VehicleParams, nu_r) -> np.ndarray:
    """C_A(nu_r) as matrices (N, 6, 6), Fossen eq. 6.43 form."""
    nu_r = np.atleast_2d(np.asarray(nu_r, np.float64))
    a = nu_r @ p.M_A.T
    S1, S2 = skew(a[:, :3]), skew(a[:, 3:])
    C = np.zeros((nu_r.shape[0], 6, 6))
    C[:, :3, 3:] = -S1
    C[:, 3:, :3] = -S1
    C[:, 3:, 3:] = -S2
    return C


def _sparse_mv(rows, x) -> list[float]:
    """Matrix (rows of (column, value) non-zeros) times vector x, in plain floats."""
    out = []
    for row in rows:
        acc = 0.0
        for j, c in row:
            acc += c * x[j]
        out.append(acc)
    return out


# ------------------------------------------------------------------------ model
class FossenModel:
    """N vehicles of one type, integrated together.

    Args:
        params: the vehicle (:func:`uwrl.sim.vehicles.load_vehicle`).
        n: number of vehicles (rows of every array).
        physics_hz: physics (RK4) rate, Hz.
        control_hz: control rate, Hz; ``physics_hz / control_hz`` must be an integer.
        current: optional :class:`CurrentModel` with the same ``n`` (world NED current).

    State arrays (copies): ``eta`` (n, 6), ``nu`` (n, 6), ``quat`` (n, 4) xyzw, ``thrust``
    (n, n_thr) N. ``step(cmd)`` advances one control period; ``time`` counts seconds since
    the last full ``reset()`` (partial resets leave it alone).
    """

    def __init__(
        self,
        params: VehicleParams,
        n: int = 1,
        physics_hz: float = 240.0,
        control_hz: float = 20.0,
        current: CurrentModel | None = None,
    ):
        if int(n) < 1:
            raise ValueError(f"n must be >= 1 vehicles, got {n} (fix: n=1 or more)")
        self.params = params
        self.n = int(n)
        self.substeps = check_rates(physics_hz, control_hz)
        self.physics_hz = float(physics_hz)
        self.control_hz = float(control_hz)
        self.dt = 1.0 / self.physics_hz
        self.control_dt = self.substeps * self.dt
        if current is not None and current.n != self.n:
            raise ValueError(f"current has n={current.n} rows but the model n={self.n} (fix: CurrentModel(n={self.n}, ...))")
        self.current = current
        self.thrusters = ThrusterModel.from_params(params)
        self.n_thrusters = self.thrusters.n
        # constants
        self._m = params.mass
        self._rg = np.array(params.r_g)
        self._rb = np.array(params.r_b)
        self._Ib = params.inertia_co
        self._MA = params.M_A
        self._MRB = params.M_RB
        self._M = self._MRB + self._MA
        self._Minv_T = np.linalg.inv(self._M).T
        self._W = params.weight
        self._B = params.buoyancy
        self._dl = np.array(params.damping_linear)
        self._dq = np.array(params.damping_quadratic)
        self._BT = self.thrusters.B.T  # (n_thr, 6)
        self._a_half = self.thrusters.decay(0.5 * self.dt)
        self._a_full = self.thrusters.decay(self.dt)
        # the same constants as Python floats for accel_one (sparse rows: (column, value) of the non-zeros)
        rows = lambda A: tuple(tuple((j, float(c)) for j, c in enumerate(r) if c != 0.0) for r in np.asarray(A))  # noqa: E731
        self._one = (float(self._m), tuple(self._rg.tolist()), rows(self._Ib), rows(self._MA), rows(self._Minv_T.T),
                     float(self._W - self._B), tuple((self._W * self._rg - self._B * self._rb).tolist()),
                     tuple(self._dl.tolist()), tuple(self._dq.tolist()))
        self._rows = None     # per-vehicle variation (vary): (mass scale (n, 1), M^-T (n, 6, 6), thrust scale (n, 1))
        # state
        self._pos = np.zeros((self.n, 3))
        self._quat = np.zeros((self.n, 4))
        self._quat[:, 3] = 1.0
        self._nu = np.zeros((self.n, 6))
        self._thrust = np.zeros((self.n, self.n_thrusters))
        self.time = 0.0
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, eta=None, nu=None, idx=None, thrust=None) -> None:
        """Set the state of all vehicles, or of rows ``idx`` (indices or boolean mask).

        eta (k, 6) or (6,) NED + ZYX Euler; nu (k, 6) or (6,) body FRD; thrust (k, n_thr) N.
        Missing values are zero. The current's random part is redrawn for those rows.
        """
        rows = np.arange(self.n) if idx is None else np.arange(self.n)[idx]
        k = rows.size
        eta = np.broadcast_to(np.zeros(6) if eta is None else np.asarray(eta, np.float64), (k, 6))
        nu = np.broadcast_to(np.zeros(6) if nu is None else np.asarray(nu, np.float64), (k, 6))
        thr = np.broadcast_to(
            np.zeros(self.n_thrusters) if thrust is None else np.asarray(thrust, np.float64), (k, self.n_thrusters)
        )
        self._pos[rows] = eta[:, :3]
        self._quat[rows] = euler_to_quat(eta[:, 3:6])
        self._nu[rows] = nu
        self._thrust[rows] = thr
        if idx is None:
            self.time = 0.0
        if self.current is not None:
            self.current.reset(idx)

    @property
    def eta(self) -> np.ndarray:
        """(n, 6): position NED (m) and ZYX Euler angles (rad)."""
        return np.concatenate([self._pos, quat_to_euler(self._quat)], axis=1)

    @property
    def nu(self) -> np.ndarray:
        """(n, 6): body FRD velocities (m/s, rad/s)."""
        return self._nu.copy()

    @property
    def position(self) -> np.ndarray:
        return self._pos.copy()

    @property
    def quat(self) -> np.ndarray:
        """(n, 4) body(FRD)->world(NED) unit quaternion, (x, y, z, w)."""
        return self._quat.copy()

    @property
    def rotation(self) -> np.ndarray:
        """(n, 3, 3) body->world rotation matrices."""
        return quat_to_rotmat(self._quat)

    @property
    def world_velocity(self) -> np.ndarray:
        """(n, 3) linear velocity in world NED (m/s)."""
        return np.einsum("nij,nj->ni", self.rotation, self._nu[:, :3])

    @property
    def thrust(self) -> np.ndarray:
        """(n, n_thr) present thrust of each thruster (N)."""
        return self._thrust.copy()

    @property
    def current_velocity(self) -> np.ndarray:
        """(n, 3) current in world NED (m/s); zeros without a current model."""
        return np.zeros((self.n, 3)) if self.current is None else self.current.velocity.copy()

    def vary(self, idx, mass_scale=None, damping_linear=None, damping_quadratic=None, thrust_scale=None) -> None:
        """Per-vehicle parameters for rows ``idx`` (domain randomisation, uwrl.sim.randomize): mass, inertia
        and displaced volume times ``mass_scale`` (k,) (so W - B scales with the mass), damping magnitudes
        (k, 6), thrust times ``thrust_scale`` (k,); the same vehicle as ``uwrl.sim.randomize.vary_params``
        builds. Other rows keep theirs. Once varied, :meth:`accel` takes the model's n rows."""
        if self._rows is None:
            self._rows = (np.ones((self.n, 1)), np.broadcast_to(self._Minv_T, (self.n, 6, 6)).copy(), np.ones((self.n, 1)))
            self._dl = np.broadcast_to(self._dl, (self.n, 6)).copy()
            self._dq = np.broadcast_to(self._dq, (self.n, 6)).copy()
        rows = np.arange(self.n)[idx]
        scale, minv, thrust = self._rows
        if mass_scale is not None:
            s = np.broadcast_to(np.asarray(mass_scale, np.float64), rows.shape)
            scale[rows, 0] = s
            minv[rows] = np.linalg.inv(s[:, None, None] * self._MRB + self._MA).transpose(0, 2, 1)
        if damping_linear is not None:
            self._dl[rows] = damping_linear
        if damping_quadratic is not None:
            self._dq[rows] = damping_quadratic
        if thrust_scale is not None:
            thrust[rows, 0] = thrust_scale

    # -------------------------------------------------------------- dynamics
    def _accel_R(self, R: np.ndarray, nu: np.ndarray, tau: np.ndarray, vc: np.ndarray | None) -> np.ndarray:
        crb = coriolis_rb(self._m, self._rg, self._Ib, nu)
        if self._rows is not None:    # C_RB and g are linear in (m, I, V): the row's scale times the file's
            crb = crb * self._rows[0]
        if vc is None:
            nu_r = nu
            rhs = tau - crb
        else:
            vcb = np.einsum("nji,nj->ni", R, vc)
            nu_r = nu.copy()
            nu_r[:, :3] -= vcb
            rhs = tau - crb
            rhs = rhs + self._current_inertia(nu, vcb)
        rhs = rhs - coriolis_added(self._MA, nu_r) - damping(self._dl, self._dq, nu_r)
        if self._rows is None:
            rhs = rhs - restoring(self._W, self._B, self._rg, self._rb, R)
            return rhs @ self._Minv_T
        rhs = rhs - restoring(self._W, self._B, self._rg, self._rb, R) * self._rows[0]
        return np.einsum("ni,nij->nj", rhs, self._rows[1])

    def _current_inertia(self, nu: np.ndarray, vcb: np.ndarray) -> np.ndarray:
        """M_A nu_c_dot, nu_c_dot = (-w x v_c_body, 0) for a current constant in the world: the
        added mass's share of the water's apparent acceleration in the turning body frame (what keeps
        a drifting vehicle's path Galilean-invariant; tests/test_fidelity.py)."""
        return (-cross(nu[:, 3:], vcb)) @ self._MA[:, :3].T

    def accel_one(self, R, nu, tau, current_world=None) -> list[float]:
        """nu_dot (6 floats) of one vehicle: :meth:`accel`'s equations in plain Python floats.

        R: body->NED rotation as 3 rows of 3 numbers; nu, tau: 6 numbers (body FRD, about CO);
        current_world: 3 numbers (NED) or None. For one vehicle stepped in a Python loop (the
        PyBullet backend, 12 calls per control step): the batched NumPy path spends ~100 us on
        array overhead for n = 1, this ~10 us. Agrees with :meth:`accel` to rounding (tested).
        """
        m, (gx, gy, gz), Ib, MA, Minv, wb, (hx, hy, hz), dl, dq = self._one
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
        u, v, w, p, q, r = nu
        # C_RB(nu) nu = [m (w x v + w x (w x r_g)); w x I_b w + m r_g x (w x v)]
        cx, cy, cz = q * w - r * v, r * u - p * w, p * v - q * u
        ox, oy, oz = q * gz - r * gy, r * gx - p * gz, p * gy - q * gx
        ix, iy, iz = _sparse_mv(Ib, (p, q, r))
        rhs = [tau[0] - m * (cx + (q * oz - r * oy)), tau[1] - m * (cy + (r * ox - p * oz)),
               tau[2] - m * (cz + (p * oy - q * ox)),
               tau[3] - ((q * iz - r * iy) + m * (gy * cz - gz * cy)),
               tau[4] - ((r * ix - p * iz) + m * (gz * cx - gx * cz)),
               tau[5] - ((p * iy - q * ix) + m * (gx * cy - gy * cx))]
        if current_world is not None:     # nu_r = nu - (R^T v_c, 0); + M_A (-w x v_c_body, 0)
            vx, vy, vz = current_world
            bx, by, bz = r00 * vx + r10 * vy + r20 * vz, r01 * vx + r11 * vy + r21 * vz, r02 * vx + r12 * vy + r22 * vz
            e = (-(q * bz - r * by), -(r * bx - p * bz), -(p * by - q * bx), 0.0, 0.0, 0.0)
            rhs = [a + b for a, b in zip(rhs, _sparse_mv(MA, e))]
            u, v, w = u - bx, v - by, w - bz
        nr = (u, v, w, p, q, r)
        a1x, a1y, a1z, a2x, a2y, a2z = _sparse_mv(MA, nr)
        ca = (q * a1z - r * a1y, r * a1x - p * a1z, p * a1y - q * a1x,
              (v * a1z - w * a1y) + (q * a2z - r * a2y), (w * a1x - u * a1z) + (r * a2x - p * a2z),
              (u * a1y - v * a1x) + (p * a2y - q * a2x))
        g = (wb * r20, wb * r21, wb * r22, hy * r22 - hz * r21, hz * r20 - hx * r22, hx * r21 - hy * r20)
        rhs = [rhs[i] - ca[i] - (dl[i] + dq[i] * abs(nr[i])) * nr[i] + g[i] for i in range(6)]
        return _sparse_mv(Minv, rhs)

    def _as_batch(self, a, width: int, what: str) -> np.ndarray:
        a = np.asarray(a, dtype=np.float64)
        try:
            return np.broadcast_to(a, (self.n, width))
        except ValueError:
            raise ValueError(f"{what} has shape {a.shape}, expected ({self.n}, {width}) (fix: one row per vehicle)") from None

    def accel(self, eta, nu, tau, current_world=None) -> np.ndarray:
        """nu_dot (k, 6) for states eta (k, 6), nu (k, 6) under body wrench tau (k, 6).

        Pure (does not touch the model state). ``current_world`` (k, 3) NED current or None
        (no current). tau includes thrusters and any external wrench, FRD about CO.
        """
        eta = np.atleast_2d(np.asarray(eta, np.float64))
        nu = np.atleast_2d(np.asarray(nu, np.float64))
        tau = np.broadcast_to(np.asarray(tau, np.float64), nu.shape)
        vc = None if current_world is None else np.broadcast_to(np.asarray(current_world, np.float64), (nu.shape[0], 3))
        return self._accel_R(euler_to_rotmat(eta[:, 3:6]), nu, tau, vc)

    def body_wrench(self, eta, nu, tau, current_world=None) -> np.ndarray:
        """Effective wrench (k, 6), FRD about CO, for driving a plain rigid body (e.g. PyBullet).

        Returns ``M_RB nu_dot + C_RB(nu) nu`` with ``nu_dot = accel(...)``: applied to a rigid
        body of mass m and inertia I_b it reproduces the Fossen acceleration *including*
        added mass, Coriolis, damping, restoring (gravity and buoyancy!) and ``tau``. So turn
        the engine's own gravity off for that body. For a body whose frame is at the CG
        (PyBullet's inertial frame) with r_g != 0, use the moment ``M - r_g x F``.
        """
        nu = np.atleast_2d(np.asarray(nu, np.float64))
        nd = self.accel(eta, nu, tau, current_world)
        return nd @ self._MRB.T + coriolis_rb(self._m, self._rg, self._Ib, nu)

    def _deriv(self, q: np.ndarray, nu: np.ndarray, tau: np.ndarray, vc):
        R = quat_to_rotmat(q)
        p_dot = np.einsum("nij,nj->ni", R, nu[:, :3])
        wq = np.concatenate([nu[:, 3:], np.zeros((nu.shape[0], 1))], axis=1)
        q_dot = 0.5 * quat_multiply(q, wq)
        return p_dot, q_dot, self._accel_R(R, nu, tau, vc)

    def _physics_step(self, f_cmd: np.ndarray, tau_ext: np.ndarray | None) -> None:
        dt = self.dt
        vc = None if self.current is None else self.current.velocity
        f0 = self._thrust
        df = f0 - f_cmd
        f_half = f_cmd + df * self._a_half
        f_end = f_cmd + df * self._a_full
        tau0, tauh, tau1 = f0 @ self._BT, f_half @ self._BT, f_end @ self._BT
        if tau_ext is not None:
            tau0, tauh, tau1 = tau0 + tau_ext, tauh + tau_ext, tau1 + tau_ext
        p, q, nu = self._pos, self._quat, self._nu
        k1p, k1q, k1v = self._deriv(q, nu, tau0, vc)
        k2p, k2q, k2v = self._deriv(q + 0.5 * dt * k1q, nu + 0.5 * dt * k1v, tauh, vc)
        k3p, k3q, k3v = self._deriv(q + 0.5 * dt * k2q, nu + 0.5 * dt * k2v, tauh, vc)
        k4p, k4q, k4v = self._deriv(q + dt * k3q, nu + dt * k3v, tau1, vc)
        s = dt / 6.0
        self._pos = p + s * (k1p + 2.0 * k2p + 2.0 * k3p + k4p)
        self._quat = quat_normalize(q + s * (k1q + 2.0 * k2q + 2.0 * k3q + k4q))
        self._nu = nu + s * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
        self._thrust = f_end
        if self.current is not None:
            self.current.step(dt)
        self.time += dt

    def step(self, thruster_cmd, tau_ext=None) -> None:
        """Advance one control period (``substeps`` physics steps) with the command held.

        thruster_cmd: (n, n_thr) commands, saturated to [-1, 1] and mapped through the
        thrust curve (and, when the vehicle sets ``advance_speed_max``, reduced by the inflow
        speed at the period's start). tau_ext: optional (n, 6) extra body wrench (FRD, about CO; N, N m),
        held over the period (tethers, disturbances, tests).
        """
        cmd = self._as_batch(thruster_cmd, self.n_thrusters, "thruster_cmd")
        f_cmd = self.thrusters.thrust_curve(cmd)
        if self._rows is not None:
            f_cmd = f_cmd * self._rows[2]
        if self.thrusters.advance_speed_max is not None:   # thrust loss with advance speed, held over the period
            nu_r = self._nu.copy()
            if self.current is not None:
                nu_r[:, :3] -= np.einsum("nji,nj->ni", self.rotation, self.current.velocity)
            f_cmd = f_cmd * self.thrusters.advance_factor(f_cmd, nu_r)
        ext = None if tau_ext is None else self._as_batch(tau_ext, 6, "tau_ext")
        for _ in range(self.substeps):
            self._physics_step(f_cmd, ext)


@dataclass
class FossenSettings:
    """The batched Fossen model alone, for state-only tasks: thousands of vehicles per NumPy call
    and no PyBullet; the vehicle file and the physics/control rates are the task's settings."""


@SIMS.register("fossen", schema=FossenSettings)
def make_fossen(sim_cfg) -> None:
    """``sim=fossen``: state-only tasks step their own batched :class:`FossenModel` (the vehicle
    file and rates are task settings), so the backend has nothing to build: None."""
    return None
