"""The raycast renderer on the quadrotor's scenes (forest, indoor corridor) against PyBullet's own depth and
segmentation, and ``sim=quadrotor sim.renderer=raycast`` in the quad_obstacle task."""
import math

import numpy as np
import pybullet as p
import pytest

from test_raycast import EDGE_FREE_MEDIAN_M, EDGE_FREE_SHARE, EDGE_FREE_WITHIN_M, ID_SHARE, _edges
from test_raycast_torch import _assert_matches_reference
from uwrl.envs.quad_flight import QuadFlightBatch, QuadObstacleSettings, QuadWaypointSettings
from uwrl.sim.camera import Camera
from uwrl.sim.frames import euler_to_quat
from uwrl.sim.quad_scenes import QuadScene, QuadSceneConfig, build_quad_scene, generate_quad_scene, quad_body_ids
from uwrl.sim.quadrotor import QuadrotorConfig, QuadrotorSim, camera_config
from uwrl.sim.raycast import RaycastGeometry, RaycastRenderer, _invert
from uwrl.splits import split_seed

KINDS = ("forest", "indoor")
TILT = math.radians(35.0)      # roll and pitch up to the controller's tilt limit (issue 16 §2: <= 35 deg)
CLEARANCE = 0.3                # m from the camera to any solid: closer than the drone flies past a trunk


@pytest.fixture(scope="module")
def client():
    c = p.connect(p.DIRECT)
    yield c
    p.disconnect(c)


def _camera(W: int, H: int) -> Camera:
    """The drone's camera (cf2x mount and field of view) at W x H."""
    return Camera(camera_config(QuadrotorConfig(camera={"width": W, "height": H})))


def _flight_poses(geom, scene, rng, n: int, cam: Camera):
    """n drone poses over the flight area in the flight band (0.3 m up to 0.2 m under the quad tasks'
    3 m ceiling of altitude, or the corridor's), any heading, roll and pitch uniform in +-35 deg, with the
    camera at least CLEARANCE from every solid."""
    cfg = scene.config
    top = min(2.8, cfg.height - 0.3) if cfg.kind == "indoor" else 2.8
    out = []
    while len(out) < n:
        pos = np.array([rng.uniform(0.0, cfg.length), rng.uniform(-0.5, 0.5) * cfg.width, -rng.uniform(0.3, top)])
        q = euler_to_quat(np.array([rng.uniform(-TILT, TILT), rng.uniform(-TILT, TILT), rng.uniform(-math.pi, math.pi)]))
        c = cam.pose(pos, q)[0]
        grown = RaycastRenderer._inside(c[None], np.zeros(len(geom.q), np.int64), geom.q, geom.kind,
                                        geom.half + CLEARANCE, geom.axis, geom.zt - CLEARANCE, geom.zb, geom.body,
                                        geom.floor_like, geom.spheres, geom.sphere_body, np.zeros(0, np.int64), 1)
        if grown[0] < 0:
            out.append((pos, q))
    return out


def _compare(client, kind: str, seeds, poses_per_scene: int, W: int, H: int, rng):
    """As test_raycast._compare on quad scenes: per-frame (median |d depth| off edges, share within 5 cm off
    edges, share of equal ids), and every frame's off-edge |d depth| and id agreement."""
    cam = _camera(W, H)
    rr = RaycastRenderer(cam)
    rows, diffs, same = [], [], []
    for seed in seeds:
        scene = generate_quad_scene(QuadSceneConfig(kind=kind), seed)
        p.resetSimulation(physicsClientId=client)
        b2o = build_quad_scene(scene, client)
        geom = RaycastGeometry.from_quad_scene(scene, b2o)
        for pos, q in _flight_poses(geom, scene, rng, poses_per_scene, cam):
            ref = cam.render(client, pos, q)
            out = rr.render_one(geom, pos, q)
            off = ~_edges(ref["segmentation"])
            d = np.abs(out["depth"] - ref["depth"])[off]
            diffs.append(d)
            same.append((out["segmentation"] == ref["segmentation"]).ravel())
            rows.append((float(np.median(d)), float(np.mean(d <= EDGE_FREE_WITHIN_M)),
                         float(np.mean(out["segmentation"] == ref["segmentation"]))))
            h = out["hit"]
            assert np.array_equal(h, out["segmentation"] >= 0)
            assert np.all(out["depth"][~h] == np.float32(cam.far)) and np.all(out["range"][~h] == np.inf)
    return np.array(rows), np.concatenate(diffs), np.concatenate(same)


