"""Frames and conversions (uwrl.sim.frames): round trips, known cases, PyBullet agreement."""
from __future__ import annotations

import numpy as np
import pybullet as pb
import pytest

from uwrl.sim import frames as F

RNG = np.random.default_rng(1234)


def random_euler(n: int) -> np.ndarray:
    """Random ZYX angles with pitch away from +-90 deg (where Euler angles are not unique)."""
    e = RNG.uniform(-np.pi, np.pi, (n, 3))
    e[:, 1] = RNG.uniform(-1.5, 1.5, n)
    return e


def random_quat(n: int) -> np.ndarray:
    return F.quat_normalize(RNG.standard_normal((n, 4)))


# ----------------------------------------------------------------- positions
def test_ned_pybullet_positions_known_and_round_trip():
    # NED down is PyBullet -z; north stays +x; east is PyBullet -y (PyBullet y = west)
    np.testing.assert_allclose(F.ned_to_pybullet([0, 0, 1]), [0, 0, -1])
    np.testing.assert_allclose(F.ned_to_pybullet([1, 0, 0]), [1, 0, 0])
    np.testing.assert_allclose(F.ned_to_pybullet([0, 1, 0]), [0, -1, 0])
    # waypoint (2, 2, 0): north 2, east 2, at the surface
    np.testing.assert_allclose(F.ned_to_pybullet([2, 2, 0]), [2, -2, 0])
    p = RNG.standard_normal((7, 5, 3))
    np.testing.assert_allclose(F.pybullet_to_ned(F.ned_to_pybullet(p)), p)
    np.testing.assert_allclose(F.flu_to_frd(F.frd_to_flu(p)), p)
    # body: FRD right = FLU -y, FRD down = FLU -z
    np.testing.assert_allclose(F.frd_to_flu([0, 1, 0]), [0, -1, 0])
    np.testing.assert_allclose(F.frd_to_flu([0, 0, 1]), [0, 0, -1])


# ----------------------------------------------------------------- rotations
def test_euler_to_quat_matches_pybullet():
    e = random_euler(50)
    q = F.euler_to_quat(e)
    for ei, qi in zip(e, q):
        np.testing.assert_allclose(qi, pb.getQuaternionFromEuler(ei.tolist()), atol=1e-12)


def test_quat_to_euler_matches_pybullet_and_round_trips():
    q = random_quat(50)
    e = F.quat_to_euler(q)
    for ei, qi in zip(e, q):
        np.testing.assert_allclose(ei, pb.getEulerFromQuaternion(qi.tolist()), atol=1e-9)
    e0 = random_euler(200)
    np.testing.assert_allclose(F.quat_to_euler(F.euler_to_quat(e0)), e0, atol=1e-10)


def test_rotation_matrices_consistent_with_pybullet():
    q = random_quat(30)
    R = F.quat_to_rotmat(q)
    for Ri, qi in zip(R, q):
        np.testing.assert_allclose(Ri, np.reshape(pb.getMatrixFromQuaternion(qi.tolist()), (3, 3)), atol=1e-12)
    e = random_euler(100)
    Re = F.euler_to_rotmat(e)
    np.testing.assert_allclose(Re, F.quat_to_rotmat(F.euler_to_quat(e)), atol=1e-12)
    np.testing.assert_allclose(Re, F.rot_z(e[:, 2]) @ F.rot_y(e[:, 1]) @ F.rot_x(e[:, 0]), atol=1e-12)
    np.testing.assert_allclose(F.rotmat_to_euler(Re), e, atol=1e-10)
    # orthonormal, proper
    np.testing.assert_allclose(Re @ np.swapaxes(Re, -1, -2), np.broadcast_to(np.eye(3), Re.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(Re), 1.0, atol=1e-12)


def test_rotmat_to_quat_round_trip_including_half_turns():
    q = random_quat(200)
    extra = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1],
                      [0.7071067811865476, 0.7071067811865476, 0, 0]], float)
    q = np.concatenate([q, extra])
    q2 = F.rotmat_to_quat(F.quat_to_rotmat(q))
    # same rotation: q2 == +-q
    sign = np.sign(np.sum(q * q2, axis=-1, keepdims=True))
    np.testing.assert_allclose(q2 * sign, q, atol=1e-12)


def test_known_orientations_in_ned():
    # yaw +90 deg in NED: body x (forward) points east
    np.testing.assert_allclose(F.body_to_world([0, 0, np.pi / 2], [1, 0, 0]), [0, 1, 0], atol=1e-15)
    # pitch +30 deg: nose up, i.e. forward has a negative (up) NED z component
    fwd = F.body_to_world([0, np.deg2rad(30), 0], [1, 0, 0])
    assert fwd[2] < 0 and fwd[0] > 0
    # roll +30 deg: starboard side goes down
    assert F.body_to_world([np.deg2rad(30), 0, 0], [0, 1, 0])[2] > 0
    e = random_euler(20)
    v = RNG.standard_normal((20, 3))
    np.testing.assert_allclose(F.world_to_body(e, F.body_to_world(e, v)), v, atol=1e-12)


def test_yaw_90_in_pybullet_frame():
    pos, quat = F.ned_pose_to_pybullet(np.array([2.0, 2.0, 0.0, 0.0, 0.0, np.pi / 2]))
    np.testing.assert_allclose(pos, [2, -2, 0])
    R_pb = np.reshape(pb.getMatrixFromQuaternion(quat.tolist()), (3, 3))
    # body FLU x (forward) in PyBullet world: east = -y
    np.testing.assert_allclose(R_pb[:, 0], [0, -1, 0], atol=1e-12)
    # body FLU z (up) stays PyBullet +z
    np.testing.assert_allclose(R_pb[:, 2], [0, 0, 1], atol=1e-12)
    # Euler rule: (phi, theta, psi) NED -> (phi, -theta, -psi) PyBullet
    e = random_euler(40)
    for ei in e:
        q_pb = F.quat_ned_to_pybullet(F.euler_to_quat(ei))
        R1 = np.reshape(pb.getMatrixFromQuaternion(q_pb.tolist()), (3, 3))
        R2 = np.reshape(pb.getMatrixFromQuaternion(pb.getQuaternionFromEuler(F.euler_ned_to_pybullet(ei).tolist())), (3, 3))
        np.testing.assert_allclose(R1, R2, atol=1e-12)


