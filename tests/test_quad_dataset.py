"""Quadrotor perception dataset (issue 16 §4, uwrl.data.quadrotor): ``quad_tiny`` records through the
recorder core, loads through McapDataset with rgb / depth / labels, the labels are the expert's path
point where that point can be worked out by hand (a field with nothing in it: the path runs north),
and the quadrotor's bad dataset settings fail in one line (issue 16 §10)."""
import math

import numpy as np
import pytest
import torch

from conftest import compose_cfg
from uwrl.config import validate
from uwrl.data.dataset import McapDataset
from uwrl.data.record import DatasetError, check_manifest, ensure_dataset, record_dataset
from uwrl.data.settings import settings_from
from uwrl.sim.frames import quat_to_euler


def _quad(**over):
    return settings_from({**settings_from(compose_cfg(["dataset=quad_tiny"])).to_dict(), **over})


@pytest.fixture(scope="module")
def quad_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("data")
    assert ensure_dataset(compose_cfg(["dataset=quad_tiny"]), root=root, progress=False) == root / "quad_tiny"
    return root


def test_quad_tiny_records_every_split_with_its_manifest(quad_root):
    s = _quad()
    man = check_manifest(s, quad_root / "quad_tiny")
    assert type(s).__name__ == "QuadDatasetSettings" and s.steps_per_frame == 6      # 48 Hz control / 8 Hz frames
    for split in ("train", "val", "test"):
        c = man["counts"][split]
        assert c["scenes"] == getattr(s, f"{split}_scenes")
        assert 0 < c["frames"] <= s.planned_frames()[split]
    assert man["frames_total"] == sum(f["frames"] for f in man["files"])
    assert man["camera"]["width"] == 128 and man["camera"]["height"] == 96 and man["camera"]["airframe"] == "cf2x"
    assert "baseline" not in man["camera"] and man["water_frames"] == {}
    assert "quad_expert" in man["policy"]


