"""trainer=perception (uwrl.train.perception), issue 4 items 5-7: a tiny run per model writes its
test metrics and a checkpoint that users load through perception.checkpoint=; resume continues
the steps; the fixed scale factor is the median ratio; the depth table renders runs; bf16 keeps
the geometry in float32; the bench rows."""
import json

import numpy as np
import pytest
import torch

from conftest import compose_cfg
from uwrl.perception.metrics import DEPTH_METRICS
from uwrl.recording import RunReader

DEPTH_KEYS = {f"test/{k}" for k in DEPTH_METRICS}


@pytest.fixture(autouse=True)
def _restore_threads():
    """A run sets torch's thread count (threads=1 here); later tests get theirs back."""
    n = torch.get_num_threads()
    yield
    torch.set_num_threads(n)


def _perception(name, path):
    from uwrl.perception.builders import build_perception

    cfg = compose_cfg([f"perception={name}", f"perception.checkpoint={path}"])
    return build_perception(cfg.perception)


@pytest.mark.parametrize("exp, name", [("geonet_depth", "geonet"), ("geonet_odometry", "geonet"), ("monodepth_depth", "monodepth"),
                                       ("supervised_depth", "supervised_depth"), ("transmission_cnn", "transmission_cnn")])
def test_tiny_run_writes_test_metrics_and_a_usable_checkpoint(train_tiny, exp, name):
    final, run_dir = train_tiny(exp)
    metrics = json.loads((run_dir / "metrics.json").read_text())
    if name == "transmission_cnn":
        assert {"test/transmission_mae", "test/transmission_mae/coastal_1C", "test/transmission_mae/turbid_harbour"} <= set(metrics)
        assert 0 <= metrics["test/transmission_mae"] <= 1
    else:
        assert DEPTH_KEYS <= set(metrics)
        assert metrics["test/scaling"] == ("median" if name == "geonet" else "none")
        assert metrics["test/depth_range_m"] == [0.1, 20.0] and metrics["test/images"] == 8
        waters = sorted(k.split("/")[2] for k in metrics if k.startswith("test/water/") and k.endswith("/abs_rel"))
        assert waters and sum(metrics[f"test/water/{w}/images"] for w in waters) == 8     # every test frame in one water
    if name == "geonet":                                     # monocular: also its fixed training-split scale
        assert {f"test/fixed_scale/{k}" for k in DEPTH_METRICS} <= set(metrics) and metrics["test/scale_factor"] > 0
    assert metrics["task"]["dataset"] == "tiny_64x64" and metrics["task"]["steps"] == 4
    assert metrics["frames"] == 8                            # 4 steps x batch 2
    for f in ("config.yaml", "run.mcap", "checkpoints/last.pt", "model.pt", "history.json", "curves.png"):
        assert (run_dir / f).exists(), f
    history = json.loads((run_dir / "history.json").read_text())
    assert [r["train/step"] for r in history if "train/loss" in r] == [2.0, 4.0]
    assert sum(("val/abs_rel" if name != "transmission_cnn" else "val/transmission_mae") in r for r in history) == 2

    # the user's side: perception=<name> perception.checkpoint=<run>/model.pt
    model = _perception(name, run_dir / "model.pt")
    frame = torch.randint(0, 256, (1, 128, 416, 3), dtype=torch.uint8)     # another camera size is resized
    out = model(frame)
    h, w = (64, 64) if name != "transmission_cnn" else (128, 416)
    assert out.shape == (1, 1, h, w) and torch.isfinite(out).all()
    if name == "transmission_cnn":
        assert model.output_units == "1" and 0 <= out.min() and out.max() <= 1
    else:
        assert model.output_units == "m" and (out > 0).all()
    if name == "geonet":
        assert model.scale_factor == pytest.approx(metrics["test/scale_factor"])
        from uwrl.perception.checkpoint import model_from_checkpoint

        x = torch.nn.functional.interpolate(frame.permute(0, 3, 1, 2).float() / 255, size=(64, 64), mode="bilinear",
                                            align_corners=False)
        with torch.no_grad():
            raw = model_from_checkpoint(run_dir / "model.pt", "geonet").predict(x)
        assert torch.allclose(out, raw * metrics["test/scale_factor"], rtol=1e-5)   # metric depth = raw x fixed scale

    # example predictions, one episode, side by side in the replay
    reader = RunReader(run_dir / "run.mcap")
    ep = reader.episode(reader.episodes()[-1]["episode"])
    maps = ("depth_gt", "depth_pred") if name != "transmission_cnn" else ("transmission_gt", "transmission_pred")
    assert ep["/perception/rgb"].shape == (2, 64, 64, 3)
    for m in maps:
        assert ep[f"/perception/{m}"].shape == (2, 64, 64)
    assert "val/abs_rel" in reader.scalars() or "val/transmission_mae" in reader.scalars()


