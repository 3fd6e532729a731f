"""Frames, rotations and units: the one place where conventions are decided.

Units
    SI everywhere: metres, seconds, kilograms, newtons, radians. Angles are radians
    in every function here (there is no degree API on purpose).

Frames
    * World, inside the dynamics (Fossen): **NED**, x north, y east, z down.
      A waypoint ``(2, 2, 0)`` means north 2 m, east 2 m, down 0 m (at the surface).
    * Body, inside the dynamics (Fossen): **FRD**, x forward, y right (starboard), z down.
      Origin CO = the vehicle's reference point (see ``VehicleParams.r_g``, ``r_b``).
    * World, at the PyBullet boundary: **x north, y west, z up** (Z-up, as PyBullet wants
      for gravity and rendering). It is NED rotated by pi about the x (north) axis, so
      the conversion is ``diag(1, -1, -1)`` for positions, velocities and forces alike,
      and it is its own inverse. NED down = PyBullet -z.
    * Body, at the PyBullet boundary: **FLU**, x forward, y left, z up = FRD rotated by
      pi about x, i.e. also ``diag(1, -1, -1)``.

Orientation
    * Euler angles ``(phi, theta, psi)`` = (roll, pitch, yaw), **ZYX** (yaw, then pitch,
      then roll, intrinsic): ``R = Rz(psi) @ Ry(theta) @ Rx(phi)``. ``R`` maps body
      vectors into world vectors (``v_world = R @ v_body``). This is Fossen's
      ``R_b^n(Theta)`` and also the convention of ``pybullet.getQuaternionFromEuler``.
    * Quaternions are stored **(x, y, z, w)** (scalar last), as PyBullet does,
      Hamilton product, unit norm, representing the same body->world rotation as ``R``.
    * NED/FRD orientation -> PyBullet/FLU orientation: ``R_pb = S R S`` with
      ``S = diag(1,-1,-1)``; for quaternions ``(x, y, z, w) -> (x, -y, -z, w)`` and for
      Euler angles ``(phi, theta, psi) -> (phi, -theta, -psi)``.

All functions are batched: any leading shape ``(..., 3)`` / ``(..., 4)`` / ``(..., 6)``
works (a single vector too). They return new float64 arrays.
"""
from __future__ import annotations

import numpy as np

# --------------------------------------------------------------------------- units
GRAVITY = 9.81  # m/s^2, standard value used across the project
RHO_FRESH = 1000.0  # kg/m^3, fresh water
RHO_SEA = 1025.0  # kg/m^3, sea water

#: NED <-> PyBullet world and FRD <-> FLU body (a rotation of pi about x; own inverse)
FLIP_YZ = np.array([1.0, -1.0, -1.0])

__all__ = [
    "GRAVITY", "RHO_FRESH", "RHO_SEA", "FLIP_YZ",
    "wrap_angle", "skew", "cross",
    "rot_x", "rot_y", "rot_z", "euler_to_rotmat", "rotmat_to_euler",
    "euler_to_quat", "quat_to_euler", "quat_to_rotmat", "rotmat_to_quat",
    "quat_multiply", "quat_conjugate", "quat_normalize",
    "body_to_world", "world_to_body", "euler_rate_matrix", "kinematics_J", "eta_dot",
    "ned_to_pybullet", "pybullet_to_ned", "frd_to_flu", "flu_to_frd",
    "quat_ned_to_pybullet", "quat_pybullet_to_ned",
    "euler_ned_to_pybullet", "euler_pybullet_to_ned",
    "ned_pose_to_pybullet", "pybullet_pose_to_ned",
    "nu_to_pybullet_velocity", "pybullet_velocity_to_nu", "wrench_frd_to_flu",
]


def _f64(a) -> np.ndarray:
    return np.asarray(a, dtype=np.float64)


def wrap_angle(a):
    """Wrap angles to [-pi, pi)."""
    a = _f64(a)
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def skew(v) -> np.ndarray:
    """Skew-symmetric matrix S(v) with S(v) @ w == cross(v, w). (..., 3) -> (..., 3, 3)."""
    v = _f64(v)
    z = np.zeros(v.shape[:-1])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack(
        [np.stack([z, -w, y], -1), np.stack([w, z, -x], -1), np.stack([-y, x, z], -1)], -2
    )


