"""Perception datasets (uwrl.data) and metrics (uwrl.perception.metrics), issue 4 items 1, 2 and 4:
presets and their checks, recording (manifest, determinism, ensure_dataset), the MCAP reader
(modes, shapes, index cache, missing / foreign files; damaged ones: test_dataset_integrity.py),
the physics of the recorded data, and the depth / transmission metrics against values worked out
by hand."""
import json
import math
import os
import shutil

import numpy as np
import pytest
import yaml

from conftest import compose_cfg
from uwrl.cli.common import CONF_DIR, known_options
from uwrl.config import validate
from uwrl.data.record import DatasetError, check_manifest, ensure_dataset, record_dataset
from uwrl.data.settings import DatasetSettings, settings_from


def _tiny(**over) -> DatasetSettings:
    s = settings_from(compose_cfg(["dataset=tiny"]))
    return settings_from({**s.to_dict(), **over})


@pytest.fixture(scope="module")
def tiny_root(tmp_path_factory):
    """data root with the `tiny` preset recorded by ensure_dataset (it was missing)."""
    root = tmp_path_factory.mktemp("data")
    d = ensure_dataset(compose_cfg(["dataset=tiny"]), root=root, progress=False)
    assert d == root / "tiny"
    return root


# ------------------------------------------------------------------------------- presets
@pytest.mark.parametrize("name", known_options("dataset"))
def test_every_dataset_preset_composes_and_validates(name):
    cfg = compose_cfg([f"dataset={name}"])
    typed = validate(cfg)
    assert typed.dataset.name == name
    s = settings_from(cfg)
    assert s.planned_frames()["train"] > 0


def test_default_preset_is_the_seeds_camera():
    s = settings_from(compose_cfg(["dataset=underwater_small"]))
    cam = s.sim_config().camera
    assert (cam.width, cam.height) == (416, 128)
    assert s.baseline == 0.12 and len(s.water_types) == 3 and s.test_scenes > 0
    assert compose_cfg([]).dataset is None            # no dataset unless an experiment / override picks one


@pytest.mark.parametrize("override, expect", [
    ("dataset.baseline=0", "baseline must be > 0"),
    ("dataset.frames_per_sequence=2", "frames_per_sequence must be >= 3"),
    ("dataset.rate_hz=3", "must divide the sim's control_hz"),
    ("dataset.water_types=[nosuch]", "unknown water type 'nosuch'"),
    ("dataset.water_types=[]", "at least one"),
    ("dataset.max_depth=50", "exceeds the camera's far plane"),
    ("dataset.distance_encoding=exr", "distance_encoding must be one of"),
    ("dataset.image_encoding=tiff", "image_encoding must be one of"),
    ("dataset.policy.turn_distance=5", "turn_distance"),
    ("dataset.train_scenes=-1", "train_scenes must be an integer >= 0"),
    ("+dataset.sim.camera.widht=3", "widht"),
    ("+dataset.foo=1", "dataset.foo"),
])
def test_bad_dataset_settings_fail_in_one_line(override, expect):
    with pytest.raises(Exception) as e:
        validate(compose_cfg(["dataset=tiny", override]))
    from uwrl.cli.common import one_line

    msg = one_line(e.value)
    assert expect in msg and "\n" not in msg


def test_cli_errors_are_one_line(tiny_root, capsys):
    from uwrl.cli.dataset import main

    for argv, expect in ((["root=x"], "no dataset given; known: quad_forest, quad_indoor, quad_tiny, tiny"), (["dataset=nosuch"], "unknown dataset 'nosuch'"),
                         (["dataset=tiny", f"root={tiny_root}", "dataset.train_scenes=3"], "overwrite=true"),
                         (["dataset=tiny", "workers=0"], "workers must be")):
        with pytest.raises(SystemExit) as e:
            main(argv)
        assert e.value.code == 2
        err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
        assert len(err) == 1 and expect in err[0], err
    assert main(["dataset=tiny", f"root={tiny_root}"]) == 0      # same settings: nothing to do
    assert "up to date" in capsys.readouterr().out


