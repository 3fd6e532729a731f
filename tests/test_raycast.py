"""The raycast renderer (uwrl.sim.raycast) against PyBullet's own TinyRenderer depth and segmentation."""
import math

import numpy as np
import pybullet as p
import pytest

from uwrl.sim.camera import Camera, CameraConfig
from uwrl.sim.frames import euler_to_quat
from uwrl.sim.optics import transmission
from uwrl.sim.raycast import RaycastGeometry, RaycastRenderer, pybullet_body_ids, resolve_backend
from uwrl.sim.scenes import SceneConfig, build_in_pybullet, generate_scene
from uwrl.sim.underwater import UnderwaterConfig, UnderwaterSim

FIELD = dict(length=16.0, width=16.0, start_clear_radius=1.5)
SCENE_TYPES = {   # every obstacle kind the generator makes, alone and mixed, enclosed, textured
    "field": dict(FIELD, density=10.0),
    "pillars": dict(FIELD, n_pillars=14, n_rocks=0, n_boxes=0, n_walls=0),
    "boxes": dict(FIELD, n_pillars=0, n_rocks=0, n_boxes=10, n_walls=0),
    "walls_enclosed": dict(FIELD, n_pillars=0, n_rocks=0, n_boxes=0, n_walls=4, enclose=True),
    "rocks": dict(FIELD, n_pillars=0, n_rocks=8, n_boxes=0, n_walls=0),
    "textured": dict(FIELD, n_pillars=6, n_rocks=3, n_boxes=3, n_walls=1, texture=True),
}
EDGE_FREE_MEDIAN_M = 0.01      # the bounds: median |d depth| <= 1 cm, >= 99.5 % within 5 cm,
EDGE_FREE_WITHIN_M = 0.05      # ids equal on >= 99 % of the pixels
EDGE_FREE_SHARE = 0.995
ID_SHARE = 0.99


@pytest.fixture(scope="module")
def client():
    c = p.connect(p.DIRECT)
    yield c
    p.disconnect(c)


def _free_poses(geom, cfg: SceneConfig, rng, n: int, cam: Camera):
    """n random vehicle poses in the field, in the depth band, heading anywhere, pitched and rolled up to
    ~0.35 rad, whose camera is at least 1 m from every solid: nearer, TinyRenderer drops faces that reach
    behind the camera (a pillar 0.6 m away vanishes from its image)."""
    out = []
    while len(out) < n:
        pos = np.array([rng.uniform(-0.4, 0.4) * cfg.length, rng.uniform(-0.4, 0.4) * cfg.width,
                        rng.uniform(cfg.z_min, cfg.z_max)])
        eul = np.array([rng.normal(0.0, 0.15), rng.normal(0.0, 0.15), rng.uniform(-math.pi, math.pi)])
        q = euler_to_quat(eul)
        c = cam.pose(pos, q)[0]
        grown = RaycastRenderer._inside(c[None], np.zeros(len(geom.q), np.int64), geom.q, geom.kind, geom.half + 1.0,
                                        geom.axis, geom.zt - 1.0, geom.zb, geom.body, geom.floor_like,
                                        geom.spheres + [0, 0, 0, 1.0], geom.sphere_body,
                                        np.zeros(len(geom.spheres), np.int64), 1)
        if grown[0] < 0:   # the camera is not within 1 m of a solid
            out.append((pos, q))
    return out


def _edges(seg: np.ndarray) -> np.ndarray:
    """Pixels within 1 px (8-neighbourhood) of a change of id."""
    pad = np.pad(seg, 1, mode="edge")
    H, W = seg.shape
    e = np.zeros_like(seg, bool)
    for dv in (-1, 0, 1):
        for du in (-1, 0, 1):
            e |= pad[1 + dv:1 + dv + H, 1 + du:1 + du + W] != seg
    return e


