"""Camera geometry against PyBullet ray tests, and the underwater image model against hand numbers."""
import math

import numpy as np
import pybullet as p
import pytest

from uwrl.sim.camera import Camera, CameraConfig
from uwrl.sim.optics import OpticsConfig, available_waters, load_water, underwater
from uwrl.sim.scenes import Obstacle, Scene, SceneConfig, build_in_pybullet

YAW, PITCH = 0.3, -0.1                 # vehicle heading (rad, from north toward east), nose-down pitch
CAM_POS = (1.0, 0.5, 2.0)              # vehicle CO, NED m
MOUNT = (0.2, 0.05, 0.1)               # camera on the vehicle, FRD m


def _rot_zyx(phi, theta, psi):
    cf, sf, ct, st, cp, sp = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta), math.cos(psi), math.sin(psi)
    Rz = np.array([[cp, -sp, 0], [sp, cp, 0], [0, 0, 1]])
    Ry = np.array([[ct, 0, st], [0, 1, 0], [-st, 0, ct]])
    Rx = np.array([[1, 0, 0], [0, cf, -sf], [0, sf, cf]])
    return Rz @ Ry @ Rx


def _quat_from_R(R):   # (x, y, z, w), R with positive trace here
    w = math.sqrt(1.0 + np.trace(R)) / 2
    return np.array([(R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w), w])


@pytest.fixture(scope="module")
def world():
    """A wall 8 m ahead, a turned box 4 m ahead-left, a seafloor; DIRECT client."""
    c = p.connect(p.DIRECT)
    R = _rot_zyx(0, 0, YAW)
    ahead = lambda d, side: np.array(CAM_POS) + R @ np.array([d, side, 0.0])  # noqa: E731
    wall = Obstacle("wall", tuple(ahead(8.0, 0.0)), (0.3, 12.0, 8.0), YAW + 0.2, (0.6, 0.6, 0.65, 1))
    box = Obstacle("box", tuple(ahead(4.0, -1.2)), (1.0, 1.5, 3.0), 0.7, (0.8, 0.5, 0.2, 1))
    floor = Obstacle("seafloor", (0.0, 0.0, 5.1), (100.0, 100.0, 0.2), 0.0, (0.76, 0.7, 0.5, 1))
    bodies = build_in_pybullet(Scene([wall, box, floor], SceneConfig(), 0), c)
    yield c, {v: k for k, v in bodies.items()}
    p.disconnect(c)


def _expected_rays(cam, W, H):
    """Ray origin and unit directions (PyBullet world) built here from K, the mount and the pose."""
    K = cam.K
    u, v = np.meshgrid(np.arange(W), np.arange(H))
    d_opt = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones((H, W))], -1)
    R_body_opt = np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]], float)   # optical z = forward, x = right, y = down
    R_b = _rot_zyx(0.0, PITCH, YAW)
    d_ned = d_opt @ (R_b @ R_body_opt).T
    o_ned = np.array(CAM_POS) + R_b @ np.array(MOUNT)
    axis_ned = R_b @ np.array([1.0, 0.0, 0.0])
    flip = np.array([1.0, -1.0, -1.0])
    return o_ned * flip, d_ned * flip / np.linalg.norm(d_ned, axis=-1, keepdims=True), axis_ned * flip


@pytest.mark.parametrize("W, H", [(416, 128), (84, 84), (65, 33)])
def test_depth_and_range_match_ray_tests(world, W, H):
    c, idx_to_body = world
    cam = Camera(CameraConfig(width=W, height=H, hfov_deg=80.0, mount_position=MOUNT))
    assert cam.K[0, 0] == pytest.approx((W / 2) / math.tan(math.radians(40.0)))
    quat = _quat_from_R(_rot_zyx(0.0, PITCH, YAW))
    out = cam.render(c, CAM_POS, quat)
    origin, dirs, axis = _expected_rays(cam, W, H)
    far = 60.0
    sel = np.random.default_rng(0).choice(W * H, min(W * H, 8000), replace=False)
    ends = origin + dirs.reshape(-1, 3)[sel] * far
    res = p.rayTestBatch([origin.tolist()] * len(sel), ends.tolist(), physicsClientId=c)
    ray_body = np.array([r[0] for r in res])
    ray_range = np.array([r[2] for r in res]) * far
    ray_point = np.array([r[3] for r in res])
    seg = out["segmentation"].reshape(-1)[sel]
    assert set(np.unique(seg)) >= set(idx_to_body.values())           # wall, box and floor all in view
    agree = ray_body == seg
    assert agree.mean() > 0.97                                        # only silhouette pixels may differ
    m = agree & (ray_body >= 0)
    rng_img = out["range"].reshape(-1)[sel][m]
    dep_img = out["depth"].reshape(-1)[sel][m]
    exp_depth = (ray_point[m] - origin) @ axis                        # planar depth along the optical axis
    tol_r = np.maximum(0.01 * ray_range[m], 0.02)
    assert np.all(np.abs(rng_img - ray_range[m]) <= tol_r)
    assert np.all(np.abs(dep_img - exp_depth) <= np.maximum(0.01 * exp_depth, 0.02))
    assert np.all(out["range"] >= out["depth"] - 1e-6)
    assert out["rgb"].shape == (H, W, 3) and out["rgb"].dtype == np.uint8