def cross(a, b) -> np.ndarray:
    """Batched cross product over the last axis (faster than np.cross for small rows)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    out = np.empty(a.shape if a.shape == b.shape else np.broadcast_shapes(a.shape, b.shape))
    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    bx, by, bz = b[..., 0], b[..., 1], b[..., 2]
    np.subtract(ay * bz, az * by, out=out[..., 0])
    np.subtract(az * bx, ax * bz, out=out[..., 1])
    np.subtract(ax * by, ay * bx, out=out[..., 2])
    return out


# ----------------------------------------------------------------------- rotations
def rot_x(a) -> np.ndarray:
    a = _f64(a)
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def rot_y(a) -> np.ndarray:
    a = _f64(a)
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def rot_z(a) -> np.ndarray:
    a = _f64(a)
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def euler_to_rotmat(euler) -> np.ndarray:
    """ZYX Euler (phi, theta, psi) (..., 3) -> body->world rotation (..., 3, 3) (Fossen eq. 2.18)."""
    e = _f64(euler)
    cf, sf = np.cos(e[..., 0]), np.sin(e[..., 0])
    ct, st = np.cos(e[..., 1]), np.sin(e[..., 1])
    cp, sp = np.cos(e[..., 2]), np.sin(e[..., 2])
    return np.stack(
        [
            np.stack([cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st], -1),
            np.stack([sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf], -1),
            np.stack([-st, ct * sf, ct * cf], -1),
        ],
        -2,
    )


def rotmat_to_euler(R) -> np.ndarray:
    """Body->world rotation (..., 3, 3) -> ZYX Euler (phi, theta, psi); theta in [-pi/2, pi/2]."""
    R = _f64(R)
    phi = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    theta = -np.arcsin(np.clip(R[..., 2, 0], -1.0, 1.0))
    psi = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return np.stack([phi, theta, psi], -1)


def euler_to_quat(euler) -> np.ndarray:
    """ZYX Euler (phi, theta, psi) -> quaternion (x, y, z, w); equals pybullet.getQuaternionFromEuler."""
    e = _f64(euler) * 0.5
    cf, sf = np.cos(e[..., 0]), np.sin(e[..., 0])
    ct, st = np.cos(e[..., 1]), np.sin(e[..., 1])
    cp, sp = np.cos(e[..., 2]), np.sin(e[..., 2])
    return np.stack(
        [
            sf * ct * cp - cf * st * sp,
            cf * st * cp + sf * ct * sp,
            cf * ct * sp - sf * st * cp,
            cf * ct * cp + sf * st * sp,
        ],
        -1,
    )


def quat_to_euler(q) -> np.ndarray:
    """Quaternion (x, y, z, w) -> ZYX Euler (phi, theta, psi); equals pybullet.getEulerFromQuaternion.

    Near theta = +-pi/2 (gimbal lock) phi and psi are not separately defined; the
    asin argument is clipped so the result stays finite.
    """
    q = quat_normalize(q)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    phi = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    theta = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    psi = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.stack([phi, theta, psi], -1)


def quat_normalize(q) -> np.ndarray:
    q = _f64(q)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_conjugate(q) -> np.ndarray:
    q = _f64(q)
    return q * np.array([-1.0, -1.0, -1.0, 1.0])


def quat_multiply(a, b) -> np.ndarray:
    """Hamilton product a (x) b, both (x, y, z, w): rotation b first, then a."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    ax, ay, az, aw = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bx, by, bz, bw = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 1] = aw * by - ax * bz + ay * bw + az * bx
    out[..., 2] = aw * bz + ax * by - ay * bx + az * bw
    out[..., 3] = aw * bw - ax * bx - ay * by - az * bz
    return out


def quat_to_rotmat(q) -> np.ndarray:
    """Quaternion (x, y, z, w) (normalised here) -> body->world rotation (..., 3, 3)."""
    q = quat_normalize(q)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1.0 - 2.0 * (yy + zz)
    R[..., 0, 1] = 2.0 * (xy - wz)
    R[..., 0, 2] = 2.0 * (xz + wy)
    R[..., 1, 0] = 2.0 * (xy + wz)
    R[..., 1, 1] = 1.0 - 2.0 * (xx + zz)
    R[..., 1, 2] = 2.0 * (yz - wx)
    R[..., 2, 0] = 2.0 * (xz - wy)
    R[..., 2, 1] = 2.0 * (yz + wx)
    R[..., 2, 2] = 1.0 - 2.0 * (xx + yy)
    return R