# ----------------------------------------------------------------------- recording
def test_manifest_records_what_was_generated(tiny_root):
    d = tiny_root / "tiny"
    s = _tiny()
    man = check_manifest(s, d)
    planned = s.planned_frames()
    for split in ("train", "val", "test"):
        c = man["counts"][split]
        assert c["scenes"] == getattr(s, f"{split}_scenes")
        assert 0 < c["frames"] <= planned[split]            # a collision ends its sequence early
    assert man["frames_total"] == sum(f["frames"] for f in man["files"])
    assert man["config"]["name"] == "tiny" and man["config"]["train_scenes"] == 2
    assert man["splits"]["test"] == [2_000_000] and man["splits"]["val"] == [1_000_000]
    assert {"numpy", "pybullet", "mcap", "python"} <= set(man["versions"])
    assert len(man["content_hash"]) == 64 and man["camera"]["baseline"] == 0.12
    for f in man["files"]:
        assert (d / f["path"]).stat().st_size == f["bytes"]
    assert set(man["water_frames"]["train"]) == {"coastal_1C", "turbid_harbour"}   # both waters in every split
    assert set(man["water_frames"]["test"]) == {"coastal_1C", "turbid_harbour"}


def test_same_seed_same_data_other_seed_other_data(tiny_root, tmp_path):
    from uwrl.data.dataset import McapDataset

    a = json.loads((tiny_root / "tiny" / "manifest.json").read_text())
    b = record_dataset(_tiny(), tmp_path / "tiny", progress=False)
    assert b["content_hash"] == a["content_hash"]
    assert [f["sha256"] for f in b["files"]] == [f["sha256"] for f in a["files"]]
    x, y = McapDataset(tiny_root / "tiny")[5], McapDataset(tmp_path / "tiny")[5]
    assert all(np.array_equal(x[k].numpy(), y[k].numpy()) for k in ("rgb", "depth", "transmission", "pose"))
    c = record_dataset(_tiny(seed=1, val_scenes=0, test_scenes=0, train_scenes=1), tmp_path / "other", progress=False)
    assert c["files"][0]["path"] == a["files"][0]["path"] and c["files"][0]["sha256"] != a["files"][0]["sha256"]


def test_ensure_dataset_refuses_a_dataset_made_with_other_settings(tiny_root, tmp_path):
    with pytest.raises(DatasetError) as e:
        ensure_dataset(_tiny(train_scenes=3, baseline=0.2), root=tiny_root, progress=False)
    msg = str(e.value)
    assert "different dataset config" in msg and "train_scenes: 2 -> 3" in msg and "overwrite=true" in msg
    assert "\n" not in msg
    assert ensure_dataset(_tiny(), root=tiny_root) == tiny_root / "tiny"      # the same settings: used as is
    (tmp_path / "tiny").mkdir()
    (tmp_path / "tiny" / "notes.txt").write_text("x")
    with pytest.raises(DatasetError, match="no manifest.json"):
        ensure_dataset(_tiny(), root=tmp_path)