def test_make_eval_of_a_perception_run_scores_its_model_again(train_tiny):
    from uwrl.train.evaluate_run import evaluate_run

    _, run_dir = train_tiny("geonet_depth")
    trained = json.loads((run_dir / "metrics.json").read_text())
    again = evaluate_run(run_dir)
    for k in ("test/abs_rel", "test/a1", "test/fixed_scale/rmse", "test/scale_factor"):
        assert again[k] == pytest.approx(trained[k], rel=1e-6), k
    assert json.loads((run_dir / "eval" / "metrics.json").read_text())["test/a1"] == again["test/a1"]
    with pytest.raises(ValueError, match="perception run"):
        evaluate_run(run_dir, perception="geonet")
    val = evaluate_run(run_dir, split="val")                  # another split: its own folder, eval/ kept
    assert "val/abs_rel" in val and (run_dir / "eval_split-val" / "metrics.json").is_file()
    assert "test/a1" in json.loads((run_dir / "eval" / "metrics.json").read_text())
    from uwrl.reports.depth_table import rows_of

    again_file = run_dir / "eval" / "metrics.json"            # the depth table takes the newer scoring
    again_file.write_text(json.dumps({**again, "test/abs_rel": 0.5}))
    assert rows_of(run_dir)[0][0]["abs_rel"] == 0.5


def test_replay_of_the_examples_shows_rgb_gt_and_prediction(train_tiny, tmp_path):
    from uwrl.recording.replay import write_episode_rrd

    _, run_dir = train_tiny("supervised_depth")
    counts = write_episode_rrd(run_dir / "run.mcap", 0, tmp_path / "replay.rrd")
    for topic in ("rgb", "depth_gt", "depth_pred"):
        assert counts[f"/world/perception/{topic}"] == 2
    assert counts["/metrics/abs_rel"] == 2


def test_resume_continues_the_steps(train_tiny, tmp_path):
    _, run_dir = train_tiny("supervised_depth", extra=["trainer.total_steps=2"])
    before = json.loads((run_dir / "history.json").read_text())
    from uwrl.train.run import Run

    assert Run.load(run_dir)["step"] == 2
    _, same = train_tiny("supervised_depth", extra=["trainer.total_steps=4", f"resume={run_dir}"],
                         run_dir=tmp_path / "hydra-new")
    after = json.loads((run_dir / "history.json").read_text())
    assert after[:len(before)] == before
    assert [r["train/step"] for r in after if "train/loss" in r] == [2.0, 4.0]
    assert Run.load(run_dir)["step"] == 4
    assert json.loads((run_dir / "metrics.json").read_text())["frames"] == 8


def test_same_seed_same_losses(train_tiny):
    _, a = train_tiny("transmission_cnn", extra=["seed=3"])
    _, b = train_tiny("transmission_cnn", extra=["seed=3"])
    la, lb = ([r["train/loss"] for r in json.loads((d / "history.json").read_text()) if "train/loss" in r] for d in (a, b))
    assert la == lb and la


