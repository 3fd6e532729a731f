"""Quadrotor backend (``sim=quadrotor``, issue 16 §1): airframes as data, one batched NumPy model, and a
thin PyBullet body that follows it (contacts, camera).

Model (:class:`QuadrotorModel`, B drones, float64), forces after gym-pybullet-drones' ``BaseAviary``
(``_physics``, ``_groundEffect``, ``_drag``)::

    rotor speed    w_dot = (w_cmd - w) / tau_m               (exact exponential per physics step; tau_m = 0: none)
    rotor thrust   f_i = kf w_i^2 (1 + k_ge (R_p / 4 h_i)^2)  along -z_body, h_i = rotor height over the
                   ground, clipped below at (R_p / 4) sqrt(15 k_ge / 4) (BaseAviary GND_EFF_H_CLIP), ground
                   effect only while the body is upright (R_33 > 0)
    moments        tau = sum r_i x (0, 0, -f_i) + (0, 0, sum s_i km w_i^2), s_i = +1 for a counter-clockwise
                   rotor (seen from above): its reaction turns the body clockwise, FRD yaw r > 0
    drag           F_b = -K (.) R^T (v - v_wind) sum_i w_i    (K per body axis, w in rad/s)
    rigid body     a = g e3 + R F_b / m + F_ext / m,   alpha_b = J^-1 (tau - w_b x J w_b)

Frames (:mod:`uwrl.sim.frames`): world NED (altitude = -z, the ground at ``ground_altitude``), body FRD,
thrust along -z_body, quaternions (x, y, z, w) FRD -> NED. URDF rotor positions (FLU) are converted on
loading. Units SI; rotor speeds in rad/s.

Integration: the leapfrog form of symplectic Euler that PyBullet uses (v += a dt, then x += v dt, the
orientation by the exponential map of the world angular velocity), one force evaluation per physics step.
The stored velocities are the half-step ones; the state is reported at the pose's time (stored velocity +
half a step of the last acceleration), which makes the scheme second order and exact for constant
acceleration (free fall gives z = g t^2 / 2 to rounding). The PyBullet body (:class:`QuadrotorBody`) is
integrated by PyBullet with the same bookkeeping and the wrench that gives it the model's acceleration,
as ``underwater.py`` does: the two agree to ~1e-9 m in free flight, and PyBullet adds the contacts.

Rates: ``physics_hz`` (240 by default) and ``control_hz`` (48, gym-pybullet-drones ``pid.py``) are explicit;
``physics_hz / control_hz`` must be an integer (``hydrodynamics.check_rates``). ``step`` holds a rotor
command for one control period.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping, NamedTuple

import numpy as np
import yaml

from uwrl.registry import SIMS

from .frames import GRAVITY, euler_to_quat, flu_to_frd, quat_multiply, quat_normalize, quat_to_rotmat, rotmat_to_quat
from .hydrodynamics import check_rates
from .vehicles import dotted_get

__all__ = ["AIRFRAME_DIR", "Airframe", "QuadState", "QuadrotorModel", "QuadrotorBody", "QuadrotorConfig",
           "QuadrotorSim", "available_airframes", "camera_config", "load_airframe", "make_quadrotor"]

AIRFRAME_DIR = Path(__file__).resolve().parent / "assets" / "quadrotors"
_S = np.array([1.0, -1.0, -1.0])          # NED <-> PyBullet world, FRD <-> FLU
_QS = np.array([1.0, -1.0, -1.0, 1.0])    # the same for quaternions (x, y, z, w)

#: required YAML keys and their units (the missing-key error names both)
_REQUIRED = {
    "name": "text", "mass": "kg", "inertia": "kg m^2, Ixx Iyy Izz about the CG", "arm": "m",
    "kf": "N/(rad/s)^2", "km": "N m/(rad/s)^2", "thrust_to_weight": "ratio", "prop_radius": "m",
    "ground_effect_coeff": "dimensionless", "drag": "kg/rad, body x y z", "motor_time_constant": "s",
    "rotors.spin": "ccw|cw per rotor, seen from above", "collision.radius": "m", "collision.height": "m",
    "camera.mount_position": "m, body FRD", "camera.hfov_deg": "degrees",
}


@dataclass(frozen=True, eq=False)
class Airframe:
    """Physical parameters of one quadrotor type (SI, body FRD about the CG)."""

    name: str
    mass: float                        # kg
    inertia: np.ndarray                # (3,) kg m^2, principal, about the CG
    arm: float                         # m
    kf: float                          # N / (rad/s)^2
    km: float                          # N m / (rad/s)^2
    thrust_to_weight: float            # max total thrust / weight
    prop_radius: float                 # m
    ground_effect_coeff: float         # dimensionless
    drag: np.ndarray                   # (3,) kg/rad, body x y z
    motor_time_constant: float         # s
    rotor_positions: np.ndarray        # (4, 3) m, FRD from the CG
    rotor_spin: np.ndarray             # (4,) +1 counter-clockwise, -1 clockwise (seen from above)
    collision_radius: float            # m
    collision_height: float            # m
    camera_mount: np.ndarray           # (3,) m FRD
    camera_hfov_deg: float
    g: float = GRAVITY
    source: str = ""

    @property
    def weight(self) -> float:
        return self.mass * self.g

    @property
    def omega_hover(self) -> float:
        """Rotor speed (rad/s) at which four rotors carry the weight: sqrt(m g / 4 kf)."""
        return math.sqrt(self.weight / (4.0 * self.kf))

    @property
    def omega_max(self) -> float:
        """Top rotor speed (rad/s): four rotors give thrust_to_weight x m g (BaseAviary MAX_RPM)."""
        return math.sqrt(self.thrust_to_weight * self.weight / (4.0 * self.kf))

    @property
    def thrust_max(self) -> float:
        """Top thrust of one rotor (N), out of ground effect."""
        return self.kf * self.omega_max ** 2

    @property
    def ground_effect_clip(self) -> float:
        """Rotor height (m) below which the ground-effect gain stops growing (BaseAviary GND_EFF_H_CLIP,
        where the gain is 4/15)."""
        return 0.25 * self.prop_radius * math.sqrt(15.0 * self.ground_effect_coeff / 4.0)

    @property
    def allocation(self) -> np.ndarray:
        """(4, 4) A with (T, tau_x, tau_y, tau_z) = A f for rotor thrusts f (N), FRD moments."""
        x, y = self.rotor_positions[:, 0], self.rotor_positions[:, 1]
        return np.stack([np.ones(4), -y, x, self.rotor_spin * (self.km / self.kf)])


def available_airframes() -> list[str]:
    return sorted(p.stem for p in AIRFRAME_DIR.glob("*.yaml"))


def _resolve(name_or_path: str | Path) -> Path:
    p = Path(str(name_or_path))
    if p.suffix in (".yaml", ".yml"):
        if not p.exists():
            raise ValueError(f"quadrotor: airframe file {p} not found (fix: check the path)")
        return p
    cand = AIRFRAME_DIR / f"{name_or_path}.yaml"
    if not cand.exists():
        raise ValueError(f"quadrotor: unknown airframe '{name_or_path}' (fix: sim.airframe= one of "
                         f"{', '.join(available_airframes())}, or a path to a .yaml file)")
    return cand


def load_airframe(name_or_path: str | Path, overrides: Mapping[str, Any] | None = None) -> Airframe:
    """An airframe by asset name (``cf2x``, ``generic_quad``) or YAML path; ``overrides`` maps (dotted) keys
    to values, e.g. ``{"motor_time_constant": 0.0}``. Bad or missing values are one-line ``ValueError``s."""
    src = _resolve(name_or_path)
    try:
        raw = yaml.safe_load(src.read_text())
    except yaml.YAMLError as e:
        raise ValueError(f"{src}: not valid YAML ({str(e).splitlines()[0]}) (fix: correct the syntax)") from None
    if not isinstance(raw, dict):
        raise ValueError(f"{src}: expected a mapping of airframe parameters (fix: see {AIRFRAME_DIR / 'cf2x.yaml'})")
    raw = copy.deepcopy(raw)
    for key, val in (overrides or {}).items():
        parts = str(key).split(".")
        cur = raw
        for part in parts[:-1]:
            if not isinstance(cur.get(part), dict):
                raise ValueError(f"{src}: override '{key}' names no parameter (fix: use a key of the file)")
            cur = cur[part]
        if parts[-1] not in cur:
            raise ValueError(f"{src}: override '{key}' names no parameter (fix: use a key of the file)")
        cur[parts[-1]] = val
    for key, unit in _REQUIRED.items():
        try:
            dotted_get(raw, key)
        except KeyError:
            raise ValueError(f"{src}: missing airframe parameter '{key}' ({unit}) "
                             f"(fix: add it; see {AIRFRAME_DIR / 'cf2x.yaml'})") from None
    rot = raw["rotors"]
    if ("positions_flu" in rot) == ("positions_frd" in rot):
        raise ValueError(f"{src}: give exactly one of rotors.positions_flu / rotors.positions_frd (m) "
                         f"(fix: the URDF's FLU values or FRD ones)")

    def num(key: str, shape: tuple = ()) -> Any:
        try:
            a = np.asarray(dotted_get(raw, key), np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{src}: parameter '{key}' ({_REQUIRED.get(key, 'm')}) is not numeric (fix: give numbers)") from None
        if a.shape != shape or not np.all(np.isfinite(a)):
            raise ValueError(f"{src}: parameter '{key}' must be {'a number' if not shape else f'shape {shape}'} "
                             f"(got {dotted_get(raw, key)!r}) (fix: see cf2x.yaml)")
        return float(a) if not shape else a

    flu = "positions_flu" in rot
    pos = num("rotors." + ("positions_flu" if flu else "positions_frd"), (4, 3))
    pos = flu_to_frd(pos) if flu else pos
    spin_raw = rot["spin"]
    if not isinstance(spin_raw, (list, tuple)) or len(spin_raw) != 4 or any(str(s) not in ("ccw", "cw") for s in spin_raw):
        raise ValueError(f"{src}: rotors.spin must list ccw or cw for the 4 rotors (got {spin_raw!r}) (fix: e.g. [ccw, cw, ccw, cw])")
    spin = np.array([1.0 if s == "ccw" else -1.0 for s in spin_raw])
    af = Airframe(
        name=str(raw["name"]), mass=num("mass"), inertia=num("inertia", (3,)), arm=num("arm"), kf=num("kf"),
        km=num("km"), thrust_to_weight=num("thrust_to_weight"), prop_radius=num("prop_radius"),
        ground_effect_coeff=num("ground_effect_coeff"), drag=num("drag", (3,)),
        motor_time_constant=num("motor_time_constant"), rotor_positions=pos, rotor_spin=spin,
        collision_radius=num("collision.radius"), collision_height=num("collision.height"),
        camera_mount=num("camera.mount_position", (3,)), camera_hfov_deg=num("camera.hfov_deg"), source=str(src))
    for k in ("mass", "arm", "kf", "km", "prop_radius", "collision_radius", "collision_height"):
        if getattr(af, k) <= 0:
            raise ValueError(f"{src}: {k} must be > 0 (got {getattr(af, k)}) (fix: a positive value in SI units)")
    if np.any(af.inertia <= 0) or np.any(af.drag < 0) or af.ground_effect_coeff < 0 or af.motor_time_constant < 0:
        raise ValueError(f"{src}: inertia must be > 0, drag, ground_effect_coeff and motor_time_constant >= 0 (fix: check the file)")
    if af.thrust_to_weight <= 1.0:
        raise ValueError(f"{src}: thrust_to_weight {af.thrust_to_weight:g} <= 1: the airframe cannot hover "
                         f"(fix: a ratio > 1, e.g. 2.25 as cf2x)")
    if abs(np.linalg.det(af.allocation)) < 1e-12 * af.arm ** 2:
        raise ValueError(f"{src}: the rotor layout cannot produce independent roll, pitch and yaw moments "
                         f"(fix: check rotors.positions and rotors.spin)")
    return af


# ---------------------------------------------------------------------------- model
class QuadState(NamedTuple):
    """State of B drones at one instant: position (B, 3) world NED m, velocity (B, 3) world NED m/s,
    quat (B, 4) FRD -> NED (x, y, z, w), rates (B, 3) body FRD rad/s."""

    position: np.ndarray
    velocity: np.ndarray
    quat: np.ndarray
    rates: np.ndarray


def _expmap_left(q: np.ndarray, w: np.ndarray, dt: float) -> np.ndarray:
    """exp(w dt / 2) (x) q for world-frame angular velocities w (B, 3), as PyBullet's base update."""
    ang = np.linalg.norm(w, axis=-1, keepdims=True)
    half = 0.5 * dt * ang
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(ang > 1e-12, np.sin(half) / np.where(ang > 1e-12, ang, 1.0), 0.5 * dt)
    dq = np.concatenate([w * s, np.cos(half)], -1)
    return quat_normalize(quat_multiply(dq, q))