def rotmat_to_quat(R) -> np.ndarray:
    """Rotation (..., 3, 3) -> quaternion (x, y, z, w) with w >= 0 (Shepperd's method, batched)."""
    R = _f64(R)
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    tr = m00 + m11 + m22
    # four candidate formulas; pick the numerically best per element
    cand = np.stack([tr, m00, m11, m22], -1)
    k = np.argmax(cand, axis=-1)
    s0 = np.sqrt(np.maximum(1.0 + tr, 1e-300)) * 2.0
    s1 = np.sqrt(np.maximum(1.0 + m00 - m11 - m22, 1e-300)) * 2.0
    s2 = np.sqrt(np.maximum(1.0 - m00 + m11 - m22, 1e-300)) * 2.0
    s3 = np.sqrt(np.maximum(1.0 - m00 - m11 + m22, 1e-300)) * 2.0
    q0 = np.stack([(R[..., 2, 1] - R[..., 1, 2]) / s0, (R[..., 0, 2] - R[..., 2, 0]) / s0,
                   (R[..., 1, 0] - R[..., 0, 1]) / s0, 0.25 * s0], -1)
    q1 = np.stack([0.25 * s1, (R[..., 0, 1] + R[..., 1, 0]) / s1,
                   (R[..., 0, 2] + R[..., 2, 0]) / s1, (R[..., 2, 1] - R[..., 1, 2]) / s1], -1)
    q2 = np.stack([(R[..., 0, 1] + R[..., 1, 0]) / s2, 0.25 * s2,
                   (R[..., 1, 2] + R[..., 2, 1]) / s2, (R[..., 0, 2] - R[..., 2, 0]) / s2], -1)
    q3 = np.stack([(R[..., 0, 2] + R[..., 2, 0]) / s3, (R[..., 1, 2] + R[..., 2, 1]) / s3,
                   0.25 * s3, (R[..., 1, 0] - R[..., 0, 1]) / s3], -1)
    kk = k[..., None]
    q = np.where(kk == 0, q0, np.where(kk == 1, q1, np.where(kk == 2, q2, q3)))
    q = quat_normalize(q)
    return np.where(q[..., 3:4] < 0, -q, q)


# ---------------------------------------------------------------------- kinematics
def body_to_world(euler, v_body) -> np.ndarray:
    """Rotate body-frame (FRD) vectors into the world (NED): R(euler) @ v."""
    return np.einsum("...ij,...j->...i", euler_to_rotmat(euler), _f64(v_body))


def world_to_body(euler, v_world) -> np.ndarray:
    """Rotate world (NED) vectors into the body frame (FRD): R(euler)^T @ v."""
    return np.einsum("...ji,...j->...i", euler_to_rotmat(euler), _f64(v_world))


def euler_rate_matrix(euler, cos_min: float = 1e-6) -> np.ndarray:
    """T(Theta) with Theta_dot = T @ omega_body (Fossen eq. 2.28/2.29). (..., 3) -> (..., 3, 3).

    Singular at theta = +-pi/2: |cos(theta)| is clamped to ``cos_min`` (sign kept) so the
    result stays finite. The dynamics in :mod:`uwrl.sim.hydrodynamics` do not use this
    (they integrate a quaternion); it is for analysis and controllers.
    """
    e = _f64(euler)
    cf, sf = np.cos(e[..., 0]), np.sin(e[..., 0])
    ct = np.cos(e[..., 1])
    ct = np.where(np.abs(ct) < cos_min, np.where(ct < 0, -cos_min, cos_min), ct)
    st = np.sin(e[..., 1])
    tt = st / ct
    o, z = np.ones_like(cf), np.zeros_like(cf)
    return np.stack(
        [
            np.stack([o, sf * tt, cf * tt], -1),
            np.stack([z, cf, -sf], -1),
            np.stack([z, sf / ct, cf / ct], -1),
        ],
        -2,
    )


def kinematics_J(eta) -> np.ndarray:
    """J(eta) = blockdiag(R(Theta), T(Theta)) with eta_dot = J @ nu (Fossen eq. 2.40). (..., 6, 6)."""
    eta = _f64(eta)
    J = np.zeros(eta.shape[:-1] + (6, 6))
    J[..., :3, :3] = euler_to_rotmat(eta[..., 3:6])
    J[..., 3:, 3:] = euler_rate_matrix(eta[..., 3:6])
    return J


