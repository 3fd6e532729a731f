"""PyBullet underwater-vehicle backend (``sim=underwater``, DESIGN.md §3.1).

PyBullet holds the rigid bodies (vehicle hull, scene obstacles), resolves contacts and renders
the camera; the water is :class:`~uwrl.sim.hydrodynamics.FossenModel`. Every physics step the
vehicle's state is read back from PyBullet and converted to NED/FRD (:mod:`uwrl.sim.frames`),
``FossenModel.accel_one`` (``accel``'s equations in plain floats: this loop runs 12 times a
control step for one vehicle) gives the Fossen acceleration nu_dot (full mass matrix with added mass,
Coriolis, damping, weight and buoyancy, current, thrusters), and the force and torque that give
PyBullet's plain rigid body (mass m, inertia I) exactly that acceleration are applied before
``stepSimulation`` -- ``FossenModel.body_wrench`` written for PyBullet's integrator:
F = m a_CG, T = I alpha + omega x I omega with PyBullet's own omega. PyBullet's gravity and
damping are off, so the only other forces are the contacts'.

* Integration: PyBullet steps symplectic Euler (v += a dt, then x += v dt). Its stored velocity
  is read as the leapfrog half-step velocity (``set_state`` offsets it by half a step), which
  makes the coupling second order: it follows the RK4 FossenModel to ~0.2 mm over 5 s of an
  aggressive manoeuvre at 240 Hz (first-order bookkeeping: ~8 mm).
* The PyBullet base frame is the vehicle's centre of gravity (PyBullet reports the inertial
  frame), axes FLU; the hull box is centred on CO. ``eta``/``nu`` are reported about CO.
* Thrusters follow the model's first-order response (exact exponential per physics step).
* The hull has no visual shape: the on-board camera never sees its own vehicle.
* ``physics_hz / control_hz`` is a checked integer (``hydrodynamics.check_rates``). Measured on the
  obstacle task (20 Hz control, random seed-000 actions, 15 s episodes): 120 Hz physics stays within
  1.4 cm (median 1.2 mm) of 240 Hz with the same contacts and episode ends, and costs ~40 % less
  physics time; the default stays 240 Hz.
* Camera envs use :meth:`UnderwaterSim.observe` (render()'s numbers, channel-first, into reused
  buffers); :meth:`UnderwaterSim.render` returns every camera output.
* ``renderer``: ``pybullet`` (TinyRenderer, the reference) or ``raycast``
  (:mod:`uwrl.sim.raycast`: the same depth, range, hit and body ids in closed form from the scene's
  shapes, with transmission from that range; no RGB, so an observation that needs RGB is a one-line
  error naming the fix). PyBullet keeps the bodies and contacts either way.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from typing import Any, Mapping, Optional

import numpy as np

from uwrl.registry import SIMS

from .camera import Camera, CameraConfig
from .current import CurrentModel
from .frames import euler_to_quat, quat_ned_to_pybullet, quat_to_euler, quat_to_rotmat, rotmat_to_quat
from .hydrodynamics import FossenModel, check_rates
from .optics import CHANNELS, OpticsConfig, UnderwaterImager, WaterType, load_water, to_uint8, transmission, underwater
from .raycast import RaycastGeometry, RaycastRenderer, check_renderer_settings
from .scenes import Scene, SceneConfig, build_in_pybullet, generate_scene
from .vehicles import VehicleParams, load_vehicle

__all__ = ["UnderwaterConfig", "UnderwaterSim", "make_underwater"]

_S = np.array([1.0, -1.0, -1.0])   # NED <-> PyBullet world, FRD <-> FLU


def _x(a, b) -> np.ndarray:
    """Cross product of two 3-vectors (the batched frames.cross costs ~5x more at this size)."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _kinematics(pos, q_pb, lin, ang, acc, rg, h):
    """PyBullet's base state -> the Fossen side, in plain floats (one vehicle, every physics step).

    pos, q_pb, lin, ang: what getBasePositionAndOrientation / getBaseVelocity return (CG, FLU
    orientation, world velocities); acc: the last world acceleration (CG linear, angular; NED);
    rg: CG from CO (FRD); h: half a physics step. Returns (p_co, q, R, nu, w_s): CO position NED,
    quaternion FRD -> NED (x, y, z, w) as stored (not renormalised), R body -> NED (3 rows, from the
    normalised q), nu (6) body FRD at the pose's time, and omega as PyBullet stores it (world NED).

    PyBullet's integrator is symplectic Euler (v += a dt, then x += v dt). Read as leapfrog, its
    stored velocity is the one half a step before the pose, so the present velocity is the stored
    one plus half a step of the last acceleration: that makes the coupling second order in dt
    (first order otherwise), at no extra model evaluation.
    """
    x, y, z, w = q_pb[0], -q_pb[1], -q_pb[2], q_pb[3]         # FLU in (x north, y west, z up) -> FRD in NED
    n = 1.0 / math.sqrt(x * x + y * y + z * z + w * w)
    xn, yn, zn, wn = x * n, y * n, z * n, w * n
    xx, yy, zz, xy, xz, yz, wx, wy, wz = xn * xn, yn * yn, zn * zn, xn * yn, xn * zn, yn * zn, wn * xn, wn * yn, wn * zn
    r00, r01, r02 = 1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy)
    r10, r11, r12 = 2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx)
    r20, r21, r22 = 2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy)
    gx, gy, gz = rg
    p_co = (pos[0] - (r00 * gx + r01 * gy + r02 * gz), -pos[1] - (r10 * gx + r11 * gy + r12 * gz),
            -pos[2] - (r20 * gx + r21 * gy + r22 * gz))
    sx, sy, sz = ang[0], -ang[1], -ang[2]
    ex, ey, ez = sx + h * acc[3], sy + h * acc[4], sz + h * acc[5]
    p_, q_, r_ = r00 * ex + r10 * ey + r20 * ez, r01 * ex + r11 * ey + r21 * ez, r02 * ex + r12 * ey + r22 * ez
    ex, ey, ez = lin[0] + h * acc[0], -lin[1] + h * acc[1], -lin[2] + h * acc[2]
    u = r00 * ex + r10 * ey + r20 * ez - (q_ * gz - r_ * gy)
    v = r01 * ex + r11 * ey + r21 * ez - (r_ * gx - p_ * gz)
    w_ = r02 * ex + r12 * ey + r22 * ez - (p_ * gy - q_ * gx)
    return p_co, (x, y, z, w), ((r00, r01, r02), (r10, r11, r12), (r20, r21, r22)), (u, v, w_, p_, q_, r_), (sx, sy, sz)