class QuadrotorModel:
    """B drones of one airframe (see the module docstring for the equations).

    State: ``position``, ``velocity`` (world NED), ``quat`` (FRD -> NED), ``rates`` (body FRD), ``rotor``
    (B, 4) rad/s. ``wind`` (B, 3) is the air velocity (world NED, m/s) the drag sees and ``force_ext``
    (B, 3) an extra world force (N), both held until changed. ``step(cmd)`` holds rotor-speed commands
    (B, 4) rad/s (clipped to [0, omega_max]) for one control period.
    """

    def __init__(self, airframe: Airframe | str, n: int = 1, physics_hz: float = 240.0, control_hz: float = 48.0,
                 ground_effect: bool = True, ground_altitude: float = 0.0):
        if int(n) != n or n < 1:
            raise ValueError(f"quadrotor: n must be an integer >= 1 drones (got {n}) (fix: n=1 or more)")
        self.airframe = af = load_airframe(airframe) if isinstance(airframe, (str, Path)) else airframe
        self.n = int(n)
        self.substeps = check_rates(physics_hz, control_hz)
        self.physics_hz, self.control_hz = float(physics_hz), float(control_hz)
        self.dt = 1.0 / self.physics_hz
        self.control_dt = self.substeps * self.dt
        self.ground_effect = bool(ground_effect)
        self.ground_altitude = float(ground_altitude)
        self._J = af.inertia.copy()
        self._rx, self._ry, self._rz = (af.rotor_positions[:, i].copy() for i in range(3))
        self._yaw = af.rotor_spin * af.km
        self._decay = math.exp(-self.dt / af.motor_time_constant) if af.motor_time_constant > 0 else 0.0
        self._w_max = af.omega_max
        self.wind = np.zeros((self.n, 3))
        self.force_ext = np.zeros((self.n, 3))
        self.position = np.zeros((self.n, 3))
        self.quat = np.tile([0.0, 0.0, 0.0, 1.0], (self.n, 1))
        self.rotor = np.full((self.n, 4), af.omega_hover)
        self._v_half = np.zeros((self.n, 3))      # velocities half a step behind the pose (world NED)
        self._w_half = np.zeros((self.n, 3))
        self._acc = np.zeros((self.n, 6))         # last world (linear, angular) acceleration
        self.time = 0.0
        self.reset()

    # ---------------------------------------------------------------- forces
    def accel(self, position, quat, velocity, rates, rotor, wind=None, force_ext=None, R=None):
        """(a (B, 3) world NED m/s^2, alpha (B, 3) body FRD rad/s^2) at this state; pure."""
        af = self.airframe
        p = np.asarray(position, np.float64)
        R = quat_to_rotmat(quat) if R is None else R
        wb = np.asarray(rates, np.float64)
        w2 = np.asarray(rotor, np.float64) ** 2
        f = af.kf * w2                                               # (B, 4) N
        if self.ground_effect and af.ground_effect_coeff > 0:
            # rotor heights over the ground: altitude - (R r_i)_z
            h = -(p[:, 2:3] + R[:, 2, 0:1] * self._rx + R[:, 2, 1:2] * self._ry + R[:, 2, 2:3] * self._rz) \
                - self.ground_altitude
            h = np.maximum(h, af.ground_effect_clip)
            gain = af.ground_effect_coeff * (af.prop_radius / (4.0 * h)) ** 2
            f = f * (1.0 + np.where(R[:, 2, 2:3] > 0.0, gain, 0.0))
        T = f.sum(-1)
        v = np.asarray(velocity, np.float64)
        if wind is not None:
            v = v - wind
        vb = np.einsum("bji,bj->bi", R, v)                           # R^T v
        Fb = -af.drag * vb * np.sqrt(w2).sum(-1, keepdims=True)
        Fb[:, 2] -= T
        a = np.einsum("bij,bj->bi", R, Fb) / af.mass
        a[:, 2] += af.g
        if force_ext is not None:
            a += force_ext / af.mass
        J = self._J
        tau = np.stack([-(f @ self._ry), f @ self._rx, w2 @ self._yaw], -1)
        Jw = wb * J
        gyro = np.stack([wb[:, 1] * Jw[:, 2] - wb[:, 2] * Jw[:, 1], wb[:, 2] * Jw[:, 0] - wb[:, 0] * Jw[:, 2],
                         wb[:, 0] * Jw[:, 1] - wb[:, 1] * Jw[:, 0]], -1)
        return a, (tau - gyro) / J

    # ----------------------------------------------------------------- state
    @property
    def velocity(self) -> np.ndarray:
        return self._v_half + 0.5 * self.dt * self._acc[:, :3]

    @property
    def rates(self) -> np.ndarray:
        w = self._w_half + 0.5 * self.dt * self._acc[:, 3:]
        return np.einsum("bji,bj->bi", quat_to_rotmat(self.quat), w)

    def state(self) -> QuadState:
        return QuadState(self.position.copy(), self.velocity, self.quat.copy(), self.rates)

    def reset(self, position=None, quat=None, velocity=None, rates=None, rotor="hover", mask=None,
              euler=None) -> None:
        """Put drones (all, or a boolean ``mask``'s) at a state: position (m NED), ``quat`` or ZYX ``euler``
        (rad), velocity (world NED), rates (body FRD), rotor speeds ((B, 4) rad/s or ``"hover"``)."""
        idx = np.arange(self.n) if mask is None else np.flatnonzero(np.asarray(mask).reshape(self.n))
        k = len(idx)

        def rows(a, width, default):
            if a is None:
                return np.broadcast_to(np.asarray(default, np.float64), (k, width)).copy()
            a = np.asarray(a, np.float64)
            return np.broadcast_to(a if a.ndim == 1 or a.shape[0] == k else a[idx], (k, width)).copy()

        p = rows(position, 3, self.position[idx] if position is None else 0.0)
        if euler is not None:
            q = euler_to_quat(rows(euler, 3, 0.0))
        else:
            q = quat_normalize(rows(quat, 4, [0.0, 0.0, 0.0, 1.0]))
        v, wb = rows(velocity, 3, 0.0), rows(rates, 3, 0.0)
        if isinstance(rotor, str) and rotor != "hover":
            raise ValueError(f"quadrotor: rotor must be speeds in rad/s or 'hover' (got {rotor!r}) (fix: rotor='hover')")
        w = np.full((k, 4), self.airframe.omega_hover) if isinstance(rotor, str) else rows(rotor, 4, 0.0)
        R = quat_to_rotmat(q)
        a, alpha = self.accel(p, q, v, wb, w, self.wind[idx], self.force_ext[idx], R=R)
        alpha_w = np.einsum("bij,bj->bi", R, alpha)
        self.position[idx], self.quat[idx], self.rotor[idx] = p, q, w
        self._acc[idx] = np.concatenate([a, alpha_w], -1)
        h = 0.5 * self.dt
        self._v_half[idx] = v - h * a
        self._w_half[idx] = np.einsum("bij,bj->bi", R, wb) - h * alpha_w
        if mask is None:
            self.time = 0.0

    # -------------------------------------------------------------- dynamics
    def clip_command(self, cmd) -> np.ndarray:
        """Rotor-speed commands as (B, 4) in [0, omega_max] rad/s; a non-finite one is a one-line error."""
        cmd = np.asarray(cmd, np.float64)
        if cmd.shape != (self.n, 4):
            try:
                cmd = np.broadcast_to(cmd, (self.n, 4))
            except ValueError:
                raise ValueError(f"quadrotor: rotor command has shape {cmd.shape}, expected ({self.n}, 4) "
                                 f"(fix: one speed in rad/s per rotor and drone)") from None
        if not np.all(np.isfinite(cmd)):
            raise ValueError("quadrotor: rotor command is not finite (fix: check the controller's references for NaN)")
        return np.clip(cmd, 0.0, self._w_max)

    def physics_step(self, cmd) -> None:
        """One physics step with rotor-speed commands ``cmd`` (B, 4) rad/s (already clipped)."""
        dt, h = self.dt, 0.5 * self.dt
        R = quat_to_rotmat(self.quat)
        v = self._v_half + h * self._acc[:, :3]
        w = self._w_half + h * self._acc[:, 3:]
        wb = np.einsum("bji,bj->bi", R, w)
        a, alpha = self.accel(self.position, self.quat, v, wb, self.rotor, self.wind, self.force_ext, R=R)
        alpha_w = np.einsum("bij,bj->bi", R, alpha)
        self._v_half += dt * a
        self._w_half += dt * alpha_w
        self.position += dt * self._v_half
        self.quat = _expmap_left(self.quat, self._w_half, dt)
        self._acc[:, :3], self._acc[:, 3:] = a, alpha_w
        self.rotor = cmd + (self.rotor - cmd) * self._decay
        self.time += dt

    def step(self, cmd) -> None:
        """Hold rotor-speed commands (B, 4) rad/s for one control period (``substeps`` physics steps)."""
        cmd = self.clip_command(cmd)
        for _ in range(self.substeps):
            self.physics_step(cmd)