# -------------------------------------------------------------------------- reader
def test_reader_modes_and_shapes(tiny_root):
    import torch
    from torch.utils.data import DataLoader

    from uwrl.data.dataset import McapDataset

    d = tiny_root / "tiny"
    man = json.loads((d / "manifest.json").read_text())
    n_train, seqs = man["counts"]["train"]["frames"], man["counts"]["train"]["sequences"]
    ds = McapDataset(d, split="train")
    H, W = 32, 64
    assert len(ds) == n_train and (ds.height, ds.width) == (H, W)
    x = ds[3]
    assert x["rgb"].shape == (3, H, W) and x["rgb"].dtype == torch.float32 and 0 <= x["rgb"].min() <= x["rgb"].max() <= 1
    assert x["rgb_clean"].shape == (3, H, W)
    for k in ("depth", "range", "transmission"):
        assert x[k].shape == (1, H, W) and x[k].dtype == torch.float32
    assert x["hit"].dtype == torch.bool and x["hit"].shape == (1, H, W)
    assert torch.isinf(x["depth"][~x["hit"]]).all() and torch.isfinite(x["depth"][x["hit"]]).all()
    assert x["K"].shape == (3, 3) and float(x["baseline"]) == pytest.approx(0.12)
    fx = (W / 2) / math.tan(math.radians(40.0))
    assert float(x["K"][0, 0]) == pytest.approx(fx, rel=1e-6) and float(x["K"][0, 2]) == pytest.approx((W - 1) / 2)
    assert x["pose"].shape == (4, 4) and x["action"].shape == (3,) and x["split"] == "train"
    assert x["water"] in ds.waters and x["beta"].shape == (3,)
    assert McapDataset(d, split="val")[0]["split"] == "val" and len(McapDataset(d, split="test")) > 0
    assert len(McapDataset(d)) == man["frames_total"]
    only = McapDataset(d, waters=["turbid_harbour"])
    assert {only.frame_info(i)["water"] for i in range(len(only))} == {"turbid_harbour"}

    tri = McapDataset(d, split="train", mode="triplet")
    assert len(tri) == n_train - 2 * seqs            # every full sequence loses its first and last frame
    t = tri[0]
    info = tri.frame_info(0)
    assert t["rgb_prev"].shape == t["rgb_next"].shape == (3, H, W)
    assert 1 <= info["frame"] <= 2
    prev = McapDataset(d, split="train")
    j = next(i for i in range(len(prev)) if prev.frame_info(i)["scene_seed"] == info["scene_seed"]
             and prev.frame_info(i)["sequence"] == info["sequence"] and prev.frame_info(i)["frame"] == info["frame"] - 1)
    assert torch.equal(prev[j]["rgb"], t["rgb_prev"]) and torch.equal(prev[j]["pose"], t["pose_prev"])
    assert prev[j]["time"] == pytest.approx(t["time"] - 1 / 5.0)
    assert not torch.equal(t["pose_prev"], t["pose_next"])      # the vehicle moved
    with pytest.raises(DatasetError, match="no triplet samples"):   # 4-frame sequences: no frame has t-2 and t+2
        McapDataset(d, split="train", mode="triplet", gap=2)
    with pytest.raises(DatasetError, match="gap must be an integer >= 1"):
        McapDataset(d, split="train", mode="triplet", gap=0)

    st = McapDataset(d, split="test", mode="stereo")
    s = st[0]
    assert s["rgb_right"].shape == (3, H, W) and not torch.equal(s["rgb_right"], s["rgb"])
    with pytest.raises(DatasetError, match="underwater only"):
        McapDataset(d, mode="stereo", image="clean")
    with pytest.raises(DatasetError, match="mode must be one of"):
        McapDataset(d, mode="quad")

    batch = next(iter(DataLoader(tri, batch_size=4, shuffle=True, num_workers=1)))
    assert batch["rgb"].shape == (4, 3, H, W) and batch["K"].shape == (4, 3, 3) and len(batch["water"]) == 4


def test_index_is_built_once_and_reused(tiny_root, tmp_path):
    from uwrl.data.dataset import McapDataset

    d = tmp_path / "tiny"
    shutil.copytree(tiny_root / "tiny", d)
    (d / "index.json").unlink()
    first = McapDataset(d)
    assert len(first.rebuilt) == len(first.paths) and (d / "index.json").is_file()
    stamp = (d / "index.json").stat().st_mtime_ns
    again = McapDataset(d, split="val")
    assert again.rebuilt == [] and (d / "index.json").stat().st_mtime_ns == stamp
    touched = first.paths[1]
    os.utime(touched, ns=(touched.stat().st_atime_ns, touched.stat().st_mtime_ns + 10**9))
    third = McapDataset(d)
    assert third.rebuilt == [os.path.relpath(touched, d)]      # only the changed file is walked again
    assert len(third) == len(first)


def test_missing_and_foreign_files_fail_in_one_line(tmp_path):
    from uwrl.data.dataset import McapDataset
    from uwrl.recording import RunRecorder

    cases = []
    cases.append((tmp_path / "nosuch", "no such dataset file or directory"))
    (tmp_path / "empty").mkdir()
    cases.append((tmp_path / "empty", "no dataset MCAP files"))
    (tmp_path / "junk.mcap").write_bytes(b"hello, not an mcap file at all")
    cases.append((tmp_path / "junk.mcap", "not an MCAP file"))
    with RunRecorder(tmp_path / "run.mcap", metadata={"config": {"yaml": "x: 1"}}) as rec:
        rec.scalars(1, 1, {"loss": 0.5})
    cases.append((tmp_path / "run.mcap", "not a uwrl dataset MCAP"))
    for path, expect in cases:
        with pytest.raises(DatasetError) as e:
            McapDataset(path)
        msg = str(e.value)
        assert expect in msg and "fix" in msg and "\n" not in msg, msg