# Published coefficients, typed here from the papers (not read from conf/water/): per channel R 600, G 525,
# B 475 nm. coastal_1C: Solonenko & Mobley 2015, Appl. Opt. 54:5392, tabulated a, b, K_d of type 1C.
A_1C, B_1C, KD_1C = np.array([0.236, 0.068, 0.077]), np.array([0.314, 0.395, 0.469]), np.array([0.317, 0.121, 0.139])
S_B = 0.31             # the veiling-light scale of uwrl/sim/optics.py (a stated estimate, not a measurement)


def _srgb_decode(v):   # IEC 61966-2-1
    v = np.asarray(v, np.float64)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def _srgb_encode(v):
    v = np.clip(np.asarray(v, np.float64), 0.0, 1.0)
    return np.where(v <= 0.0031308, 12.92 * v, 1.055 * v ** (1 / 2.4) - 0.055)


def _render(world, water, W=84, H=84, **optics):
    c, _ = world
    cam = Camera(CameraConfig(width=W, height=H, hfov_deg=80.0, mount_position=MOUNT))
    q = _quat_from_R(_rot_zyx(0.0, PITCH, YAW))
    out = cam.render(c, CAM_POS, q)
    uw = underwater(out["rgb"], out["range"], water, OpticsConfig(**optics), np.random.default_rng(0), hit=out["hit"],
                    camera_depth=cam.center_depth(CAM_POS, q), ray_down=cam.ray_down(q))
    return out, uw


def test_pixel_matches_hand_computed_revised_model(world):
    """I = J e^(-K_d z_p) e^(-c r) + B_inf (1 - e^(-c r)), B_inf = s_B (b/c) e^(-K_d z_cam), in linear light,
    with the scene point's depth z_p from this test's own ray geometry and S&M's coefficients of type 1C."""
    W = H = 84
    out, uw = _render(world, "coastal_1C", W, H)
    cam = Camera(CameraConfig(width=W, height=H, hfov_deg=80.0, mount_position=MOUNT))
    origin, dirs, _ = _expected_rays(cam, W, H)
    z_cam = -origin[2]                                                # PyBullet z up -> NED depth
    c = A_1C + B_1C
    B_inf = S_B * B_1C / c * np.exp(-KD_1C * z_cam)
    for v, u in [(42, 42), (30, 60), (70, 10), (80, 40)]:
        assert out["hit"][v, u]
        r = float(out["range"][v, u])
        z_p = z_cam + r * -dirs[v, u, 2]
        J = _srgb_decode(out["rgb"][v, u] / 255.0)
        t = np.exp(-c * r)
        expect = _srgb_encode(J * np.exp(-KD_1C * z_p) * t + B_inf * (1 - t))
        assert np.all(np.abs(uw["image"][v, u] - expect) <= 0.6 / 255), (v, u)   # uint8 rounding
        assert uw["transmission"][v, u] == pytest.approx(math.exp(-c[1] * r), rel=1e-5)
        np.testing.assert_allclose(uw["transmission_backscatter_rgb"][v, u], t, rtol=1e-5)