# --------------------------------------------------------------- PyBullet body
class QuadrotorBody:
    """One drone as a PyBullet body in ``client`` that follows :class:`QuadrotorModel`'s equations.

    Every physics step the state is read back from PyBullet (NED/FRD at the pose's time, see the module
    docstring), the model gives the acceleration, and the force m a (at the CG) and torque
    I_w alpha_w + w_s x I_w w_s (with PyBullet's own stored w_s) that give PyBullet's rigid body exactly
    that acceleration are applied before ``stepSimulation``. PyBullet's gravity and damping must be off
    (``QuadrotorSim`` does so); contacts are PyBullet's. The collision shape is the airframe's cylinder.
    """

    def __init__(self, airframe: Airframe | str, client: int, physics_hz: float = 240.0,
                 ground_effect: bool = True, ground_altitude: float = 0.0):
        import pybullet as p

        self._p, self.client = p, client
        self.model = QuadrotorModel(airframe, 1, physics_hz, physics_hz, ground_effect, ground_altitude)
        self.airframe = af = self.model.airframe
        self.dt = self.model.dt
        col = p.createCollisionShape(p.GEOM_CYLINDER, radius=af.collision_radius, height=af.collision_height,
                                     physicsClientId=client)
        # a 10 um visual sphere at the CG: without a visual shape PyBullet's renderer draws the collision
        # cylinder, which the on-board camera would see (inside its near plane, as NaN depth)
        vis = p.createVisualShape(p.GEOM_SPHERE, radius=1e-5, rgbaColor=[0, 0, 0, 0], physicsClientId=client)
        self.body_id = p.createMultiBody(af.mass, col, vis, [0.0, 0.0, 1.0], physicsClientId=client)
        p.changeDynamics(self.body_id, -1, linearDamping=0.0, angularDamping=0.0,
                         localInertiaDiagonal=af.inertia.tolist(),    # FRD diag == FLU diag
                         activationState=p.ACTIVATION_STATE_DISABLE_SLEEPING, restitution=0.0,
                         physicsClientId=client)
        self.rotor = np.full(4, af.omega_hover)
        self._acc = np.zeros(6)
        self._rotor_xyz = tuple(tuple(af.rotor_positions[:, i].tolist()) for i in range(3))
        self._yaw_f = tuple((af.rotor_spin * af.km).tolist())
        self._drag_f = tuple(af.drag.tolist())
        self._J_f = tuple(af.inertia.tolist())
        self._decay = self.model._decay
        self.time = 0.0

    def _read(self):
        """(position, quat, velocity, world angular velocity, PyBullet's stored w) at the pose's time (NED)."""
        p, c, b = self._p, self.client, self.body_id
        pos, q_pb = p.getBasePositionAndOrientation(b, physicsClientId=c)
        lin, ang = p.getBaseVelocity(b, physicsClientId=c)
        h = 0.5 * self.dt
        w_s = np.asarray(ang) * _S
        return (np.asarray(pos) * _S, np.asarray(q_pb) * _QS, np.asarray(lin) * _S + h * self._acc[:3],
                w_s + h * self._acc[3:], w_s)

    def state(self) -> QuadState:
        pos, q, v, w, _ = self._read()
        wb = quat_to_rotmat(q[None])[0].T @ w
        return QuadState(pos[None], v[None], q[None], wb[None])

    def set_state(self, position, quat=(0.0, 0.0, 0.0, 1.0), velocity=(0.0, 0.0, 0.0), rates=(0.0, 0.0, 0.0),
                  rotor="hover") -> None:
        """Teleport: position (m NED), quat FRD -> NED, velocity (world NED), rates (body FRD), rotor speeds."""
        m = self.model
        m.reset(position=np.asarray(position, float)[None], quat=np.asarray(quat, float)[None],
                velocity=np.asarray(velocity, float)[None], rates=np.asarray(rates, float)[None],
                rotor=rotor if isinstance(rotor, str) else np.asarray(rotor, float)[None])
        self.rotor = m.rotor[0].copy()
        self._acc = m._acc[0].copy()
        p, c = self._p, self.client
        p.resetBasePositionAndOrientation(self.body_id, (m.position[0] * _S).tolist(), (m.quat[0] * _QS).tolist(),
                                          physicsClientId=c)
        p.resetBaseVelocity(self.body_id, (m._v_half[0] * _S).tolist(), (m._w_half[0] * _S).tolist(),
                            physicsClientId=c)
        self.time = 0.0

    def physics_step(self, cmd, wind=None, force_ext=None) -> None:
        """One physics step with rotor-speed commands (4,) rad/s (clipped to [0, omega_max]); ``wind``
        (3,) air velocity and ``force_ext`` (3,) N, world NED.

        ``QuadrotorModel.accel`` and the wrench in plain floats: the NumPy form spent ~0.8 ms a step on
        array overhead for this one drone (the batched model is tested against this body)."""
        p, c, b = self._p, self.client, self.body_id
        af = self.airframe
        wm = af.omega_max
        cmd = [float(v) for v in np.asarray(cmd, np.float64).reshape(4)]
        if not all(math.isfinite(v) for v in cmd):
            raise ValueError("quadrotor: rotor command is not finite (fix: check the controller's references for NaN)")
        cmd = [min(max(v, 0.0), wm) for v in cmd]
        pos, q_pb = p.getBasePositionAndOrientation(b, physicsClientId=c)
        lin, ang = p.getBaseVelocity(b, physicsClientId=c)
        h, acc = 0.5 * self.dt, self._acc_f
        x, y, z, w = q_pb[0], -q_pb[1], -q_pb[2], q_pb[3]            # FLU in PyBullet -> FRD in NED
        n = 1.0 / math.sqrt(x * x + y * y + z * z + w * w)
        x, y, z, w = x * n, y * n, z * n, w * n
        r00, r01, r02 = 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)
        r10, r11, r12 = 2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)
        r20, r21, r22 = 2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)
        sx, sy, sz = ang[0], -ang[1], -ang[2]                          # PyBullet's stored w, world NED
        ex, ey, ez = sx + h * acc[3], sy + h * acc[4], sz + h * acc[5]
        wx, wy, wz = r00 * ex + r10 * ey + r20 * ez, r01 * ex + r11 * ey + r21 * ez, r02 * ex + r12 * ey + r22 * ez
        vx, vy, vz = lin[0] + h * acc[0], -lin[1] + h * acc[1], -lin[2] + h * acc[2]
        if wind is not None:
            vx, vy, vz = vx - float(wind[0]), vy - float(wind[1]), vz - float(wind[2])
        kf, (rx, ry, rz), yaw = af.kf, self._rotor_xyz, self._yaw_f
        o = self.rotor.tolist()
        w2 = [v * v for v in o]
        f = [kf * v for v in w2]
        if self.model.ground_effect and af.ground_effect_coeff > 0 and r22 > 0.0:
            pz, k, rp, clip, g0 = -pos[2], af.ground_effect_coeff, af.prop_radius, af.ground_effect_clip, \
                self.model.ground_altitude
            for i in range(4):
                hz = max(-(pz + r20 * rx[i] + r21 * ry[i] + r22 * rz[i]) - g0, clip)
                f[i] *= 1.0 + k * (rp / (4.0 * hz)) ** 2
        T = f[0] + f[1] + f[2] + f[3]
        so = o[0] + o[1] + o[2] + o[3]
        dx, dy, dz = self._drag_f
        ub, vb, wb = r00 * vx + r10 * vy + r20 * vz, r01 * vx + r11 * vy + r21 * vz, r02 * vx + r12 * vy + r22 * vz
        Fx, Fy, Fz = -dx * ub * so, -dy * vb * so, -dz * wb * so - T
        m = af.mass
        ax = (r00 * Fx + r01 * Fy + r02 * Fz) / m
        ay = (r10 * Fx + r11 * Fy + r12 * Fz) / m
        az = (r20 * Fx + r21 * Fy + r22 * Fz) / m + af.g
        if force_ext is not None:
            ax, ay, az = ax + float(force_ext[0]) / m, ay + float(force_ext[1]) / m, az + float(force_ext[2]) / m
        Jx, Jy, Jz = self._J_f
        tx = -(f[0] * ry[0] + f[1] * ry[1] + f[2] * ry[2] + f[3] * ry[3])
        ty = f[0] * rx[0] + f[1] * rx[1] + f[2] * rx[2] + f[3] * rx[3]
        tz = w2[0] * yaw[0] + w2[1] * yaw[1] + w2[2] * yaw[2] + w2[3] * yaw[3]
        bx = (tx - (wy * Jz * wz - wz * Jy * wy)) / Jx                # J^-1 (tau - w x J w), body
        by = (ty - (wz * Jx * wx - wx * Jz * wz)) / Jy
        bz = (tz - (wx * Jy * wy - wy * Jx * wx)) / Jz
        awx, awy, awz = r00 * bx + r01 * by + r02 * bz, r10 * bx + r11 * by + r12 * bz, r20 * bx + r21 * by + r22 * bz
        # torque giving PyBullet's omega_dot = alpha_w with its stored omega: I_w alpha_w + s x I_w s
        jx, jy, jz = Jx * bx, Jy * by, Jz * bz
        Tx, Ty, Tz = r00 * jx + r01 * jy + r02 * jz, r10 * jx + r11 * jy + r12 * jz, r20 * jx + r21 * jy + r22 * jz
        jx = Jx * (r00 * sx + r10 * sy + r20 * sz)
        jy = Jy * (r01 * sx + r11 * sy + r21 * sz)
        jz = Jz * (r02 * sx + r12 * sy + r22 * sz)
        ix, iy, iz = r00 * jx + r01 * jy + r02 * jz, r10 * jx + r11 * jy + r12 * jz, r20 * jx + r21 * jy + r22 * jz
        Tx, Ty, Tz = Tx + (sy * iz - sz * iy), Ty + (sz * ix - sx * iz), Tz + (sx * iy - sy * ix)
        p.applyExternalForce(b, -1, (m * ax, -m * ay, -m * az), pos, p.WORLD_FRAME, physicsClientId=c)
        p.applyExternalTorque(b, -1, (Tx, -Ty, -Tz), p.WORLD_FRAME, physicsClientId=c)
        p.stepSimulation(physicsClientId=c)
        self._acc_f = (ax, ay, az, awx, awy, awz)
        d = self._decay
        self.rotor = np.array([cmd[i] + (o[i] - cmd[i]) * d for i in range(4)])
        self.time += self.dt

    @property
    def _acc(self) -> np.ndarray:
        return np.array(self._acc_f)

    @_acc.setter
    def _acc(self, value) -> None:
        self._acc_f = tuple(float(v) for v in value)