# ---------------------------------------------------------------- physics of the data
def _water(name):
    """(c = a + b, b / c, K_d) per channel of a preset."""
    d = yaml.safe_load((CONF_DIR / "water" / f"{name}.yaml").read_text())
    a, b, kd = (np.array(d[k], np.float64) for k in ("a", "b", "K_d"))
    return a + b, b / (a + b), kd


def _srgb(v, decode=False):   # IEC 61966-2-1
    v = np.clip(np.asarray(v, np.float64), 0.0, 1.0)
    if decode:
        return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)
    return np.where(v <= 0.0031308, 12.92 * v, 1.055 * v ** (1 / 2.4) - 0.055)


def test_recorded_depth_range_and_transmission_obey_the_camera_and_water_models(tiny_root):
    from uwrl.data.dataset import McapDataset

    ds = McapDataset(tiny_root / "tiny")
    K = ds.K.numpy().astype(np.float64)
    H, W = ds.height, ds.width
    u, v = np.meshgrid(np.arange(W), np.arange(H))
    ray = np.sqrt(((u - K[0, 2]) / K[0, 0]) ** 2 + ((v - K[1, 2]) / K[1, 1]) ** 2 + 1.0)   # |K^-1 (u, v, 1)|
    near = (np.abs(u - K[0, 2]) < 1) & (np.abs(v - K[1, 2]) < 1)          # the pixels around the principal point
    checked = 0
    for i in range(0, len(ds), 5):
        x = ds[i]
        depth, rng = x["depth"][0].numpy().astype(np.float64), x["range"][0].numpy().astype(np.float64)
        hit = x["hit"][0].numpy()
        assert np.array_equal(hit, np.isfinite(rng))
        if hit.sum() < 10:
            continue
        checked += 1
        assert np.all(depth[hit] <= rng[hit] + 1e-3)                        # planar depth <= distance along the ray
        assert np.allclose(rng[hit], depth[hit] * ray[hit], atol=1.5e-3)    # range = depth |K^-1 (u, v, 1)| (mm steps)
        m = near & hit               # half a pixel off the axis (even image size): equal but for |ray| - 1 < 2e-4
        assert np.all(np.abs(rng[m] - depth[m]) <= depth[m] * (ray[m] - 1) + 1.01e-3) and np.all(ray[m] - 1 < 2e-4)
        beta, albedo, kd = _water(x["water"])
        t = x["transmission"][0].numpy().astype(np.float64)
        assert np.allclose(t[hit], np.exp(-beta[1] * rng[hit]), atol=1e-3)  # green = the reference channel
        assert np.all(t[~hit] == 0)
        # revised model in linear light: I = J e^(-K_d z_p) t + 0.31 (b/c) e^(-K_d z_cam) (1 - t), t = e^(-c r),
        # z_p = the seen point's depth from the camera pose (optical -> NED) and the pixel's ray
        T = x["pose"].numpy().astype(np.float64)
        d = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u, np.float64)], -1) @ T[:3, :3].T
        down = d[..., 2] / np.linalg.norm(d, axis=-1)
        z_cam = T[2, 3]
        z_p = np.maximum(z_cam + np.where(hit, rng, 0.0) * down, 0.0)
        J, I = x["rgb_clean"].numpy().astype(np.float64), x["rgb"].numpy().astype(np.float64)
        for c in range(3):
            tc = np.where(hit, np.exp(-beta[c] * np.where(hit, rng, 0.0)), 0.0)
            lin = _srgb(J[c], decode=True) * np.exp(-kd[c] * z_p) * tc + 0.31 * albedo[c] * np.exp(-kd[c] * z_cam) * (1 - tc)
            assert np.allclose(I[c], _srgb(lin), atol=1.5 / 255), (i, c)
    assert checked >= 3