def eta_dot(eta, nu) -> np.ndarray:
    """eta_dot = J(eta) @ nu, batched (..., 6)."""
    return np.einsum("...ij,...j->...i", kinematics_J(eta), _f64(nu))


# ------------------------------------------------------------ PyBullet boundary
def ned_to_pybullet(pos) -> np.ndarray:
    """World NED (north, east, down) -> PyBullet world (north, west, up). Also for velocities/forces."""
    return _f64(pos) * FLIP_YZ


def pybullet_to_ned(pos) -> np.ndarray:
    """PyBullet world (north, west, up) -> world NED. Also for velocities/forces."""
    return _f64(pos) * FLIP_YZ


def frd_to_flu(v) -> np.ndarray:
    """Body FRD vector -> body FLU vector (PyBullet link frame)."""
    return _f64(v) * FLIP_YZ


def flu_to_frd(v) -> np.ndarray:
    """Body FLU vector -> body FRD vector."""
    return _f64(v) * FLIP_YZ


def quat_ned_to_pybullet(q) -> np.ndarray:
    """Orientation of FRD body in NED -> orientation of FLU body in PyBullet world, (x,y,z,w)."""
    return _f64(q) * np.array([1.0, -1.0, -1.0, 1.0])


def quat_pybullet_to_ned(q) -> np.ndarray:
    """Orientation of FLU body in PyBullet world -> orientation of FRD body in NED, (x,y,z,w)."""
    return _f64(q) * np.array([1.0, -1.0, -1.0, 1.0])


def euler_ned_to_pybullet(euler) -> np.ndarray:
    """ZYX Euler in NED/FRD -> ZYX Euler in PyBullet/FLU: (phi, -theta, -psi)."""
    return _f64(euler) * FLIP_YZ


def euler_pybullet_to_ned(euler) -> np.ndarray:
    """ZYX Euler in PyBullet/FLU -> ZYX Euler in NED/FRD: (phi, -theta, -psi)."""
    return _f64(euler) * FLIP_YZ


def ned_pose_to_pybullet(eta) -> tuple[np.ndarray, np.ndarray]:
    """eta (..., 6) in NED -> (position (..., 3), quaternion (..., 4) xyzw) in PyBullet world."""
    eta = _f64(eta)
    return ned_to_pybullet(eta[..., :3]), quat_ned_to_pybullet(euler_to_quat(eta[..., 3:6]))


def pybullet_pose_to_ned(pos, quat) -> np.ndarray:
    """PyBullet (position, quaternion xyzw) -> eta (..., 6) in NED with ZYX Euler angles."""
    return np.concatenate(
        [pybullet_to_ned(pos), quat_to_euler(quat_pybullet_to_ned(quat))], axis=-1
    )


def nu_to_pybullet_velocity(eta, nu) -> tuple[np.ndarray, np.ndarray]:
    """Body velocities nu (FRD) -> (linear, angular) velocity in the PyBullet world frame.

    Suitable for ``pybullet.resetBaseVelocity`` (which takes world-frame velocities) when
    the base frame is at the body origin CO.
    """
    R = euler_to_rotmat(_f64(eta)[..., 3:6])
    nu = _f64(nu)
    lin = np.einsum("...ij,...j->...i", R, nu[..., :3])
    ang = np.einsum("...ij,...j->...i", R, nu[..., 3:6])
    return ned_to_pybullet(lin), ned_to_pybullet(ang)


def pybullet_velocity_to_nu(quat, lin, ang) -> np.ndarray:
    """PyBullet world-frame (linear, angular) velocity + PyBullet orientation -> nu (FRD), (..., 6)."""
    R_ned = quat_to_rotmat(quat_pybullet_to_ned(quat))
    v = np.einsum("...ji,...j->...i", R_ned, pybullet_to_ned(lin))
    w = np.einsum("...ji,...j->...i", R_ned, pybullet_to_ned(ang))
    return np.concatenate([v, w], axis=-1)


def wrench_frd_to_flu(tau) -> np.ndarray:
    """Body wrench (X,Y,Z,K,M,N) in FRD -> (force, torque) in FLU, for PyBullet LINK_FRAME forces."""
    tau = _f64(tau)
    return np.concatenate([frd_to_flu(tau[..., :3]), frd_to_flu(tau[..., 3:6])], axis=-1)