# ------------------------------------------------------------------ simulator
@dataclass
class QuadrotorConfig:
    airframe: str = "cf2x"                               # asset name (sim/assets/quadrotors) or YAML path
    airframe_overrides: dict = field(default_factory=dict)   # e.g. {"motor_time_constant": 0.0}
    physics_hz: float = 240.0                            # gym-pybullet-drones BaseAviary pyb_freq
    control_hz: float = 48.0                             # gym-pybullet-drones examples/pid.py
    ground_effect: bool = True
    scene: dict = field(default_factory=dict)            # uwrl.sim.quad_scenes.QuadSceneConfig keys
    camera: dict = field(default_factory=dict)           # CameraConfig keys over the airframe's mount and fov
    contact_tolerance: float = 0.005                     # m, a contact closer than this is a collision
    seed: int = 0                                        # scene seed of the first reset
    renderer: str = "pybullet"                           # pybullet (TinyRenderer) | raycast (depth, range, ids only)
    raycast_backend: str = "auto"                        # raycast's: numba (compiled) | numpy | torch | auto (numba, else numpy)
    raycast_device: str = "cpu"                          # where raycast's torch backend renders (conf: the run's device)

    def __post_init__(self) -> None:
        from .raycast import check_renderer_settings

        check_rates(self.physics_hz, self.control_hz)
        if self.contact_tolerance < 0:
            raise ValueError("quadrotor: contact_tolerance must be >= 0 m (fix: e.g. 0.005)")
        check_renderer_settings("quadrotor", self.renderer, self.raycast_backend, self.raycast_device)

    @classmethod
    def from_mapping(cls, m: Any) -> "QuadrotorConfig":
        if isinstance(m, cls):
            return m
        if m is None:
            return cls()
        try:
            from omegaconf import DictConfig, OmegaConf

            if isinstance(m, DictConfig):
                m = OmegaConf.to_container(m, resolve=True)
        except ImportError:  # pragma: no cover
            pass
        m = {k: v for k, v in dict(m).items() if k != "name"}
        known = {f.name for f in fields(cls)}
        extra = sorted(set(m) - known)
        if extra:
            raise ValueError(f"sim quadrotor: unknown key(s) {', '.join(extra)} (fix: use {', '.join(sorted(known))})")
        return cls(**m)