def test_scale_factor_is_the_median_of_per_image_median_ratios():
    from uwrl.train.perception import train_scale_factor

    rng = np.random.default_rng(0)
    ks = [1.5, 4.0, 2.0, 10.0, 3.0]              # image i predicts gt / k_i (times noise whose median is 1)
    ds = []
    for i, k in enumerate(ks):
        gt = torch.from_numpy(rng.uniform(1, 15, (1, 8, 8)).astype(np.float32))
        gt[0, 0, :3] = float("inf")             # nothing hit: not scored
        noise = torch.ones_like(gt)
        noise[0, 1:4] = torch.tensor([0.5, 0.6, 0.7, 0.8, 1.6, 1.7, 1.8, 1.9])   # skews the mean, not the median
        ds.append({"rgb": torch.full((3, 8, 8), float(i)), "depth": gt, "pred": (gt / k) * noise})

    def predict(rgb):
        return torch.stack([ds[int(x[0, 0, 0])]["pred"] for x in rgb])

    by_hand = [float(torch.median(d["depth"][d["depth"].isfinite()]) / torch.median(d["pred"][d["depth"].isfinite()]))
               for d in ds]
    scale, ratios = train_scale_factor(predict, ds, range(len(ds)), 0.1, 20.0, batch_size=2)
    assert np.allclose(ratios, by_hand, rtol=1e-6)
    assert scale == pytest.approx(float(np.median(by_hand)))
    assert abs(scale - 3.0) < 0.6                # ~ the median k, not the mean (4.1)


def test_depth_table_renders_rows_from_two_runs(train_tiny, tmp_path, capsys):
    from uwrl.cli.depth_table import main

    _, geonet = train_tiny("geonet_depth")
    _, supervised = train_tiny("supervised_depth")
    out = tmp_path / "table"
    assert main([str(geonet), str(supervised), "--out", str(out)]) == 0
    md = (out / "table.md").read_text()
    table = json.loads((out / "table.json").read_text())
    assert [r["model"] for r in table["rows"]] == ["geonet", "geonet", "supervised_depth"]
    assert [r["scaling"].split()[0] for r in table["rows"]] == ["per-image", "fixed", "none"]
    assert "| Method | Training | Scaling | ARD | SRD | RMSE | RMSE log | log10 | δ<1.25 | δ<1.25² | δ<1.25³ |" in md
    assert table["rows"][2]["log10"] == json.loads((supervised / "metrics.json").read_text())["test/log10"]
    assert "4 × 2" in md and "tiny_64x64" in md                 # budget and test split beside the figures
    metrics = json.loads((supervised / "metrics.json").read_text())
    assert table["rows"][2]["abs_rel"] == metrics["test/abs_rel"]
    per_water = table["rows"][2]["per_water"]                  # and each water type's own figures
    assert per_water and all(per_water[w]["a1"] == metrics[f"test/water/{w}/a1"] for w in per_water)
    assert "Per water type (test frames: " in md and f"| {next(iter(per_water))} ARD | RMSE | δ1 |" in md
    assert "GeoNet" in capsys.readouterr().out
    _, odometry = train_tiny("geonet_odometry")                # the navigation-pose variant: its own rows
    assert main([str(odometry), "--out", str(out)]) == 0
    assert {r["model"] for r in json.loads((out / "table.json").read_text())["rows"]} == {"geonet_odometry"}
    capsys.readouterr()
    # latest runs under an outputs dir; a run of another test split is refused in one line
    (tmp_path / "outputs" / "geonet_depth").mkdir(parents=True)
    geonet.rename(tmp_path / "outputs" / "geonet_depth" / "2030-01-01_00-00-00")
    assert main(["--outputs", str(tmp_path / "outputs")]) == 0
    m = json.loads((supervised / "metrics.json").read_text())
    m["test/dataset_hash"] = "other"
    (supervised / "metrics.json").write_text(json.dumps(m))
    with pytest.raises(SystemExit):
        main(["--outputs", str(tmp_path / "outputs"), str(tmp_path / "outputs" / "geonet_depth" / "2030-01-01_00-00-00"),
              str(supervised)])
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "another test split" in err[0] and "fix" in err[0]
    # the default set (each experiment's newest run) gives one table per test split instead
    (tmp_path / "outputs" / "supervised_depth").mkdir()
    supervised.rename(tmp_path / "outputs" / "supervised_depth" / "2030-01-01_00-00-00")
    assert main(["--outputs", str(tmp_path / "outputs"), "--out", str(out)]) == 0
    tables = json.loads((out / "table.json").read_text())["tables"]
    assert [{r["model"] for r in t["rows"]} for t in tables] == [{"geonet"}, {"supervised_depth"}]
    assert (out / "table.md").read_text().count("Quantitative results") == 2