@pytest.mark.parametrize("kind", KINDS)
def test_quad_depth_and_ids_match_pybullet(client, kind):
    r = _compare(client, kind, seeds=(0, 1), poses_per_scene=2, W=64, H=48, rng=np.random.default_rng(5))[0]
    assert r[:, 0].max() <= EDGE_FREE_MEDIAN_M, r
    assert r[:, 1].min() >= EDGE_FREE_SHARE, r
    assert r[:, 2].min() >= ID_SHARE, r


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
def test_quad_depth_and_ids_match_pybullet_50_scenes(client, kind):
    """50 scenes, one flight pose each, at the drone camera's 128x96: the issue's bounds over all pixels."""
    r, d, same = _compare(client, kind, seeds=range(100, 150), poses_per_scene=1, W=128, H=96,
                          rng=np.random.default_rng(13))
    assert len(r) == 50
    assert np.median(d) <= EDGE_FREE_MEDIAN_M, np.median(d)
    assert np.mean(d <= EDGE_FREE_WITHIN_M) >= EDGE_FREE_SHARE, (np.mean(d <= EDGE_FREE_WITHIN_M), r[:, 1].min())
    assert np.mean(same) >= ID_SHARE, (np.mean(same), r[:, 2].min())
    assert r[:, 1].min() >= 0.98 and r[:, 2].min() >= 0.97, r.min(0)


@pytest.mark.parametrize("texture", [True, False])
def test_quad_body_ids_are_the_ones_build_quad_scene_gives(client, texture):
    for kind in KINDS:
        scene = generate_quad_scene(QuadSceneConfig(kind=kind, texture=texture), 0)
        p.resetSimulation(physicsClientId=client)
        assert _invert(build_quad_scene(scene, client)) == quad_body_ids(scene)


def test_the_floor_mesh_reaches_past_its_box_where_pybullet_draws_it(client):
    """The corridor floor's tiled mesh (whole 2 m tiles from its south-west corner, PyBullet's y = west) ends
    1.6 m west of its 4.4 m box: seen from above, both renderers show its id over the same pixels."""
    scene = generate_quad_scene(QuadSceneConfig(kind="indoor"), 0)
    floor = QuadScene([o for o in scene.obstacles if o.kind == "floor"], scene.config, 0)
    p.resetSimulation(physicsClientId=client)
    g = RaycastGeometry.from_quad_scene(floor, build_quad_scene(floor, client))
    cam = _camera(64, 48)
    pos, q = np.array([5.0, -3.0, -3.0]), euler_to_quat([0.0, -0.5 * math.pi, 0.0])     # above the west edge
    ref, out = cam.render(client, pos, q), RaycastRenderer(cam).render_one(g, pos, q)
    mesh = quad_body_ids(floor)[0][1]
    assert np.mean(ref["segmentation"] == mesh) > 0.3 and np.mean(ref["segmentation"] == -1) > 0.05
    assert np.mean(out["segmentation"] == ref["segmentation"]) >= ID_SHARE
    h = ref["hit"]
    assert np.abs(out["depth"] - ref["depth"])[h].max() < 1e-3