def test_stereo_disparity_of_a_fronto_parallel_wall():
    from uwrl.data.underwater import StereoRig
    from uwrl.sim.scenes import Obstacle, Scene, SceneConfig
    from uwrl.sim.underwater import UnderwaterSim

    sc = {"seafloor": False, "n_pillars": 0, "n_rocks": 0, "n_boxes": 0, "n_walls": 0}
    sim = UnderwaterSim({"scene": sc, "camera": {"width": 417, "height": 129}})   # a pixel on the principal point
    try:
        # a wall 2 m wide whose face is 4.9 m ahead of the camera, square to the optical axis
        scene = Scene([Obstacle("box", (5.0, 0.0, 2.5), (0.2, 2.0, 6.0))], SceneConfig(**sc), 0)
        sim.reset(scene=scene, eta=[0.0, 0.0, 2.5, 0.0, 0.0, 0.0])
        cap = StereoRig(sim, 0.12).capture("coastal_1C", np.random.default_rng(0))
        K = cap["K"]
        u0, v = int(K[0, 2]), int(K[1, 2])
        assert (u0, v) == (K[0, 2], K[1, 2])
        Z = float(cap["depth"][v, u0])
        assert Z == pytest.approx(4.9, abs=0.01)
        assert cap["range"][v, u0] == cap["depth"][v, u0]                        # depth = range on the optical axis
        assert np.all(cap["range"][v, u0 + 5:u0 + 40] > cap["depth"][v, u0 + 5:u0 + 40])   # and larger off it
        assert np.allclose(cap["depth"][v, u0 - 40:u0 + 40], Z, atol=0.01)      # planar depth is flat on the wall
        cols_l, cols_r = np.flatnonzero(cap["hit"][v]), np.flatnonzero(cap["right_hit"][v])
        disparity = 0.5 * ((cols_l[0] - cols_r[0]) + (cols_l[-1] - cols_r[-1]))   # both edges of the wall
        assert disparity == pytest.approx(K[0, 0] * 0.12 / Z, abs=1.0)           # f B / Z = 6.1 px
        assert cols_l[-1] - cols_l[0] == pytest.approx(K[0, 0] * 2.0 / Z, abs=2.0)
    finally:
        sim.close()


# ------------------------------------------------------------------------- metrics
def test_compute_errors_by_hand():
    from uwrl.perception.metrics import compute_errors

    gt = np.array([1.0, 2.0, 4.0, 5.0])
    pred = np.array([1.1, 1.5, 3.0, 10.0])
    e = compute_errors(gt, pred)
    # |gt - pred| = 0.1, 0.5, 1, 5; ratios max(gt/pred, pred/gt) = 1.1, 4/3, 4/3, 2
    assert e["abs_rel"] == pytest.approx((0.1 / 1 + 0.5 / 2 + 1 / 4 + 5 / 5) / 4)          # 0.4
    assert e["sq_rel"] == pytest.approx((0.01 / 1 + 0.25 / 2 + 1 / 4 + 25 / 5) / 4)        # 1.34625
    assert e["rmse"] == pytest.approx(math.sqrt((0.01 + 0.25 + 1 + 25) / 4))
    assert e["rmse_log"] == pytest.approx(math.sqrt((math.log(1.1) ** 2 + 2 * math.log(4 / 3) ** 2 + math.log(2) ** 2) / 4))
    assert e["log10"] == pytest.approx((math.log10(1.1) + 2 * math.log10(4 / 3) + math.log10(2)) / 4)
    assert (e["a1"], e["a2"], e["a3"]) == (0.25, 0.75, 0.75)   # 1.1 < 1.25; 4/3 < 1.5625; 2 > 1.953