def _compare(client, kind: str, seeds, poses_per_scene: int, W: int, H: int, rng, backend: str = "auto"):
    """Per frame: (median |d depth| off edges, share within 5 cm off edges, share of equal ids); and over all
    frames: the off-edge |d depth| and the id agreement of every pixel."""
    cam = Camera(CameraConfig(width=W, height=H))
    rr = RaycastRenderer(cam, backend=backend)
    cfg = SceneConfig(**SCENE_TYPES[kind])
    rows, diffs, same = [], [], []
    for seed in seeds:
        scene = generate_scene(cfg, seed)
        p.resetSimulation(physicsClientId=client)
        b2o = build_in_pybullet(scene, client)
        geom = RaycastGeometry.from_scene(scene, b2o)
        for pos, q in _free_poses(geom, cfg, rng, poses_per_scene, cam):
            ref = cam.render(client, pos, q)
            out = rr.render_one(geom, pos, q)
            off = ~_edges(ref["segmentation"])
            d = np.abs(out["depth"] - ref["depth"])[off]
            diffs.append(d)
            same.append((out["segmentation"] == ref["segmentation"]).ravel())
            rows.append((float(np.median(d)), float(np.mean(d <= EDGE_FREE_WITHIN_M)),
                         float(np.mean(out["segmentation"] == ref["segmentation"]))))
            h = out["hit"]
            np.testing.assert_allclose(out["range"][h], (out["depth"] * cam.ray_norm)[h], rtol=1e-6)
            assert np.array_equal(h, out["segmentation"] >= 0)
            assert np.all(out["depth"][~h] == np.float32(cam.far)) and np.all(out["range"][~h] == np.inf)
            assert np.array_equal(ref["range"] == np.inf, ~ref["hit"])          # the camera's: the same sentinel
    return np.array(rows), np.concatenate(diffs), np.concatenate(same)


@pytest.mark.parametrize("kind", sorted(SCENE_TYPES))
def test_depth_and_ids_match_pybullet(client, kind):
    r = _compare(client, kind, seeds=(0, 1), poses_per_scene=2, W=96, H=48, rng=np.random.default_rng(7))[0]
    assert r[:, 0].max() <= EDGE_FREE_MEDIAN_M, r
    assert r[:, 1].min() >= EDGE_FREE_SHARE, r
    assert r[:, 2].min() >= ID_SHARE, r


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["auto", "torch"])
@pytest.mark.parametrize("kind", sorted(SCENE_TYPES))
def test_depth_and_ids_match_pybullet_50_scenes(client, kind, backend):
    """Over the pixels of 50 frames at 416x128 (single frames dip to ~99.1 % within 5 cm: TinyRenderer's
    large triangles near the camera, e.g. a pillar 1.5 m away, come out a few cm off its own geometry)."""
    r, d, same = _compare(client, kind, seeds=range(100, 150), poses_per_scene=1, W=416, H=128,
                          rng=np.random.default_rng(11), backend=backend)
    assert len(r) == 50
    assert np.median(d) <= EDGE_FREE_MEDIAN_M, np.median(d)
    assert np.mean(d <= EDGE_FREE_WITHIN_M) >= EDGE_FREE_SHARE, (np.mean(d <= EDGE_FREE_WITHIN_M), r[:, 1].min())
    assert np.mean(same) >= ID_SHARE, (np.mean(same), r[:, 2].min())
    assert r[:, 1].min() >= 0.98 and r[:, 2].min() >= 0.97, r.min(0)


@pytest.mark.parametrize("backend", ["numpy", "numba", "torch"])
def test_batched_equals_one_by_one(backend):
    cam = Camera(CameraConfig(width=80, height=40))
    rng = np.random.default_rng(3)
    geoms, poses = [], []
    for i, kind in enumerate(sorted(SCENE_TYPES)):
        cfg = SceneConfig(**SCENE_TYPES[kind])
        g = RaycastGeometry.from_scene(generate_scene(cfg, i))
        geoms.append(g)
        poses.append(_free_poses(g, cfg, rng, 1, cam)[0])
    pos, q = np.stack([a for a, _ in poses]), np.stack([b for _, b in poses])
    for chunk in (1,) if backend == "torch" else (1, 3, 8):           # torch: no camera chunks
        batch = RaycastRenderer(cam, chunk=chunk, backend=backend).render(geoms, pos, q)
        for b in range(len(geoms)):
            one = RaycastRenderer(cam, backend=backend).render_one(geoms[b], pos[b], q[b])
            for k in ("depth", "range", "segmentation", "hit"):
                assert np.array_equal(batch[k][b], one[k]), (chunk, b, k)