#: the camera a quadrotor carries unless ``camera`` says otherwise (issue 16 §1: 128x96, far 20 m)
_CAMERA_DEFAULTS = {"width": 128, "height": 96, "near": 0.05, "far": 20.0}


def camera_config(cfg: QuadrotorConfig, airframe: Airframe | None = None):
    """The drone's ``CameraConfig``: the defaults, the airframe's mount and hfov, then ``cfg.camera``."""
    from .camera import CameraConfig

    af = airframe if airframe is not None else load_airframe(cfg.airframe, cfg.airframe_overrides or None)
    cam = dict(_CAMERA_DEFAULTS, mount_position=tuple(af.camera_mount.tolist()), hfov_deg=af.camera_hfov_deg)
    cam.update(cfg.camera or {})
    return CameraConfig.from_mapping(cam)


class QuadrotorSim:
    """One drone with contacts and a camera in a seeded quadrotor scene (``forest`` | ``indoor``).

    ``reset(seed)`` builds scene ``seed`` and places the drone at its start; ``step(cmd)`` holds rotor
    speeds (4,) rad/s for one control period; ``collisions()`` lists the obstacle indices in contact;
    ``render()`` returns the camera outputs. ``state()`` is a :class:`QuadState` with B = 1.
    ``cfg.renderer=raycast``: depth, range, hit and body ids from :mod:`uwrl.sim.raycast` (the scene's
    shapes in closed form, PyBullet's numbers to < 1 mm median, tested), no RGB; PyBullet keeps the bodies
    and contacts either way.
    """

    def __init__(self, cfg: QuadrotorConfig | Mapping | None = None):
        import pybullet as p

        from .camera import Camera
        from .quad_scenes import QuadSceneConfig

        self._p = p
        self.cfg = cfg = QuadrotorConfig.from_mapping(cfg)
        self.airframe = load_airframe(cfg.airframe, cfg.airframe_overrides or None)
        self.scene_config = QuadSceneConfig.from_mapping(cfg.scene)
        self.substeps = check_rates(cfg.physics_hz, cfg.control_hz)
        self.dt = 1.0 / cfg.physics_hz
        self.control_dt = self.substeps * self.dt
        self.camera = Camera(camera_config(cfg, self.airframe))
        self.raycaster = None
        if cfg.renderer == "raycast":
            from .raycast import RaycastRenderer

            self.raycaster = RaycastRenderer(self.camera, backend=cfg.raycast_backend, device=cfg.raycast_device)
        self.raycast_geometry = None
        self.client = p.connect(p.DIRECT)
        self.body: QuadrotorBody | None = None
        self.scene = None
        self.body_to_obstacle: dict[int, int] = {}
        self.reset(seed=cfg.seed)

    def reset(self, seed: int | None = None, scene=None, position=None, yaw: float = 0.0) -> None:
        """New scene (``scene`` or ``generate_quad_scene(cfg.scene, seed)``; neither keeps the current one),
        then the drone at ``position`` (m NED; default the scene's start) heading ``yaw`` at hover."""
        from .quad_scenes import build_quad_scene, generate_quad_scene

        p, c = self._p, self.client
        if scene is None and seed is not None:
            scene = generate_quad_scene(self.scene_config, seed)
        if scene is not None:
            p.resetSimulation(physicsClientId=c)
            p.setGravity(0.0, 0.0, 0.0, physicsClientId=c)
            p.setTimeStep(self.dt, physicsClientId=c)
            p.setPhysicsEngineParameter(numSubSteps=0, physicsClientId=c)
            self.body_to_obstacle = build_quad_scene(scene, c)
            if self.raycaster is not None:
                from .raycast import RaycastGeometry

                self.raycast_geometry = RaycastGeometry.from_quad_scene(scene, self.body_to_obstacle)
            self.body = QuadrotorBody(self.airframe, c, self.cfg.physics_hz, self.cfg.ground_effect)
            self.scene = scene
        if position is None:
            position = self.scene.start_position
        self.body.set_state(position, euler_to_quat(np.array([0.0, 0.0, float(yaw)])))
        self.time = 0.0

    def state(self) -> QuadState:
        return self.body.state()

    @property
    def rotor(self) -> np.ndarray:
        return self.body.rotor.copy()

    def step(self, cmd, wind=None) -> None:
        """Hold rotor-speed commands (4,) rad/s for one control period."""
        for _ in range(self.substeps):
            self.body.physics_step(cmd, wind)
        self.time += self.control_dt

    def collisions(self) -> list[int]:
        """Sorted obstacle indices (into ``scene.obstacles``) the drone touches now."""
        p, c = self._p, self.client
        p.performCollisionDetection(physicsClientId=c)
        hits = {self.body_to_obstacle[pt[2]] for pt in p.getContactPoints(bodyA=self.body.body_id, physicsClientId=c)
                if pt[8] <= self.cfg.contact_tolerance and pt[2] in self.body_to_obstacle}
        return sorted(hits)

    def render(self) -> dict[str, np.ndarray]:
        """The camera's outputs (``Camera.render``: rgb, depth, range, hit, segmentation, ...); with
        ``renderer=raycast`` the same less rgb."""
        s = self.state()
        if self.raycaster is None:
            return self.camera.render(self.client, s.position[0], s.quat[0])
        out = self.raycaster.render_one(self.raycast_geometry, s.position[0], s.quat[0])
        if not self.camera.cfg.segmentation:
            del out["segmentation"]
        out["K"] = self.camera.K.copy()
        p_ned, R_ned = self.camera.pose(s.position[0], s.quat[0])
        out["camera_position_ned"] = p_ned
        out["camera_quat_ned"] = rotmat_to_quat(R_ned)
        return out

    def observe(self, rgb_out: np.ndarray | None = None, depth_out: np.ndarray | None = None) -> None:
        """One camera frame for a camera env into the given arrays (either may be None): ``rgb_out``
        (3, H, W) uint8 channel-first, ``depth_out`` (H, W) float32 m (``far`` where nothing is hit) --
        ``render()``'s numbers without the outputs an observation does not use."""
        s = self.state()
        cam = self.camera
        if self.raycaster is not None:
            if rgb_out is not None:
                raise ValueError("quadrotor: sim.renderer=raycast renders depth, range and ids, not the RGB image this "
                                 "observation needs (fix: task=quad_obstacle (depth), or sim.renderer=pybullet)")
            if depth_out is not None:
                np.copyto(depth_out, self.raycaster.render_one(self.raycast_geometry, s.position[0], s.quat[0])["depth"])
            return
        _, _, rgba, dbuf, seg = cam.raw_image(self.client, s.position[0], s.quat[0])
        if depth_out is not None:
            cam.depth_and_hit(dbuf, seg, out=depth_out)
        if rgb_out is not None:
            np.copyto(rgb_out, np.asarray(rgba, np.uint8).reshape(cam.height, cam.width, 4).transpose(2, 0, 1)[:3])

    def close(self) -> None:
        if getattr(self, "client", -1) >= 0:
            try:
                self._p.disconnect(physicsClientId=self.client)
            except Exception:  # already gone
                pass
            self.client = -1

    def __enter__(self) -> "QuadrotorSim":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        self.close()


@SIMS.register("quadrotor", schema=QuadrotorConfig)
def make_quadrotor(sim_cfg) -> QuadrotorSim:
    """The backend object for ``sim=quadrotor``."""
    return QuadrotorSim(QuadrotorConfig.from_mapping(sim_cfg))