def test_quad_frames_load_with_rgb_depth_and_labels(quad_root):
    ds = McapDataset(quad_root / "quad_tiny", split="train")
    assert len(ds) == check_manifest(_quad(), quad_root / "quad_tiny")["counts"]["train"]["frames"]
    x = ds[len(ds) // 2]
    assert x["rgb"].shape == (3, 96, 128) and 0.0 <= float(x["rgb"].min()) and float(x["rgb"].max()) <= 1.0
    assert x["depth"].shape == x["hit"].shape == (1, 96, 128)
    hit = x["hit"].numpy()
    d = x["depth"].numpy()[hit]
    assert hit.mean() > 0.3 and (d > 0.05).all() and (d <= 20.0).all()            # trunks and ground, not the sky
    assert np.isinf(x["depth"].numpy()[~hit]).all()
    assert x["label"].shape == x["action"].shape == (7,)
    q = x["label"][3:].numpy()
    assert abs(np.linalg.norm(q) - 1.0) < 1e-9 and q[0] == q[1] == 0.0              # a unit yaw-only quaternion
    assert 1.0 < float(np.linalg.norm(x["label"][:3])) < 2.0                        # the point 1.5 m along the path
    assert float(x["clearance"]) > 0.0 and float(x["baseline"]) == 0.0
    assert not {"water", "transmission", "range", "rgb_clean"} & set(x)
    batch = next(iter(torch.utils.data.DataLoader(ds, batch_size=4)))
    assert batch["label"].shape == (4, 7) and batch["rgb"].shape == (4, 3, 96, 128)
    assert len(McapDataset(quad_root / "quad_tiny", mode="triplet")) > 0
    with pytest.raises(DatasetError, match="mode=stereo needs the right camera") as e:
        McapDataset(quad_root / "quad_tiny", mode="stereo")
    assert "\n" not in str(e.value)


def test_labels_are_the_expert_path_point_in_an_empty_field(tmp_path):
    """Nothing in the field: the expert's path runs due north from where it was planned (the drone's
    position at a start or a re-plan), 1.5 m up. So each label, turned into the world by the frame's
    yaw, is 1.5 m north of the drone (the point 1.5 m further along the line), 1.5 m up (down = -1.5 - z),
    on a line of constant east that moves only when the path is planned again from the drone (then it
    passes through the drone), and its quaternion turns the present yaw back to north (to the cell
    size's slant of the path's first leg). The noise is
    on: the drone leaves the line, so the labels hold corrections."""
    s = _quad(name="quad_empty", train_scenes=1, val_scenes=0, test_scenes=0, frames_per_sequence=16,
              sim={"scene": {"kind": "forest", "length": 12.0, "density": 0.0, "texture": False}})
    record_dataset(s, tmp_path / "quad_empty", progress=False)
    ds = McapDataset(tmp_path / "quad_empty")
    assert len(ds) == s.planned_frames()["train"]                                   # nothing to hit
    by_seq = {}
    for i in range(len(ds)):
        x = ds[i]
        n, e, z = (float(v) for v in x["vehicle_pose"][:3])
        yaw = float(quat_to_euler(x["vehicle_pose"][3:].double().numpy()[None])[0, 2])
        f, r, d, qx, qy, qz, qw = (float(v) for v in x["label"])
        dn, de = math.cos(yaw) * f - math.sin(yaw) * r, math.sin(yaw) * f + math.cos(yaw) * r
        assert dn == pytest.approx(1.5, abs=0.01)
        assert d == pytest.approx(-1.5 - z, abs=1e-5)
        rel = 2.0 * math.atan2(qz, qw)
        # the path's first leg ends on the cell centres of the north line (<= 0.05 m east of where it began)
        assert abs(rel + yaw) <= math.atan2(0.05, s.sim_config().scene["length"] - n) + 1e-3   # back to north
        by_seq.setdefault(x["sequence"], []).append((e + de, de))
    lateral = []
    for rows in by_seq.values():
        for (line0, _), (line1, de1) in zip(rows, rows[1:]):
            assert abs(line1 - line0) < 0.01 or abs(de1) < 0.06, (line0, line1, de1)   # same line, or re-planned here
        lateral += [abs(de) for _, de in rows]
    assert max(lateral) > 0.1                                                       # off the line: a correction
    cmd = np.array([ds.frame_info(i)["command"] for i in range(len(ds))])
    lab = np.array([ds.frame_info(i)["label"] for i in range(len(ds))])
    assert (cmd[:, :3] - lab[:, :3]).std(0).min() > 0.05                           # the flown waypoint is noisy
    assert np.array_equal(cmd[:, 3:], lab[:, 3:])


def test_the_indoor_preset_records(tmp_path):
    """quad_indoor's corridor (4 m wide: starts and the task's checks must fit it) records a clean sequence."""
    base = settings_from(compose_cfg(["dataset=quad_indoor"])).to_dict()
    s = settings_from({**base, "name": "quad_indoor_1", "train_scenes": 1, "val_scenes": 0, "test_scenes": 0,
                       "sequences_per_scene": 1, "frames_per_sequence": 3, "warmup_s": 0.0})
    man = record_dataset(s, tmp_path / "quad_indoor_1", progress=False)
    assert man["frames_total"] == 3 and man["counts"]["train"]["collisions"] == 0
    x = McapDataset(tmp_path / "quad_indoor_1")[0]
    assert x["hit"].float().mean() > 0.8                    # walls, floor and ceiling; the end wall lies past 20 m


SLOW = pytest.mark.slow          # a config composition each (~1 s): the two cases in the fast suite


@pytest.mark.parametrize("override, expect", [
    ("dataset.water_types=[coastal_1C]", "water_types=['coastal_1C'] is an underwater dataset setting"),
    ("+dataset.sim.scene.min_gap=0.5", "sim.scene.min_gap=0.5 m is narrower than the expert's corridor 2 x "
                                       "expert.inflation = 0.62 m"),
    pytest.param("dataset.expert.inflation=0.7", "narrower than the expert's corridor 2 x expert.inflation = 1.4 m",
                 marks=SLOW),
    pytest.param("dataset.rate_hz=5", "must divide the sim's control_hz=48", marks=SLOW),
    pytest.param("dataset.noise_tau=0", "noise_tau must be a finite number > 0", marks=SLOW),
    pytest.param("dataset.edge_margin=9", "edge_margin=9 m leaves no start", marks=SLOW),
    pytest.param("+dataset.policy.cruise_speed=1", "dataset.policy", marks=SLOW),
])
def test_bad_quad_dataset_settings_fail_in_one_line(override, expect):
    from uwrl.cli.common import one_line

    with pytest.raises(Exception) as e:
        validate(compose_cfg(["dataset=quad_tiny", override]))
    msg = one_line(e.value)
    assert expect in msg and "\n" not in msg and "fix" in msg, msg


def test_make_dataset_refuses_water_types_on_a_quad_dataset_in_one_line(capsys):
    from uwrl.cli.dataset import main

    with pytest.raises(SystemExit) as e:
        main(["dataset=quad_tiny", "dataset.water_types=[coastal_1C]", "progress=false"])
    assert e.value.code == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and "the quadrotor records no water (fix: drop dataset.water_types)" in err[0], err