@pytest.mark.parametrize("backend", ["numpy", "numba", "torch"])
def test_camera_inside_an_obstacle_or_below_the_floor_sees_that_solid_at_near(backend):
    cfg = SceneConfig(**SCENE_TYPES["field"])
    scene = generate_scene(cfg, 0)
    g = RaycastGeometry.from_scene(scene)
    ids = pybullet_body_ids(scene)
    cam = Camera(CameraConfig(width=32, height=16))
    rr = RaycastRenderer(cam, backend=backend)
    pillar = next(i for i, o in enumerate(scene.obstacles) if o.kind == "pillar")
    floor = next(i for i, o in enumerate(scene.obstacles) if o.kind == "seafloor")
    rock = next(i for i, o in enumerate(scene.obstacles) if o.kind == "rock")
    sphere = scene.obstacles[rock].parts[len(scene.obstacles[rock].parts) // 2]
    level = euler_to_quat(np.zeros(3))
    cases = [(np.array(scene.obstacles[pillar].position), ids[pillar][0]),
             (np.array([0.0, 0.0, cfg.floor_depth + 0.05]), ids[floor][0]),     # under the seafloor's top
             (np.array(scene.obstacles[rock].position) + np.array(sphere[:3]), None)]
    for pos, body in cases:
        out = rr.render_one(g, pos, level)
        assert np.all(out["depth"] == np.float32(cam.near)) and out["hit"].all()
        seg = np.unique(out["segmentation"])
        assert seg.size == 1 and (seg[0] == body if body is not None else seg[0] in ids[rock])
    # 0.5 m above the floor, nose 1.2 rad down: the floor everywhere, row v at 0.5 / (sin 1.2 + cos 1.2 y_v)
    out = rr.render_one(g, np.array([0.0, 0.0, cfg.floor_depth - 0.5]), euler_to_quat([0.0, -1.2, 0.0]))
    assert out["hit"].all() and np.all(out["segmentation"] == ids[floor][0])
    y = (np.arange(16) - 7.5) / cam.fy
    np.testing.assert_allclose(out["depth"][:, 16], 0.5 / (math.sin(1.2) + math.cos(1.2) * y), rtol=1e-4)


def _any_poses(scene, cfg: SceneConfig, rng, n: int):
    """n vehicle poses anywhere: in the field and beyond it, from above the obstacles to below the
    seafloor's top, any heading, pitch and roll (straight down and straight up among them), and inside
    solids (a pillar's, a box's and a rock sphere's centre when the scene has them)."""
    pos = np.column_stack([rng.uniform(-0.7, 0.7, n) * cfg.length, rng.uniform(-0.7, 0.7, n) * cfg.width,
                           rng.uniform(cfg.z_min - 2.0, cfg.floor_depth + 0.5, n)])
    eul = np.column_stack([rng.uniform(-math.pi, math.pi, n), rng.uniform(-0.5 * math.pi, 0.5 * math.pi, n),
                           rng.uniform(-math.pi, math.pi, n)])
    eul[:2, 1] = (-0.5 * math.pi, 0.5 * math.pi)                      # optical axis straight down, straight up
    eul[2:6] = 0.0
    pos[2] = (0.0, 0.0, cfg.floor_depth + 0.3)                          # under the seafloor's top
    for i, kind in enumerate(("pillar", "box", "rock"), start=3):       # level, at a solid's centre
        o = next((o for o in scene.obstacles if o.kind == kind), None)
        if o is not None:
            pos[i] = np.array(o.position) + (np.array(o.parts[len(o.parts) // 2][:3]) if kind == "rock" else 0.0)
    return pos, euler_to_quat(eul)


@pytest.mark.parametrize("kind", sorted(SCENE_TYPES))
def test_numba_backend_equals_numpy_bit_for_bit(kind):
    """The compiled kernel reproduces the NumPy trace's floating-point operations in order: every depth,
    range, id and hit bit equal, batched over scenes and poses anywhere (inside solids, under the floor)."""
    cam = Camera(CameraConfig(width=96, height=40))
    cfg = SceneConfig(**SCENE_TYPES[kind])
    rng = np.random.default_rng(sorted(SCENE_TYPES).index(kind))
    scenes = [generate_scene(cfg, s) for s in range(3)]
    geoms, pos, quat = [], [], []
    for sc in scenes:
        g = RaycastGeometry.from_scene(sc)
        p_, q_ = _any_poses(sc, cfg, rng, 8)
        geoms += [g] * len(p_)
        pos.append(p_)
        quat.append(q_)
    pos, quat = np.concatenate(pos), np.concatenate(quat)
    ref = RaycastRenderer(cam, backend="numpy").render(geoms, pos, quat)
    out = RaycastRenderer(cam, backend="numba").render(geoms, pos, quat)
    for k in ("depth", "range", "segmentation", "hit"):
        assert ref[k].dtype == out[k].dtype and np.array_equal(ref[k], out[k]), (kind, k, np.argwhere(ref[k] != out[k])[:5])
    assert out["hit"].any() and (~out["hit"]).any()                   # both kinds of pixel are compared
    inside = np.all(out["depth"].reshape(len(pos), -1) == np.float32(cam.near), axis=1).reshape(len(scenes), -1)
    assert inside[:, 2].all()                                         # under the floor: the floor box at near
    if any(o.kind == "pillar" for o in scenes[0].obstacles):
        assert inside[0, 3]                                           # inside a pillar


def test_backend_names_and_the_fallback_without_numba(monkeypatch):
    assert resolve_backend("auto") == "numba" and resolve_backend("numpy") == "numpy"
    assert resolve_backend("torch") == "torch" and resolve_backend("numpy", "cuda") == "numpy"
    with pytest.raises(ValueError, match=r"backend must be one of auto, numba, numpy, torch .*fix: sim.raycast_backend=auto"):
        resolve_backend("cuda")
    monkeypatch.setitem(__import__("sys").modules, "numba", None)      # numba not importable
    assert resolve_backend("auto") == "numpy"
    with pytest.raises(ValueError, match=r"needs the numba package.*sim.raycast_backend=numpy"):
        resolve_backend("numba")


def test_sim_renderer_raycast_render_and_observe(client):
    del client
    sim_cfg = {"camera": {"width": 96, "height": 48}, "scene": SCENE_TYPES["field"], "renderer": "raycast"}
    sim = UnderwaterSim(sim_cfg)
    try:
        sim.reset(seed=0, eta=[0.0, 0.0, 2.5, 0.02, -0.03, 0.4])
        assert sim.raycaster.backend == "numba"                         # sim.raycast_backend=auto with numba present
        out = sim.render()
        assert "rgb" not in out and "underwater" not in out
        ref = sim.camera.render(sim.client, sim.position, sim.quat)     # PyBullet on the same bodies
        off = ~_edges(ref["segmentation"])
        assert np.median(np.abs(out["depth"] - ref["depth"])[off]) <= EDGE_FREE_MEDIAN_M
        assert np.mean(out["segmentation"] == ref["segmentation"]) >= ID_SHARE
        t_ref = transmission(ref["range"], sim.water.beta)[..., 1]
        assert np.median(np.abs(out["transmission"] - t_ref)[off]) < 1e-3
        assert np.all(out["transmission"][~out["hit"]] == 0.0) and np.all(out["range"][~out["hit"]] == np.inf)
        assert np.all(out["transmission_backscatter_rgb"][~out["hit"]] == 0.0)
        depth = np.empty((48, 96), np.float32)
        sim.observe(None, depth)
        assert np.array_equal(depth, out["depth"])
        with pytest.raises(ValueError, match=r"renderer=raycast.*fix: task.observation=depth"):
            sim.observe(np.empty((3, 48, 96), np.uint8), None)
    finally:
        sim.close()


def test_unknown_renderer_is_a_one_line_error():
    with pytest.raises(ValueError, match=r"renderer must be one of pybullet, raycast .*fix: sim.renderer=pybullet"):
        UnderwaterConfig(renderer="opengl")
    with pytest.raises(ValueError, match=r"raycast_backend must be one of auto, numba, numpy, torch .*fix: sim.raycast_backend=auto"):
        UnderwaterConfig(renderer="raycast", raycast_backend="cuda")
