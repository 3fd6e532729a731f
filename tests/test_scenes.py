"""Procedural scenes: determinism, depth band, clear start zone, impossible settings, contacts."""
import math

import numpy as np
import pytest

from uwrl.sim.scenes import SceneConfig, generate_scene
from uwrl.splits import split_seed

SEEDS = [split_seed("test", i) for i in range(4)] + [split_seed("train", 7)]


def _dist_to_footprint(o, pt):
    """Horizontal distance from pt (north, east) to the obstacle's true footprint, from its spec."""
    n, e = o.position[0], o.position[1]
    if o.kind == "pillar":
        return math.hypot(pt[0] - n, pt[1] - e) - o.size[0] / 2
    if o.kind == "rock":
        return min(math.hypot(pt[0] - n - dx, pt[1] - e - dy) - r for dx, dy, _, r in o.parts)
    # rectangle lx x ly turned by yaw from north toward east
    dn, de = pt[0] - n, pt[1] - e
    c, s = math.cos(o.yaw), math.sin(o.yaw)
    x, y = c * dn + s * de, -s * dn + c * de
    return math.hypot(max(abs(x) - o.size[0] / 2, 0.0), max(abs(y) - o.size[1] / 2, 0.0))


def test_same_seed_same_scene_different_seed_different():
    cfg = SceneConfig()
    a, b = generate_scene(cfg, 12345), generate_scene(cfg, 12345)
    assert a.obstacles == b.obstacles and len(a) > 10
    c = generate_scene(cfg, 12346)
    assert [o.position for o in c] != [o.position for o in a]


@pytest.mark.parametrize("seed", SEEDS)
def test_obstacles_span_the_depth_band_and_keep_the_start_clear(seed):
    cfg = SceneConfig(z_min=1.0, z_max=6.0, start=(-10.0, 2.0), start_clear_radius=4.0, n_pillars=15)
    scene = generate_scene(cfg, seed)
    kinds = {o.kind for o in scene}
    assert {"pillar", "rock", "box", "wall", "seafloor"} <= kinds
    for o in scene:
        if o.kind == "seafloor":
            assert o.position[2] - o.size[2] / 2 >= 6.0       # the floor is below the band
            continue
        if o.kind == "rock":   # the spheres cover the band with no vertical gap
            tops = sorted(o.parts, key=lambda q: q[2])
            assert o.position[2] + tops[0][2] - tops[0][3] <= 1.0
            assert o.position[2] + tops[-1][2] + tops[-1][3] >= 6.0
            for (x0, y0, z0, r0), (x1, y1, z1, r1) in zip(tops, tops[1:]):
                assert math.dist((x0, y0, z0), (x1, y1, z1)) < r0 + r1
        else:
            assert o.position[2] - o.size[2] / 2 <= 1.0 and o.position[2] + o.size[2] / 2 >= 6.0
        assert _dist_to_footprint(o, (-10.0, 2.0)) >= 4.0 - 1e-9, (o.kind, o.position)


def test_obstacles_do_not_overlap():
    scene = generate_scene(SceneConfig(min_gap=0.8, n_walls=0, n_boxes=0, n_rocks=0, n_pillars=40), 3)
    pil = [o for o in scene if o.kind == "pillar"]
    for i, a in enumerate(pil):
        for b in pil[i + 1:]:
            gap = math.dist(a.position[:2], b.position[:2]) - a.size[0] / 2 - b.size[0] / 2
            assert gap >= 0.8 - 1e-9


def test_segment_distances_match_hand_geometry():
    from uwrl.sim.scenes import _seg_segs_dists
    a0, a1 = np.array([0.0, 0.0]), np.array([4.0, 0.0])
    b0 = np.array([[1.0, 3.0], [2.0, -1.0], [6.0, 4.0], [-3.0, 0.0], [2.0, 2.0]])
    b1 = np.array([[3.0, 3.0], [2.0, 1.0], [6.0, 4.0], [-1.0, 0.0], [5.0, 1.0]])
    # parallel 3 above; crossing; a point (6, 4) from the end (4, 0); collinear 1 short; slanted:
    # (4, 0) to the line through (2, 2) along (3, -1): |(2, -2) x (3, -1)| / sqrt(10) = 4 / sqrt(10)
    want = [3.0, 0.0, math.hypot(2.0, 4.0), 1.0, 4.0 / math.sqrt(10.0)]
    np.testing.assert_allclose(_seg_segs_dists(a0, a1, b0, b1), want, rtol=0, atol=1e-12)