def test_empty_and_far_pixels_tend_to_the_veiling_light(world):
    out, uw = _render(world, "coastal_1C", W=416, H=128)
    z_cam = CAM_POS[2] + _rot_zyx(0.0, PITCH, YAW)[2] @ np.array(MOUNT)
    B = _srgb_encode(S_B * B_1C / (A_1C + B_1C) * np.exp(-KD_1C * z_cam))
    assert (~out["hit"]).any()                                        # some rays see open water
    assert np.all(np.abs(uw["image"][~out["hit"]] - B) <= 0.6 / 255)
    assert np.all(uw["transmission_rgb"][~out["hit"]] == 0) and np.all(uw["transmission_backscatter_rgb"][~out["hit"]] == 0)
    far = out["hit"] & (out["range"] > 7.0)                           # the wall, 8+ m away
    near = out["hit"] & (out["range"] < 4.0)
    err = lambda m: np.abs(uw["image"][m] - B).mean()                 # noqa: E731
    assert far.sum() > 50 and near.sum() > 50
    assert err(far) < 0.3 * err(near) and err(far) < 0.05


def test_transmission_in_unit_interval_and_decreasing_with_range(world):
    out, uw = _render(world, "coastal_1C", W=416, H=128)
    t, r = uw["transmission"], out["range"]
    assert t.dtype == np.float32 and np.all((t >= 0) & (t <= 1))
    h = out["hit"]
    order = np.argsort(r[h], kind="stable")
    assert np.all(np.diff(t[h][order]) <= 1e-7) and t[h].max() - t[h].min() > 0.2
    assert np.array_equal(t, uw["transmission_rgb"][..., 1])          # reference channel = green by default
    _, uw_r = _render(world, "coastal_1C", W=416, H=128, reference_channel="r")
    assert np.array_equal(uw_r["transmission"], uw["transmission_rgb"][..., 0])
    _, uw_i = _render(world, "jerlov_I", W=416, H=128)
    tr = uw_i["transmission_rgb"][h]
    assert np.all(tr[:, 0] <= tr[:, 1] + 1e-7) and np.all(tr[:, 1] <= tr[:, 2] + 1e-7)   # clear ocean: red first


def test_water_presets_load_and_unknown_is_one_line():
    names = available_waters()
    assert {"jerlov_I", "jerlov_III", "coastal_1C", "coastal_5C", "turbid_harbour"} <= set(names)
    w = load_water("coastal_1C")
    assert np.allclose(w.a, A_1C) and np.allclose(w.b, B_1C) and np.allclose(w.K_d, KD_1C)
    assert tuple(w.wavelengths_nm) == (600, 525, 475) and w.jerlov_type == "1C"
    assert np.allclose(w.beta_D, A_1C + B_1C) and np.allclose(w.beta_B, A_1C + B_1C)
    assert 1.5 < 1.0 / w.c[1] < 3.0            # issue 17: coastal 1C green ~2 m attenuation length, not 7.7 m
    for n in names:
        w = load_water(n)
        assert np.all(w.a <= w.K_d + 1e-12), n  # radiative transfer: K_d >= a (K_d ~ (a + b_b) / mu_d)
        assert np.all((w.veiling_light >= 0) & (w.veiling_light <= 1)) and w.source
    with pytest.raises(ValueError) as e:
        load_water("jerlov_XI")
    assert "\n" not in str(e.value) and "coastal_5C" in str(e.value)
    with pytest.raises(ValueError, match="old model"):
        load_water({"name": "x", "beta": [0.1, 0.1, 0.1], "veiling_light": [0.2, 0.2, 0.2]})