def test_depth_errors_masks_scales_and_clips():
    from uwrl.perception.metrics import DepthEvaluator, depth_errors, fixed_scale

    inf = np.inf
    gt = np.array([[1.0, 2.0, 3.0], [inf, 0.05, 40.0]])        # no geometry, below min, above the cap: not scored
    pred = np.array([[1.0, 3.0, 4.0], [7.0, 7.0, 7.0]])
    # median scaling: median(gt) = 2, median(pred) = 3 -> pred * 2/3 = 2/3, 2, 8/3
    e = depth_errors(gt, pred, min_depth=0.1, max_depth=20.0, scaling="median")
    assert e["pixels"] == 3 and e["scale"] == pytest.approx(2 / 3)
    assert e["abs_rel"] == pytest.approx(((1 - 2 / 3) / 1 + 0 + (3 - 8 / 3) / 3) / 3)      # 4/27
    assert e["rmse"] == pytest.approx(math.sqrt(((1 / 3) ** 2 + 0 + (1 / 3) ** 2) / 3))
    assert e["a1"] == pytest.approx(2 / 3)                      # ratios 1.5, 1, 1.125
    none = depth_errors(gt, pred, 0.1, 20.0, scaling="none")
    assert none["scale"] == 1.0 and none["abs_rel"] == pytest.approx((0 + 0.5 + 1 / 3) / 3)
    fixed = depth_errors(gt, pred, 0.1, 20.0, scaling=0.5)     # pred 0.5, 1.5, 2
    assert fixed["abs_rel"] == pytest.approx((0.5 + 0.25 + 1 / 3) / 3)
    clipped = depth_errors(np.array([10.0]), np.array([100.0]), 0.1, 20.0, scaling="none")   # pred clipped to the cap
    assert clipped["abs_rel"] == pytest.approx(1.0) and clipped["a1"] == 0.0
    assert depth_errors(np.array([inf, 0.0]), np.array([1.0, 1.0]), 0.1, 20.0) is None

    ev = DepthEvaluator(0.1, 20.0, scaling="none")
    ev.update(np.stack([np.array([[1.0, 2.0]]), np.array([[4.0, 4.0]])]), np.stack([np.array([[1.0, 2.0]]),
                                                                                    np.array([[2.0, 2.0]])]))
    r = ev.result()
    assert r["images"] == 2 and r["abs_rel"] == pytest.approx((0.0 + 0.5) / 2)   # mean over images, not pixels
    assert r["depth_range_m"] == [0.1, 20.0]
    med = DepthEvaluator(scaling="median")
    med.update(np.array([[2.0, 4.0]]), np.array([[1.0, 2.0]]), batched=False)
    med.update(np.array([[3.0, 3.0]]), np.array([[1.0, 1.0]]), batched=False)
    assert med.ratios == pytest.approx([2.0, 3.0]) and med.result()["abs_rel"] == pytest.approx(0.0)
    assert fixed_scale([2.0, 3.0, 10.0]) == 3.0
    by = DepthEvaluator(0.1, 20.0, scaling="none")              # one label per image: its water type
    by.update(np.array([[[1.0]], [[4.0]], [[2.0]]]), np.array([[[1.0]], [[2.0]], [[3.0]]]), groups=["a", "b", "b"])
    assert by.groups == ["a", "b"] and by.result(group="a")["abs_rel"] == 0.0 and by.result(group="a")["images"] == 1
    assert by.result(group="b")["abs_rel"] == pytest.approx((0.5 + 0.5) / 2) and by.result()["images"] == 3
    with pytest.raises(ValueError, match="no image of c"):
        by.result(group="c")
    with pytest.raises(ValueError, match="scaling must be"):
        depth_errors(gt, pred, scaling="mean")


def test_transmission_mae_per_water_by_hand():
    import torch

    from uwrl.perception.metrics import TransmissionEvaluator

    ev = TransmissionEvaluator()
    gt = np.array([[0.5, 0.2], [0.0, 0.9]])
    geo = np.array([[True, True], [False, True]])               # bottom-left: nothing hit (not scored)
    ev.update(np.array([[0.6, 0.2], [0.7, 0.6]]), gt, geo, "coastal_1C")        # errors 0.1, 0, 0.3
    ev.update(torch.tensor([[[0.4, 0.4], [0.0, 0.0]]]), torch.tensor([[[0.5, 0.2], [0.1, 0.1]]]),
              torch.ones(1, 2, 2, dtype=torch.bool), ["turbid_harbour"])        # errors 0.1, 0.2, 0.1, 0.1
    r = ev.result()
    assert r["per_water"]["coastal_1C"] == pytest.approx(0.4 / 3)
    assert r["per_water"]["turbid_harbour"] == pytest.approx(0.5 / 4)
    assert r["mae"] == pytest.approx(0.9 / 7) and r["pixels"] == {"coastal_1C": 3, "turbid_harbour": 4}
    with pytest.raises(ValueError, match="crop the ground truth"):
        ev.update(np.zeros((1, 1)), gt, geo, "coastal_1C")


@pytest.mark.slow
def test_parallel_recording_gives_the_same_files(tiny_root, tmp_path):
    a = json.loads((tiny_root / "tiny" / "manifest.json").read_text())
    b = record_dataset(_tiny(), tmp_path / "tiny", workers=2, progress=False)
    assert b["content_hash"] == a["content_hash"]