def test_no_two_footprints_overlap_in_a_dense_mixed_field():
    from uwrl.sim.scenes import footprint
    cfg = SceneConfig(length=30, width=30, density=10.0, min_gap=1.0)
    scene = generate_scene(cfg, 11)
    caps = [footprint(o) for o in scene if o.kind != "seafloor"]
    # sample each capsule's axis densely: point-to-point distances bound the segment distance from above
    pts = [np.linspace(a, b, 200) for a, b, _ in caps]
    for i in range(len(caps)):
        for j in range(i + 1, len(caps)):
            d = np.min(np.linalg.norm(pts[i][:, None] - pts[j][None], axis=-1))
            assert d >= caps[i][2] + caps[j][2] + 1.0 - 0.05, (i, j, d)


def test_density_sets_the_count():
    scene = generate_scene(SceneConfig(length=20, width=20, density=5.0, n_walls=0), 0)
    assert len([o for o in scene if o.kind in ("pillar", "rock", "box")]) == 20   # 5 per 100 m^2 on 400 m^2


@pytest.mark.parametrize("kw, knob", [({"density": 60.0}, "density"), ({"n_pillars": 400}, "n_pillars")])
def test_impossible_scene_is_a_one_line_error_naming_the_setting(kw, knob):
    with pytest.raises(ValueError) as e:
        generate_scene(SceneConfig(length=20, width=20, max_tries=50, **kw), 1)
    msg = str(e.value)
    assert "\n" not in msg and knob in msg


def test_collisions_report_the_obstacle_touched():
    from uwrl.sim.underwater import UnderwaterConfig, UnderwaterSim

    cfg = SceneConfig(n_pillars=8, n_rocks=2, n_boxes=2, n_walls=1)
    with UnderwaterSim(UnderwaterConfig(scene=cfg, seed=split_seed("val", 3))) as sim:
        assert sim.collisions() == []
        k = sim.scene.indices("pillar")[3]
        o = sim.scene[k]
        half_len = sim.hull_size[0] / 2      # vehicle heading north, pillar dead ahead
        for gap, expect in ((0.05, []), (-0.005, [k])):
            sim.set_state([o.position[0] - o.size[0] / 2 - half_len - gap, o.position[1], cfg.band_center, 0, 0, 0])
            assert sim.collisions() == expect


def test_noise_texture_is_seamless_deterministic_and_of_the_stated_mean():
    import numpy as np

    from uwrl.sim.textures import MEAN, noise_texture

    t = noise_texture(3, 128).astype(np.float64)
    assert np.array_equal(t, noise_texture(3, 128)) and not np.array_equal(t, noise_texture(4, 128))
    assert abs(t.mean() / 255 - MEAN) < 0.03 and t.std() / 255 > 0.1
    inner = np.abs(np.diff(t, axis=1)).mean()          # neighbouring columns inside the tile
    seam = np.abs(t[:, 0] - t[:, -1]).mean()             # last column against the next tile's first
    assert seam < 2.0 * inner


def test_textures_change_appearance_only():
    """Same scene with and without textures: identical geometry (depth within what the floor mesh's 1 mm lift makes,
    the same hit mask), the same mean colour within a few grey levels, and much more fine detail."""
    import numpy as np

    from uwrl.sim.underwater import UnderwaterConfig, UnderwaterSim

    cam = {"width": 160, "height": 64, "hfov_deg": 80.0, "far": 30.0}
    out = {}
    for tex in (False, True):
        cfg = SceneConfig(n_pillars=6, n_rocks=2, n_boxes=2, n_walls=1, texture=tex)
        with UnderwaterSim(UnderwaterConfig(scene=cfg, camera=cam, seed=split_seed("test", 1))) as sim:
            sim.set_state([-5.0, 0.0, 3.5, 0.0, 0.2, 0.0])       # pitched down a little: floor in view
            out[tex] = sim.render()
    a, b = out[False], out[True]
    assert np.array_equal(a["hit"], b["hit"]) and a["hit"].mean() > 0.3
    # the floor mesh lies 1 mm above the box: along a grazing ray that is ~1 mm x range / height
    assert np.allclose(a["depth"][a["hit"]], b["depth"][b["hit"]], rtol=1e-3, atol=2e-3)
    hit = a["hit"]
    ca, cb = a["rgb"][hit].astype(float), b["rgb"][hit].astype(float)
    assert abs(ca.mean() - cb.mean()) < 12.0

    def detail(img):
        g = img.astype(float).mean(-1)
        return np.abs(np.diff(g, axis=1))[hit[:, 1:] & hit[:, :-1]].mean()
    assert detail(b["rgb"]) > 3.0 * detail(a["rgb"])