def test_pose_and_velocity_round_trips():
    n = 25
    eta = np.concatenate([RNG.standard_normal((n, 3)), random_euler(n)], axis=1)
    pos, quat = F.ned_pose_to_pybullet(eta)
    np.testing.assert_allclose(F.pybullet_pose_to_ned(pos, quat), eta, atol=1e-10)
    # the PyBullet orientation is S R S (pi about x on both sides)
    S = np.diag(F.FLIP_YZ)
    np.testing.assert_allclose(F.quat_to_rotmat(quat), S @ F.euler_to_rotmat(eta[:, 3:]) @ S, atol=1e-12)
    nu = RNG.standard_normal((n, 6))
    lin, ang = F.nu_to_pybullet_velocity(eta, nu)
    np.testing.assert_allclose(F.pybullet_velocity_to_nu(quat, lin, ang), nu, atol=1e-12)
    # world NED linear velocity == R v
    np.testing.assert_allclose(F.pybullet_to_ned(lin), F.body_to_world(eta[:, 3:], nu[:, :3]), atol=1e-12)
    tau = RNG.standard_normal((n, 6))
    np.testing.assert_allclose(F.wrench_frd_to_flu(tau), tau * np.r_[F.FLIP_YZ, F.FLIP_YZ])


def test_through_a_pybullet_body():
    """Write a NED state into a PyBullet body and read it back."""
    cid = pb.connect(pb.DIRECT)
    try:
        body = pb.createMultiBody(baseMass=1.0, baseCollisionShapeIndex=pb.createCollisionShape(pb.GEOM_SPHERE, radius=0.1, physicsClientId=cid), physicsClientId=cid)
        for _ in range(5):
            eta = np.r_[RNG.standard_normal(3), random_euler(1)[0]]
            nu = RNG.standard_normal(6)
            pos, quat = F.ned_pose_to_pybullet(eta)
            lin, ang = F.nu_to_pybullet_velocity(eta, nu)
            pb.resetBasePositionAndOrientation(body, pos.tolist(), quat.tolist(), physicsClientId=cid)
            pb.resetBaseVelocity(body, lin.tolist(), ang.tolist(), physicsClientId=cid)
            p2, q2 = pb.getBasePositionAndOrientation(body, physicsClientId=cid)
            l2, a2 = pb.getBaseVelocity(body, physicsClientId=cid)
            np.testing.assert_allclose(F.pybullet_pose_to_ned(p2, q2), eta, atol=1e-6)
            np.testing.assert_allclose(F.pybullet_velocity_to_nu(q2, l2, a2), nu, atol=1e-6)
    finally:
        pb.disconnect(cid)


# ---------------------------------------------------------------- kinematics
def test_euler_rates_match_quaternion_integration():
    """T(Theta) omega equals the finite-difference rate of Euler angles of a rotating body."""
    e = random_euler(30) * np.array([1.0, 0.9, 1.0])
    w = RNG.standard_normal((30, 3))
    h = 1e-6
    q = F.euler_to_quat(e)
    dq = np.concatenate([np.sin(0.5 * h * np.linalg.norm(w, axis=1, keepdims=True)) * w / np.linalg.norm(w, axis=1, keepdims=True),
                         np.cos(0.5 * h * np.linalg.norm(w, axis=1, keepdims=True))], axis=1)
    e2 = F.quat_to_euler(F.quat_multiply(q, dq))  # body-frame rotation
    rate_fd = F.wrap_angle(e2 - e) / h
    rate = np.einsum("nij,nj->ni", F.euler_rate_matrix(e), w)
    np.testing.assert_allclose(rate_fd, rate, rtol=1e-4, atol=1e-4)
    eta = np.concatenate([RNG.standard_normal((30, 3)), e], axis=1)
    nu = np.concatenate([RNG.standard_normal((30, 3)), w], axis=1)
    ed = F.eta_dot(eta, nu)
    np.testing.assert_allclose(ed[:, :3], F.body_to_world(e, nu[:, :3]), atol=1e-12)
    np.testing.assert_allclose(ed[:, 3:], rate, atol=1e-12)


def test_euler_rate_guard_at_gimbal_lock():
    T = F.euler_rate_matrix(np.array([0.3, np.pi / 2, 0.2]))
    assert np.all(np.isfinite(T))


def test_helpers():
    np.testing.assert_allclose(F.wrap_angle([np.pi + 0.1, -np.pi - 0.1, 0.5]), [-np.pi + 0.1, np.pi - 0.1, 0.5], atol=1e-12)
    a, b = RNG.standard_normal((4, 3)), RNG.standard_normal((4, 3))
    np.testing.assert_allclose(F.cross(a, b), np.cross(a, b), atol=1e-12)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", F.skew(a), b), np.cross(a, b), atol=1e-12)
    qa, qb = random_quat(6), random_quat(6)
    np.testing.assert_allclose(F.quat_to_rotmat(F.quat_multiply(qa, qb)), F.quat_to_rotmat(qa) @ F.quat_to_rotmat(qb), atol=1e-12)
    assert F.RHO_FRESH == 1000.0 and F.RHO_SEA == 1025.0 and F.GRAVITY == pytest.approx(9.81)