@dataclass
class UnderwaterConfig:
    vehicle: str = "bluerov2_heavy"                      # asset name or YAML path
    vehicle_overrides: dict = field(default_factory=dict)  # e.g. {"rho": 1025.0}
    physics_hz: float = 240.0
    control_hz: float = 20.0
    hull_size: Optional[tuple[float, float, float]] = None  # m (length, width, height) collision box;
                                                             # None = the vehicle file's `dimensions`
    scene: SceneConfig = field(default_factory=SceneConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    water: Any = "coastal_1C"                            # preset name (conf/water/) or a mapping
    optics: OpticsConfig = field(default_factory=OpticsConfig)
    current_mean: tuple[float, float, float] = (0.0, 0.0, 0.0)   # m/s, world NED
    current_std: float = 0.0                             # m/s, Gauss-Markov part
    current_tau: float = 10.0                            # s
    contact_tolerance: float = 0.005                     # m, a contact closer than this is a collision
    seed: int = 0                                        # scene seed of the first reset (use uwrl.splits)
    renderer: str = "pybullet"                           # pybullet (TinyRenderer) | raycast (depth, range, ids only)
    raycast_backend: str = "auto"                        # raycast's: numba (compiled) | numpy | torch | auto (numba, else numpy)
    raycast_device: str = "cpu"                          # where raycast's torch backend renders (conf: the run's device)

    def __post_init__(self) -> None:
        check_rates(self.physics_hz, self.control_hz)
        check_renderer_settings("underwater", self.renderer, self.raycast_backend, self.raycast_device)
        self.scene = SceneConfig.from_mapping(self.scene)
        self.camera = CameraConfig.from_mapping(self.camera)
        self.optics = OpticsConfig.from_mapping(self.optics)
        if self.hull_size is not None:
            self.hull_size = tuple(float(v) for v in self.hull_size)
            if len(self.hull_size) != 3 or min(self.hull_size) <= 0:
                raise ValueError(f"underwater: hull_size must be 3 positive lengths in m (got {self.hull_size})")
        if self.contact_tolerance < 0:
            raise ValueError("underwater: contact_tolerance must be >= 0 m")

    @classmethod
    def from_mapping(cls, m: Any) -> "UnderwaterConfig":
        """From a dict, an OmegaConf node or any dataclass with these fields (``name`` is ignored)."""
        if isinstance(m, cls):
            return m
        if m is None:
            return cls()
        if dataclasses.is_dataclass(m):
            m = {f.name: getattr(m, f.name) for f in fields(m)}
        else:
            try:
                from omegaconf import DictConfig, OmegaConf

                if isinstance(m, DictConfig):
                    m = OmegaConf.to_container(m, resolve=True)
            except ImportError:  # pragma: no cover
                pass
        m = {k: v for k, v in dict(m).items() if k != "name"}
        for k in ("scene", "camera", "optics"):   # nested dataclasses of another schema -> mappings
            if dataclasses.is_dataclass(m.get(k)) and not isinstance(m[k], (SceneConfig, CameraConfig, OpticsConfig)):
                m[k] = {f.name: getattr(m[k], f.name) for f in fields(m[k])}
        known = {f.name for f in fields(cls)}
        extra = sorted(set(m) - known)
        if extra:
            raise ValueError(f"sim underwater: unknown key(s) {', '.join(extra)} (fix: use {', '.join(sorted(known))})")
        return cls(**m)


class UnderwaterSim:
    """One vehicle with contacts and a camera in a seeded obstacle field.

    ``reset(seed)`` builds scene ``seed`` and places the vehicle; ``step(cmd)`` advances one
    control period; ``collisions()`` lists obstacle indices in contact; ``render()`` returns the
    camera outputs and the underwater image. State: ``eta`` (6,) NED + ZYX Euler about CO,
    ``nu`` (6,) body FRD, ``position`` (3,), ``quat`` (4,) FRD->NED (x, y, z, w), ``time`` (s).
    """

    def __init__(self, cfg: UnderwaterConfig | Mapping | None = None):
        import pybullet as p

        self._p = p
        self.cfg = cfg = UnderwaterConfig.from_mapping(cfg)
        self.params = load_vehicle(cfg.vehicle, cfg.vehicle_overrides or None)
        I = self.params.inertia
        if np.any(np.abs(I - np.diag(np.diag(I))) > 1e-12):
            raise ValueError(f"underwater: vehicle '{self.params.name}' has products of inertia; the PyBullet hull "
                             "needs principal-axis inertia (fix: give 3 diagonal values about the CG)")
        self.model = FossenModel(self.params, n=1, physics_hz=cfg.physics_hz, control_hz=cfg.control_hz)
        self.substeps = self.model.substeps
        self.dt = self.model.dt
        self.control_dt = self.model.control_dt
        self.thrusters = self.model.thrusters
        self.current = CurrentModel(1, cfg.current_mean, cfg.current_std, cfg.current_tau, rng=cfg.seed)
        self.camera = Camera(cfg.camera)
        self.raycaster = (RaycastRenderer(self.camera, backend=cfg.raycast_backend, device=cfg.raycast_device)
                          if cfg.renderer == "raycast" else None)
        self.raycast_geometry: RaycastGeometry | None = None
        self.water = load_water(cfg.water)
        self.optics = cfg.optics          # this sim's (set_conditions changes it; cfg is shared by all envs)
        self._imager = UnderwaterImager(self.water, cfg.optics, self.camera.height, self.camera.width)
        self._depth_buf = np.empty((self.camera.height, self.camera.width), np.float32)
        self._range_buf = np.empty((self.camera.height, self.camera.width), np.float32)
        self._down_buf = np.empty((self.camera.height, self.camera.width), np.float32)
        dims = self.params.extra.get("dimensions", {}) if isinstance(self.params.extra, Mapping) else {}
        self.hull_size = cfg.hull_size or (float(dims.get("length", 0.5)), float(dims.get("width", 0.5)),
                                           float(dims.get("height", 0.3)))
        self.client = p.connect(p.DIRECT)
        self._rg = np.array(self.params.r_g, np.float64)
        self._thrust = np.zeros(self.thrusters.n)
        self._a_full = self.thrusters.decay(self.dt)
        self._a_pow = self._a_full[None] ** np.arange(self.substeps + 1)[:, None]   # (substeps + 1, n_thr)
        self._BT = self.thrusters.B.T.copy()
        self._I_diag = np.diag(self.params.inertia).copy()
        self._acc_w = np.zeros(6)     # last world acceleration (CG lin, ang): staggered-velocity bookkeeping
        self._optics_rng = np.random.default_rng(cfg.seed)
        self.scene: Scene | None = None
        self.body_to_obstacle: dict[int, int] = {}
        self.vehicle_id = -1
        self.time = 0.0
        self.reset(seed=cfg.seed)

    # ------------------------------------------------------------------ world
    def _build(self, scene: Scene) -> None:
        p, c = self._p, self.client
        p.resetSimulation(physicsClientId=c)
        p.setGravity(0.0, 0.0, 0.0, physicsClientId=c)
        p.setTimeStep(self.dt, physicsClientId=c)
        p.setPhysicsEngineParameter(numSubSteps=0, physicsClientId=c)
        self.body_to_obstacle = build_in_pybullet(scene, c)
        if self.raycaster is not None:
            self.raycast_geometry = RaycastGeometry.from_scene(scene, self.body_to_obstacle)
        half = [0.5 * s for s in self.hull_size]
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, collisionFramePosition=(-self._rg * _S).tolist(),
                                     physicsClientId=c)
        self.vehicle_id = p.createMultiBody(self.params.mass, col, -1, [0.0, 0.0, 0.0], physicsClientId=c)
        p.changeDynamics(self.vehicle_id, -1, linearDamping=0.0, angularDamping=0.0,
                         localInertiaDiagonal=np.diag(self.params.inertia).tolist(),   # FRD diag == FLU diag
                         activationState=p.ACTIVATION_STATE_DISABLE_SLEEPING, restitution=0.0,
                         physicsClientId=c)
        self.scene = scene

    def reset(self, seed: int | None = None, eta=None, nu=None, scene: Scene | None = None) -> None:
        """New scene (``scene``, or ``generate_scene(cfg.scene, seed)``; neither = keep the current one),
        then the vehicle at ``eta`` (default: the scene's start, mid depth band, heading north) at rest
        or with body velocities ``nu``; thrust, current and clock reset."""
        if scene is None and seed is not None:
            scene = generate_scene(self.cfg.scene, seed)
        if scene is not None:
            self._build(scene)
            self._optics_rng = np.random.default_rng(scene.seed)
        if eta is None:
            sc = self.scene.config
            eta = [sc.start[0], sc.start[1], sc.band_center, 0.0, 0.0, 0.0]
        self._thrust[:] = 0.0
        self.current.reset()
        self.time = 0.0
        self.set_state(eta, nu)

    def set_conditions(self, water: WaterType | None = None, optics: OpticsConfig | None = None,
                       params: VehicleParams | None = None, current_mean=None) -> None:
        """Another water, optics, vehicle (same thrusters and hull) or current mean (NED m/s) for this
        sim alone (domain randomisation, uwrl.sim.randomize); None keeps each. Call before ``reset``:
        the vehicle's body takes the new mass now, the current's random part is redrawn at the reset."""
        if water is not None or optics is not None:
            self.water = self.water if water is None else water
            self.optics = self.optics if optics is None else optics
            self._imager = UnderwaterImager(self.water, self.optics, self.camera.height, self.camera.width)
        if params is not None:
            if params.n_thrusters != self.thrusters.n or np.any(params.r_g != self.params.r_g):
                raise ValueError("underwater: set_conditions keeps the thrusters and the CG (fix: vary mass, damping "
                                 "and thrust only)")
            self.params = params
            self.model = FossenModel(params, n=1, physics_hz=self.cfg.physics_hz, control_hz=self.cfg.control_hz)
            self.thrusters = self.model.thrusters
            self._a_full = self.thrusters.decay(self.dt)
            self._a_pow = self._a_full[None] ** np.arange(self.substeps + 1)[:, None]
            self._BT = self.thrusters.B.T.copy()
            self._I_diag = np.diag(params.inertia).copy()
            if self.vehicle_id >= 0:
                self._p.changeDynamics(self.vehicle_id, -1, mass=params.mass, localInertiaDiagonal=self._I_diag.tolist(),
                                       physicsClientId=self.client)
        if current_mean is not None:
            self.current.mean[:] = np.asarray(current_mean, np.float64).reshape(3)

    def set_state(self, eta, nu=None) -> None:
        """Teleport the vehicle: eta (6,) NED + ZYX Euler of CO, nu (6,) body FRD (default zero)."""
        p = self._p
        eta = np.asarray(eta, np.float64).reshape(6)
        nu = np.zeros(6) if nu is None else np.asarray(nu, np.float64).reshape(6)
        q = euler_to_quat(eta[3:6])
        R = quat_to_rotmat(q)
        self._acc_w = self._world_accel(R, nu, self._fossen_accel(eta, nu, self._thrust))
        w_w = R @ nu[3:]
        v_cg = R @ (nu[:3] + _x(nu[3:], self._rg))
        h = 0.5 * self.dt   # PyBullet keeps the velocity half a step behind the pose (see step)
        p.resetBasePositionAndOrientation(self.vehicle_id, ((eta[:3] + R @ self._rg) * _S).tolist(),
                                          quat_ned_to_pybullet(q).tolist(), physicsClientId=self.client)
        p.resetBaseVelocity(self.vehicle_id, ((v_cg - h * self._acc_w[:3]) * _S).tolist(),
                            ((w_w - h * self._acc_w[3:]) * _S).tolist(), physicsClientId=self.client)

    def _fossen_accel(self, eta, nu, thrust) -> np.ndarray:
        """Fossen nu_dot (6,) body FRD about CO for this state and thrust."""
        tau = thrust @ self.thrusters.B.T
        return self.model.accel(eta[None], nu[None], tau[None], self.current.velocity)[0]

    def _world_accel(self, R, nu, a) -> np.ndarray:
        """(CG linear, angular) acceleration (6,) in the NED world from body nu, nu_dot about CO."""
        w = nu[3:]
        v_cg = nu[:3] + _x(w, self._rg)
        lin = R @ (a[:3] + _x(a[3:], self._rg) + _x(w, v_cg))
        return np.concatenate([lin, R @ a[3:]])

    def _read(self):
        """(p_co NED, quat FRD->NED, nu at the pose's time) from PyBullet's state (see _kinematics)."""
        p, c, b = self._p, self.client, self.vehicle_id
        pos, q_pb = p.getBasePositionAndOrientation(b, physicsClientId=c)
        lin, ang = p.getBaseVelocity(b, physicsClientId=c)
        p_co, q, _, nu, _ = _kinematics(pos, q_pb, lin, ang, self._acc_w.tolist(), self._rg.tolist(), 0.5 * self.dt)
        return np.array(p_co), np.array(q), np.array(nu)

    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(eta (6,), nu (6,), quat (4,)) from one read of PyBullet's state (the properties read it each)."""
        p_co, q, nu = self._read()
        return np.concatenate([p_co, quat_to_euler(q)]), nu, q

    @property
    def eta(self) -> np.ndarray:
        p_co, q = self._read()[:2]
        return np.concatenate([p_co, quat_to_euler(q)])

    @property
    def nu(self) -> np.ndarray:
        return self._read()[2]

    @property
    def position(self) -> np.ndarray:
        return self._read()[0]

    @property
    def quat(self) -> np.ndarray:
        return self._read()[1]

    @property
    def thrust(self) -> np.ndarray:
        return self._thrust.copy()

    @property
    def current_velocity(self) -> np.ndarray:
        return self.current.velocity[0].copy()

    # --------------------------------------------------------------- dynamics
    def step(self, thruster_cmd, tau_ext=None) -> None:
        """Advance one control period with thruster commands (n_thr,) in [-1, 1] held.

        tau_ext: optional extra body wrench (6,) FRD about CO (N, N m), held over the period.
        """
        cmd = np.asarray(thruster_cmd, np.float64).reshape(-1)
        if cmd.shape != (self.thrusters.n,):
            raise ValueError(f"thruster_cmd has {cmd.size} values, vehicle '{self.params.name}' has "
                             f"{self.thrusters.n} thrusters (fix: one command per thruster)")
        f_cmd = self.thrusters.thrust_curve(cmd)
        if self.thrusters.advance_speed_max is not None:   # thrust loss with advance speed, held over the period
            _, q, nu_r = self._read()
            nu_r[:3] -= quat_to_rotmat(q).T @ self.current.velocity[0]    # inflow: velocity relative to the water
            f_cmd = f_cmd * self.thrusters.advance_factor(f_cmd, nu_r)
        ext = None if tau_ext is None else np.asarray(tau_ext, np.float64).reshape(6)
        # thrust over the period, exact first-order response: f_k = f_cmd + (f_0 - f_cmd) a^k, and its wrench
        f = f_cmd + (self._thrust - f_cmd) * self._a_pow
        tau = f[:-1] @ self._BT
        if ext is not None:
            tau += ext
        cur = self.current
        still = not (cur.std.any() or cur.b.any())     # constant current: no draws, one velocity for the period
        vc = cur.velocity[0].tolist() if still else None
        if still and not any(vc):
            vc = None
        # Each physics step in plain floats: the NumPy form of the same lines (_world_accel, FossenModel.accel)
        # spent ~200 us per step on array overhead for this one vehicle. Forces go out through
        # S = diag(1, -1, -1) (NED <-> PyBullet world).
        p, c, b = self._p, self.client, self.vehicle_id
        get_pose, get_vel, force, torque = p.getBasePositionAndOrientation, p.getBaseVelocity, \
            p.applyExternalForce, p.applyExternalTorque
        step_sim, world = p.stepSimulation, p.WORLD_FRAME
        accel = self.model.accel_one
        m, h, dt = float(self.params.mass), 0.5 * self.dt, self.dt
        rg = self._rg.tolist()
        gx, gy, gz = rg
        Ix, Iy, Iz = self._I_diag.tolist()
        acc = self._acc_w.tolist()
        for tau_k in tau.tolist():
            pos, q_pb = get_pose(b, physicsClientId=c)
            lin, ang = get_vel(b, physicsClientId=c)
            _, _, R, nu, (sx, sy, sz) = _kinematics(pos, q_pb, lin, ang, acc, rg, h)
            (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
            vx, vy, vz, wbx, wby, wbz = nu
            if not still:
                vc = cur.velocity[0].tolist()
            ax, ay, az, bx, by, bz = accel(R, nu, tau_k, vc)       # Fossen nu_dot at t_k
            # world acceleration of the CG: R (a_lin + a_ang x r_g + w x v_cg), R a_ang
            cx, cy, cz = vx + (wby * gz - wbz * gy), vy + (wbz * gx - wbx * gz), vz + (wbx * gy - wby * gx)
            ex = ax + (by * gz - bz * gy) + (wby * cz - wbz * cy)
            ey = ay + (bz * gx - bx * gz) + (wbz * cx - wbx * cz)
            ez = az + (bx * gy - by * gx) + (wbx * cy - wby * cx)
            acc = (r00 * ex + r01 * ey + r02 * ez, r10 * ex + r11 * ey + r12 * ez, r20 * ex + r21 * ey + r22 * ez,
                   r00 * bx + r01 * by + r02 * bz, r10 * bx + r11 * by + r12 * bz, r20 * bx + r21 * by + r22 * bz)
            # PyBullet: v += dt F/m; omega += dt I_w^-1 (T - omega x I_w omega) with its stored omega, I_w = R I R^T
            ex, ey, ez = Ix * bx, Iy * by, Iz * bz                  # I a_ang (body)
            tx, ty, tz = r00 * ex + r01 * ey + r02 * ez, r10 * ex + r11 * ey + r12 * ez, r20 * ex + r21 * ey + r22 * ez
            ex = Ix * (r00 * sx + r10 * sy + r20 * sz)              # I R^T omega
            ey = Iy * (r01 * sx + r11 * sy + r21 * sz)
            ez = Iz * (r02 * sx + r12 * sy + r22 * sz)
            jx, jy, jz = r00 * ex + r01 * ey + r02 * ez, r10 * ex + r11 * ey + r12 * ez, r20 * ex + r21 * ey + r22 * ez
            tx, ty, tz = tx + (sy * jz - sz * jy), ty + (sz * jx - sx * jz), tz + (sx * jy - sy * jx)
            force(b, -1, (m * acc[0], -(m * acc[1]), -(m * acc[2])), pos, world, physicsClientId=c)   # at the CG
            torque(b, -1, (tx, -ty, -tz), world, physicsClientId=c)
            step_sim(physicsClientId=c)
            if not still:
                cur.step(dt)
            self.time += dt
        self._acc_w = np.array(acc)
        self._thrust = f[-1].copy()

    def collisions(self) -> list[int]:
        """Sorted obstacle indices (into ``scene.obstacles``) the hull touches now."""
        p, c = self._p, self.client
        p.performCollisionDetection(physicsClientId=c)
        hits = {self.body_to_obstacle[pt[2]] for pt in p.getContactPoints(bodyA=self.vehicle_id, physicsClientId=c)
                if pt[8] <= self.cfg.contact_tolerance and pt[2] in self.body_to_obstacle}
        return sorted(hits)

    # ---------------------------------------------------------------- camera
    def render(self) -> dict[str, np.ndarray]:
        """Camera outputs (rgb = clean render, segmentation, depth, range, hit, K, camera pose) plus
        ``underwater`` (H, W, 3) uint8, ``transmission`` (H, W) float32 of the reference channel's direct
        signal, ``transmission_rgb`` and ``transmission_backscatter_rgb`` (H, W, 3) float32 (direct and
        backscatter terms). Pixels that hit nothing: range = inf, both transmissions 0."""
        p_co, q = self._read()[:2]
        if self.raycaster is not None:
            return self._render_raycast(p_co, q)
        out = self.camera.render(self.client, p_co, q)
        uw = underwater(out["rgb"], out["range"], self.water, self.optics, self._optics_rng, hit=out["hit"],
                        camera_depth=self.camera.center_depth(p_co, q), ray_down=self.camera.ray_down(q),
                        unit_rays=self.camera.unit_rays)
        out["underwater"] = to_uint8(uw["image"])
        for k in ("transmission", "transmission_rgb", "transmission_backscatter_rgb"):
            out[k] = uw[k]
        return out

    def _render_raycast(self, p_co, q) -> dict[str, np.ndarray]:
        """render()'s outputs less rgb and underwater (no texture): transmission as optics.underwater
        computes it, from the range, at infinity where nothing is hit."""
        out = self.raycaster.render_one(self.raycast_geometry, p_co, q)
        if not self.cfg.camera.segmentation:
            del out["segmentation"]
        t = transmission(out["range"], self.water.beta_D)          # range = inf where nothing is hit: t = 0
        out["transmission"] = t[..., CHANNELS[self.optics.reference_channel]]
        out["transmission_rgb"] = t
        out["transmission_backscatter_rgb"] = transmission(out["range"], self.water.beta_B)
        out["K"] = self.camera.K.copy()
        p_ned, R_ned = self.camera.pose(p_co, q)
        out["camera_position_ned"] = p_ned
        out["camera_quat_ned"] = rotmat_to_quat(R_ned)
        return out

    def observe(self, rgb_out: np.ndarray | None = None, depth_out: np.ndarray | None = None,
                source: str = "underwater", position=None, quat=None) -> None:
        """One camera frame for a camera env, written into the given arrays (either may be None):
        ``rgb_out`` (3, H, W) uint8 = ``render()["underwater"]`` channel-first (``source="underwater"``)
        or the clean render (``"clean"``); ``depth_out`` (H, W) float32 = ``render()["depth"]``.
        ``position``/``quat``: the vehicle pose if the caller has just read it (else it is read).

        The same numbers as :meth:`render` (tested) without what an observation does not use
        (range, transmission, float image, segmentation, camera pose), plane by plane into reused
        work arrays: ~1.5 ms less than render() + to channel-first per 416x128 frame (whose bare
        getCameraImage is ~10 ms on the development machine)."""
        if position is None or quat is None:
            position, quat = self._read()[:2]
        cam = self.camera
        if self.raycaster is not None:
            if rgb_out is not None:
                raise ValueError("underwater: sim.renderer=raycast renders depth, range and ids, not the RGB image this "
                                 "observation needs (fix: task.observation=depth, or sim.renderer=pybullet)")
            if depth_out is not None:
                np.copyto(depth_out, self.raycaster.render_one(self.raycast_geometry, position, quat)["depth"])
            return
        _, _, rgba, dbuf, seg = cam.raw_image(self.client, position, quat)
        depth, hit = cam.depth_and_hit(dbuf, seg, out=self._depth_buf if depth_out is None else depth_out,
                                       fill_far=depth_out is not None)
        if rgb_out is not None:
            rgb = np.asarray(rgba, np.uint8).reshape(cam.height, cam.width, 4).transpose(2, 0, 1)[:3]
            if source == "clean":
                np.copyto(rgb_out, rgb)
            else:   # range, inf where nothing is hit (depth >= near > 0, so x / False = inf)
                np.multiply(depth, cam.ray_norm, out=self._range_buf)
                with np.errstate(divide="ignore"):
                    np.divide(self._range_buf, hit, out=self._range_buf)
                self._imager(rgb, self._range_buf, rgb_out, rng=self._optics_rng,
                             camera_depth=cam.center_depth(position, quat),
                             ray_down=cam.ray_down(quat, out=self._down_buf), unit_rays=cam.unit_rays)

    # -------------------------------------------------------------- lifetime
    def close(self) -> None:
        if getattr(self, "client", -1) >= 0:
            try:
                self._p.disconnect(physicsClientId=self.client)
            except Exception:  # already gone
                pass
            self.client = -1

    def __enter__(self) -> "UnderwaterSim":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        self.close()


@SIMS.register("underwater", schema=UnderwaterConfig)
def make_underwater(sim_cfg) -> UnderwaterSim:
    """The backend object: an :class:`UnderwaterSim` built from the ``sim`` config node."""
    return UnderwaterSim(UnderwaterConfig.from_mapping(sim_cfg))