@pytest.mark.parametrize("name", ["geonet", "monodepth", "supervised_depth", "transmission_cnn"])
def test_bf16_autocast_runs_the_networks_only(name):
    from uwrl.perception.models import MODELS
    from uwrl.train.perception import autocast_networks, model_settings

    torch.manual_seed(0)
    cfg = compose_cfg([f"perception={name}"]).perception
    model = MODELS[name](model_settings(cfg, name, (64, 64)))
    keys = list(model.state_dict())
    x = torch.rand(2, 3, 64, 64)
    ref = model.eval().predict(x, fx_over_width=0.6, baseline=0.12)
    autocast_networks(model)
    assert list(model.state_dict()) == keys                  # checkpoints unchanged
    assert torch.equal(model.eval().predict(x, fx_over_width=0.6, baseline=0.12), ref)   # eval stays float32
    model.train()
    seen = []
    for child in model.modules():
        if isinstance(child, torch.nn.Conv2d):
            child.register_forward_hook(lambda m, a, o: seen.append(o.dtype))
    from types import SimpleNamespace

    b = {"rgb": x, "rgb_prev": x.roll(1, -1), "rgb_next": x.roll(-1, -1), "rgb_right": x.roll(-2, -1),
         "rgb_clean": x, "K": torch.tensor([[40.0, 0, 31.5], [0, 40.0, 31.5], [0, 0, 1]]).expand(2, 3, 3),
         "depth": 1 + 10 * x[:, :1], "hit": torch.ones(2, 1, 64, 64, dtype=torch.bool), "transmission": x[:, 1:2],
         "veiling_light": torch.tensor([[0.1, 0.4, 0.5]] * 2)}
    kw = model.loss_inputs(b, seed=0, trainer=SimpleNamespace(patches_per_frame=4, transmission_targets="both"))
    if name == "transmission_cnn":
        kw = {"image": kw["image"], "transmission": kw["transmission"], "valid": kw["valid"]}
    loss, _ = model.compute_loss(**kw)
    assert loss.dtype == torch.float32 and torch.isfinite(loss)
    assert torch.bfloat16 in seen                            # the convolutions ran in bfloat16
    loss.backward()


def test_trainer_errors_are_one_line(tmp_path):
    from uwrl.train.runner import run_experiment

    for extra, words in ((["perception.checkpoint=/tmp/x.pt"], "trains perception=geonet from scratch.*fix"),
                         (["~dataset"], "needs a dataset.*fix: dataset=underwater_small")):
        over = ["exp=geonet_depth", "logger.progress=false", "threads=1", *extra]
        with pytest.raises(ValueError, match=words):
            run_experiment(compose_cfg(over), tmp_path / extra[0][:9], multirun=False, overrides=over)
    from uwrl.config import validate

    with pytest.raises(ValueError, match="exactly one budget"):
        validate(compose_cfg(["exp=geonet_depth", "trainer.epochs=2"]))
    with pytest.raises(ValueError, match="has no policy"):
        from uwrl.registry import ALGOS

        ALGOS.get("perception")(compose_cfg(["algo=perception"]).algo, None)


def test_perception_bench_rows():
    from uwrl.perception.bench import bench_perception

    rows = bench_perception(models=("geonet", "transmission_cnn"), height=64, width=64, min_s=0.01, frames=2,
                            threads=1, dataset=None)
    assert [(r["model"], r["dtype"], r["channels_last"]) for r in rows] == [
        (m, d, c) for m in ("geonet", "transmission_cnn") for d, c in (("float32", False), ("bfloat16", False), ("bfloat16", True))]
    for r in rows:
        assert r["frames_per_s"] > 0 and "64x64, batch 1, 1 threads" in r["settings"] and r["bench"]
    for r in rows[1:3]:
        assert 0 <= r["depth_rel_change"] < 0.05 and r["ratio_to_fp32"] > 0
    for r in rows[4:]:
        assert 0 <= r["transmission_abs_change"] < 0.05