def test_optional_effects_off_by_default_and_seeded():
    rng = np.random.default_rng(1)
    rgb = rng.integers(0, 256, (40, 60, 3), dtype=np.uint8)
    rng_m = np.full((40, 60), 3.0, np.float32)
    plain = underwater(rgb, rng_m, "coastal_1C")["image"]             # at the surface: no dimming
    c = A_1C + B_1C
    t = np.exp(-c * 3.0)
    expect = _srgb_encode(_srgb_decode(rgb / 255.0) * t + S_B * B_1C / c * (1 - t))
    assert np.all(np.abs(plain - expect) <= 0.6 / 255)
    snow = dict(marine_snow=30)
    a = underwater(rgb, rng_m, "coastal_1C", snow, np.random.default_rng(5))["image"]
    b = underwater(rgb, rng_m, "coastal_1C", snow, np.random.default_rng(5))["image"]
    d = underwater(rgb, rng_m, "coastal_1C", snow, np.random.default_rng(6))["image"]
    assert np.array_equal(a, b) and not np.array_equal(a, d) and np.all(a >= plain - 1e-6)
    noisy = underwater(rgb, rng_m, "coastal_1C", dict(noise_std=0.02), np.random.default_rng(0))["image"]
    inner = (plain > 0.1) & (plain < 0.9)
    assert np.std((noisy - plain)[inner]) == pytest.approx(0.02, rel=0.1)
    near = np.full((40, 60), 0.5, np.float32)
    sharp = underwater(rgb, near, "coastal_1C")["image"]
    blurred = underwater(rgb, near, "coastal_1C", dict(forward_scatter=2.0, blur_sigma_px=1.5))["image"]
    lap = lambda x: np.abs(np.diff(x, 2, axis=1)).mean()              # noqa: E731
    assert lap(blurred) < 0.7 * lap(sharp)
    at_zero = underwater(rgb, np.zeros((40, 60), np.float32), "coastal_1C", dict(forward_scatter=0.5))["image"]
    assert np.allclose(at_zero, rgb / 255.0, atol=1e-6)               # r = 0, at the surface: the render itself
    with pytest.raises(ValueError):
        underwater(rgb, rng_m, "coastal_1C", snow)                    # needs a seeded rng


def test_imager_and_view_list_equal_the_reference_functions():
    """UnderwaterImager (channel-first, reused buffers) == to_uint8(underwater(...)) bit for bit, and
    Camera.view_list == view_matrix as PyBullet's column-major list."""
    from uwrl.sim.optics import UnderwaterImager, to_uint8

    rng = np.random.default_rng(3)
    rgba = rng.integers(0, 256, (33, 65, 4), dtype=np.uint8)
    rng_m = rng.uniform(0.05, 40.0, (33, 65)).astype(np.float32)
    hit = rng.random((33, 65)) < 0.8
    down = rng.uniform(-1.0, 1.0, (33, 65)).astype(np.float32)
    for water in ("jerlov_I", "turbid_harbour", "none"):
        for optics in ({}, {"irradiance": "camera"}, {"irradiance": "none", "depth_offset": 3.0}):
            ref = to_uint8(underwater(rgba[..., :3], rng_m, water, optics, hit=hit, camera_depth=2.0, ray_down=down)["image"])
            out = np.empty((3, 33, 65), np.uint8)
            UnderwaterImager(water, optics, 33, 65)(rgba.transpose(2, 0, 1)[:3], rng_m, out, hit=hit, camera_depth=2.0,
                                                    ray_down=down)
            assert np.array_equal(out, ref.transpose(2, 0, 1)), (water, optics)
    for optics in ({"forward_scatter": 0.3, "blur_sigma_px": 1.5, "noise_std": 0.02, "marine_snow": 40},
                   {"forward_scatter": 0.2, "blur_sigma_px": 2.5, "depth_offset": 8.0}, {"noise_std": 0.01, "marine_snow": 5}):
        ref = to_uint8(underwater(rgba[..., :3], rng_m, "coastal_3C", optics, np.random.default_rng(9), hit=hit,
                                  camera_depth=2.0, ray_down=down)["image"])       # blur, snow, noise: their own path
        out = np.empty((3, 33, 65), np.uint8)
        UnderwaterImager("coastal_3C", optics, 33, 65)(rgba.transpose(2, 0, 1)[:3], rng_m, out, hit=hit,
                                                       rng=np.random.default_rng(9), camera_depth=2.0, ray_down=down)
        assert np.array_equal(out, ref.transpose(2, 0, 1)), optics
    cam = Camera(CameraConfig(mount_position=MOUNT, mount_rpy=(0.1, -0.2, 0.3)))
    for _ in range(20):
        q = rng.standard_normal(4)
        pos = 5 * rng.standard_normal(3)
        np.testing.assert_allclose(cam.view_list(pos, q), cam.view_matrix(pos, q / np.linalg.norm(q)).T.ravel(),
                                   atol=1e-12)
        p_c, R = cam.pose(pos, q / np.linalg.norm(q))                  # the water model's camera depth and ray tilt
        assert cam.center_depth(pos, q) == pytest.approx(p_c[2], abs=1e-12)
        d = cam.rays @ R.T
        np.testing.assert_allclose(cam.ray_down(q), d[..., 2] / np.linalg.norm(d, axis=-1), atol=1e-6)