def test_quad_numba_equals_numpy_and_inside_a_solid_is_defined():
    """Batched over both scene kinds, bit for bit over poses anywhere (above the trunks, under the ground, straight up and down, inside a
    trunk, a pillar, a box); a camera inside a solid or under the ground sees that body at near."""
    cam = _camera(48, 32)
    rng = np.random.default_rng(2)
    geoms, pos, quat, inside = [], [], [], []
    for kind in KINDS:
        scene = generate_quad_scene(QuadSceneConfig(kind=kind), 3)
        g = RaycastGeometry.from_quad_scene(scene)
        ids = quad_body_ids(scene)
        n, base = 10, len(geoms)
        P = np.column_stack([rng.uniform(-2, scene.config.length + 2, n), rng.uniform(-0.7, 0.7, n) * scene.config.width,
                             rng.uniform(-14.0, 0.5, n)])
        E = np.column_stack([rng.uniform(-math.pi, math.pi, n), rng.uniform(-0.5 * math.pi, 0.5 * math.pi, n),
                             rng.uniform(-math.pi, math.pi, n)])
        E[:2, 1] = (-0.5 * math.pi, 0.5 * math.pi)
        solids = [i for i, o in enumerate(scene.obstacles) if o.kind in ("trunk", "pillar", "box")][:2]
        ground = next(i for i, o in enumerate(scene.obstacles) if o.kind in ("ground", "floor"))
        for j, i in enumerate(solids):
            P[2 + j] = scene.obstacles[i].position
            inside.append((base + 2 + j, ids[i][0]))
        P[4] = (5.0, 0.0, 0.05)                      # 5 cm under the ground's top
        inside.append((base + 4, ids[ground][0]))
        geoms += [g] * n
        pos.append(P)
        quat.append(euler_to_quat(E))
    pos, quat = np.concatenate(pos), np.concatenate(quat)
    ref = RaycastRenderer(cam, backend="numpy").render(geoms, pos, quat)
    out = RaycastRenderer(cam, backend="numba").render(geoms, pos, quat)
    for k in ("depth", "range", "segmentation", "hit"):
        assert np.array_equal(ref[k], out[k]), (k, np.argwhere(ref[k] != out[k])[:5])
    assert out["hit"].any() and (~out["hit"]).any()
    one = RaycastRenderer(cam, backend="numba")
    for b in (0, 7, 12, 19):                          # batched = one by one
        assert np.array_equal(one.render_one(geoms[b], pos[b], quat[b])["depth"], out["depth"][b]), b
    for b, body in inside:
        assert np.all(out["depth"][b] == np.float32(cam.near)) and np.all(out["segmentation"][b] == body), b


def test_quad_torch_backend_matches_the_numpy_reference():
    cam = _camera(48, 32)
    rng = np.random.default_rng(4)
    geoms, poses = [], []
    for kind in KINDS:
        scene = generate_quad_scene(QuadSceneConfig(kind=kind), 1)
        g = RaycastGeometry.from_quad_scene(scene)
        geoms += [g] * 4
        poses += _flight_poses(g, scene, rng, 4, cam)
    pos, quat = np.stack([a for a, _ in poses]), np.stack([b for _, b in poses])
    ref = RaycastRenderer(cam, backend="numpy").render(geoms, pos, quat)
    _assert_matches_reference(RaycastRenderer(cam, backend="torch", device="cpu").render(geoms, pos, quat), ref, cam)


def test_corridor_ceiling_and_walls_from_inside():
    """Straight up the camera sees the ceiling (a box above it) at its height over the camera, and sideways
    level the side wall at its distance: the ceiling neither hides nor is hidden by what lies below it."""
    scene = generate_quad_scene(QuadSceneConfig(kind="indoor"), 0)
    g = RaycastGeometry.from_quad_scene(scene)
    ids = quad_body_ids(scene)
    cam = _camera(33, 33)                               # an odd size: the centre pixel's ray is the optical axis
    rr = RaycastRenderer(cam)
    ceiling = next(i for i, o in enumerate(scene.obstacles) if o.kind == "ceiling")
    walls = [i for i, o in enumerate(scene.obstacles) if o.kind == "wall" and o.size[0] > o.size[1]]
    pos = np.array([1.0, 0.0, -1.2])                  # before the first obstacle (start_clear 3 m), 1.2 m up
    up = rr.render_one(g, pos, euler_to_quat([0.0, 0.5 * math.pi, 0.0]))
    c = cam.pose(pos, euler_to_quat([0.0, 0.5 * math.pi, 0.0]))[0]
    assert up["depth"][16, 16] == pytest.approx(scene.config.height + c[2], abs=1e-4)   # packed ids cost < 2^-15 of it
    assert up["segmentation"][16, 16] in ids[ceiling]
    east = rr.render_one(g, pos, euler_to_quat([0.0, 0.0, 0.5 * math.pi]))
    c = cam.pose(pos, euler_to_quat([0.0, 0.0, 0.5 * math.pi]))[0]
    assert east["depth"][16, 16] == pytest.approx(0.5 * scene.config.width - c[1], abs=1e-4)
    assert east["segmentation"][16, 16] in ids[walls[1]]


