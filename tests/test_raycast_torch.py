"""The raycast renderer's torch backend (uwrl.sim.raycast_torch) against the NumPy reference, on the CPU and,
where there is one, on a GPU; the backend's selection from the run's device."""
import numpy as np
import pytest
import torch

from tests.test_raycast import SCENE_TYPES, _any_poses
from uwrl.sim.camera import Camera, CameraConfig
from uwrl.sim.raycast import RaycastGeometry, RaycastRenderer, resolve_backend
from uwrl.sim.scenes import SceneConfig, generate_scene
from uwrl.sim.underwater import UnderwaterConfig

# The NumPy trace packs the body id into the low mantissa bits of the depth (< 2^(8-23) = 3.1e-5 of it for
# the ids < 255 of these scenes); float32 rounding adds a few 1e-7: 1e-4 relative bounds both
DEPTH_RTOL, DEPTH_ATOL = 1e-4, 1e-5     # m/m, m
ID_SHARE = 0.999                        # ids differ only where two surfaces lie within that packing


def _scenes_and_poses(kind: str, n_scenes: int = 3, poses_per_scene: int = 8):
    """Every scene type's scenes seen from anywhere (inside solids, under the floor, straight up/down)."""
    cfg = SceneConfig(**SCENE_TYPES[kind])
    rng = np.random.default_rng(sorted(SCENE_TYPES).index(kind))
    geoms, pos, quat = [], [], []
    for s in range(n_scenes):
        sc = generate_scene(cfg, s)
        p_, q_ = _any_poses(sc, cfg, rng, poses_per_scene)
        geoms += [RaycastGeometry.from_scene(sc)] * len(p_)
        pos.append(p_)
        quat.append(q_)
    return geoms, np.concatenate(pos), np.concatenate(quat)


def _assert_matches_reference(out: dict, ref: dict, cam: Camera):
    for k in ("depth", "range", "segmentation", "hit"):
        assert out[k].dtype == ref[k].dtype and out[k].shape == ref[k].shape, k
    bad = np.abs(out["depth"] - ref["depth"]) > DEPTH_RTOL * ref["depth"] + DEPTH_ATOL
    assert not bad.any(), (np.argwhere(bad)[:5], out["depth"][bad][:5], ref["depth"][bad][:5])
    # hit: equal but where a surface lies just past far, which the reference's packing (it truncates the
    # depth) pulls to within far: a hit at depth = far there
    differ = out["hit"] != ref["hit"]
    assert np.all(ref["hit"][differ]) and np.all(ref["depth"][differ] == np.float32(cam.far)), np.argwhere(differ)[:5]
    assert differ.mean() <= 1e-4
    assert np.mean(out["segmentation"] == ref["segmentation"]) >= ID_SHARE
    h = out["hit"]
    assert np.array_equal(h, out["segmentation"] >= 0)
    np.testing.assert_allclose(out["range"][h], (out["depth"] * cam.ray_norm)[h], rtol=1e-6)
    assert np.all(out["range"][~h] == np.inf) and np.all(out["depth"][~h] == np.float32(cam.far))


@pytest.mark.parametrize("kind", sorted(SCENE_TYPES))
def test_torch_backend_matches_the_numpy_reference(kind):
    cam = Camera(CameraConfig(width=96, height=40))
    geoms, pos, quat = _scenes_and_poses(kind)
    ref = RaycastRenderer(cam, backend="numpy").render(geoms, pos, quat)
    out = RaycastRenderer(cam, backend="torch", device="cpu").render(geoms, pos, quat)
    _assert_matches_reference(out, ref, cam)
    assert out["hit"].any() and (~out["hit"]).any()                   # both kinds of pixel are compared
    inside = np.all(out["depth"].reshape(len(pos), -1) == np.float32(cam.near), axis=1).reshape(3, -1)
    assert inside[:, 2].all()                                         # under the floor: the floor box at near


def test_torch_backend_writes_into_out_and_chunks_change_nothing():
    """``out``: the previous result's arrays are filled in place; chunks of 5 (primitive, column) pairs give
    the same images as one chunk for all."""
    cam = Camera(CameraConfig(width=48, height=24))
    geoms, pos, quat = _scenes_and_poses("field", n_scenes=1, poses_per_scene=6)
    rr = RaycastRenderer(cam, backend="torch")
    first = rr.render(geoms, pos, quat)
    out = {k: np.zeros_like(v) for k, v in first.items()}
    assert rr.render(geoms, pos, quat, out=out) is out
    rr._torch.pixel_budget = 5 * cam.height                           # 5 (primitive, column) pairs a chunk
    small = rr.render(geoms, pos, quat)
    for k in first:
        assert np.array_equal(out[k], first[k]) and np.array_equal(small[k], first[k]), k


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA GPU")
@pytest.mark.parametrize("kind", ["field", "textured"])
def test_torch_backend_on_cuda_matches_the_numpy_reference(kind):
    cam = Camera(CameraConfig(width=96, height=40))
    geoms, pos, quat = _scenes_and_poses(kind)
    rr = RaycastRenderer(cam, backend="torch", device="cuda")
    assert rr.backend == "torch" and rr._torch.device.type == "cuda"
    _assert_matches_reference(rr.render(geoms, pos, quat), RaycastRenderer(cam, backend="numpy").render(geoms, pos, quat), cam)


def test_auto_stays_on_numba_on_every_device_and_cuda_without_a_gpu_is_a_one_line_error():
    assert resolve_backend("auto", "cpu") == "numba" and resolve_backend("torch", "cpu") == "torch"
    assert resolve_backend("numba", "cuda") == "numba"                # an explicit CPU backend stays
    assert resolve_backend("auto", "auto") == "numba"                 # per-camera calls: numba's
    if torch.cuda.is_available():
        assert resolve_backend("auto", "cuda") == "numba" and resolve_backend("torch", "cuda") == "torch"
    else:
        with pytest.raises(ValueError, match=r"^raycast: device=cuda, but this torch .* sees no CUDA GPU \(fix: device=cpu"):
            resolve_backend("torch", "cuda")
        with pytest.raises(ValueError, match=r"^raycast: device=cuda:0, .*sees no CUDA GPU"):
            RaycastRenderer(Camera(CameraConfig(width=8, height=4)), backend="torch", device="cuda:0")
    with pytest.raises(ValueError, match=r"raycast_device must be auto, cpu, cuda or cuda:N .*fix: sim.raycast_device=cpu"):
        UnderwaterConfig(renderer="raycast", raycast_device="gpu")


def test_the_sims_raycast_device_is_the_runs_device():
    """conf/sim/underwater.yaml's raycast_device is the root config's device, cpu in a sim config on its own."""
    from omegaconf import OmegaConf

    from uwrl.paths import CONF_DIR

    node = OmegaConf.load(CONF_DIR / "sim" / "underwater.yaml")
    del node["defaults"]
    assert OmegaConf.create({"device": "cuda:1", "sim": node}).sim.raycast_device == "cuda:1"
    assert node.raycast_device == "cpu"