def test_quad_obstacle_env_on_raycast_steps_and_its_depth_is_pybullets(client):
    """The task's min-pooled 64x48 depth from raycast against PyBullet's frame at the same drone state."""
    del client
    sim = {"camera": {"width": 128, "height": 96}, "renderer": "raycast"}
    core = QuadFlightBatch("quad_obstacle", 1, QuadObstacleSettings(), sim=sim, seed=split_seed("test"))
    try:
        obs = core.reset()
        rng = np.random.default_rng(0)
        s = core.sims[0]
        assert s.raycaster is not None and s.raycaster.backend == "numba"
        ph, pw = core._pool
        for step in range(6):
            if step:
                obs = core.step(np.array([[0.6, rng.uniform(-0.3, 0.3), rng.uniform(-0.5, 0.5)]]))[0]
            st = s.state()
            ref = s.camera.render(s.client, st.position[0], st.quat[0])     # PyBullet on the same bodies
            pooled = ref["depth"].reshape(48, ph, 64, pw).min(axis=(1, 3))
            d = np.abs(obs["depth"][0, 0] - pooled)
            assert obs["depth"].shape == (1, 1, 48, 64) and np.isfinite(obs["depth"]).all()
            assert np.median(d) <= EDGE_FREE_MEDIAN_M and np.mean(d <= EDGE_FREE_WITHIN_M) >= 0.98, (step, np.sort(d.ravel())[-10:])
        out = s.render()
        assert "rgb" not in out and out["depth"].shape == (96, 128)
        assert np.array_equal(out["range"] == np.inf, ~out["hit"])
    finally:
        core.close()


def test_raycast_refuses_rgb_and_bad_names_in_one_line():
    with pytest.raises(ValueError, match=r"renderer=raycast.*not the RGB.*fix: task=quad_obstacle.*sim.renderer=pybullet"):
        QuadFlightBatch("quad_waypoint", 1, QuadWaypointSettings(), seed=split_seed("test"),
                        sim={"renderer": "raycast", "scene": {"density": 0.0, "length": 10.0, "texture": False}}).reset()
    with pytest.raises(ValueError, match=r"quadrotor: renderer must be one of pybullet, raycast .*fix: sim.renderer=pybullet"):
        QuadrotorConfig(renderer="opengl")
    with pytest.raises(ValueError, match=r"quadrotor: raycast_backend must be one of .*fix: sim.raycast_backend=auto"):
        QuadrotorConfig(renderer="raycast", raycast_backend="opencl")
    with pytest.raises(ValueError, match=r"quadrotor: raycast_device must be auto, cpu, cuda or cuda:N .*fix: sim.raycast_device=cpu"):
        QuadrotorConfig(renderer="raycast", raycast_device="gpu")
    sim = QuadrotorSim({"renderer": "raycast", "scene": {"density": 0.0, "length": 10.0, "texture": False}})
    try:
        with pytest.raises(ValueError, match=r"renderer=raycast"):
            sim.observe(np.empty((3, 96, 128), np.uint8), None)
    finally:
        sim.close()


def test_a_quad_dataset_on_raycast_is_refused_in_one_line():
    from conftest import compose_cfg
    from uwrl.config import validate

    with pytest.raises(ValueError, match=r"^dataset: sim.renderer=raycast draws no RGB.*\(fix: sim.renderer=pybullet\)$"):
        validate(compose_cfg(["dataset=quad_tiny", "+dataset.sim.renderer=raycast"]))
