"""make quad-table on fabricated run directories (the files a finished closed-loop run writes): the newest
finished test run of each experiment, a missing one named with the commands that make it, a run of
other episodes listed without numbers, the ratios, and the markdown, JSON and plot written."""
import json

import pytest

from uwrl.cli.quad_table import main
from uwrl.reports.quad_table import build_table, on_predicted, to_markdown

SCENE = {"kind": "forest", "length": 40.0, "width": 16.0, "trunk_radius": [0.15, 0.4], "density": 15.0,
         "min_gap": 1.2, "texture": True, "texture_tile": 2.0}
# the episode part of core.describe() of conf/shared/quad_forest_closed_loop.yaml, plus what the table prints
TASK = {"task": "quad_waypoint", "policy_hz": 4.0, "scene": SCENE, "start_east": 5.0, "start_yaw_deg": 30.0,
        "altitude": 1.5, "time_limit": 40.0, "max_altitude": 3.0, "escape_behind": 2.0, "airframe": "cf2x",
        "physics_hz": 240.0, "control_hz": 48.0, "camera": "128x96, hfov 90 deg, far 20 m",
        "goal": "the north line 40 m from the start line", "actions": "waypoint ..."}


def _run(root, exp, stamp, cfd, episodes=50, task=None, split="test", status="ok", sub="", frames=0, wall_s=240.0):
    d = root / exp / stamp
    (d / sub).mkdir(parents=True, exist_ok=True)
    (d / "status.json").write_text(json.dumps({"status": status}))
    m = {"eval/collision_free_distance": cfd, "eval/collision_free_distance_std": 1.5,
         "eval/distance_made_good": cfd - 0.5, "eval/distance_made_good_std": 1.0, "eval/success_rate": 0.25,
         "eval/collision_rate": 0.75, "eval/mean_speed": 1.4, "eval/min_clearance": 0.05,
         "eval/min_clearance_std": 0.02, "eval/reference_sq_error": 0.125, "eval/control_hz": 12.0, "eval/split": split, "eval/episodes": episodes,
         "task": task or TASK}
    if status != "unfinished":
        (d / sub / "metrics.json").write_text(json.dumps({**m, "frames": frames, "wall_s": wall_s}))
    return d


def test_the_quad_table_takes_each_experiments_newest_finished_test_run(tmp_path):
    _run(tmp_path, "quad_straight", "2026-01-01_00-00-00", 9.0)
    straight = _run(tmp_path, "quad_straight", "2026-01-02_00-00-00", 10.0)
    _run(tmp_path, "quad_straight", "2026-01-03_00-00-00", 30.0, status="failed")
    _run(tmp_path, "quad_straight", "2026-01-04_00-00-00", 30.0, status="unfinished")
    _run(tmp_path, "quad_straight", "2026-01-05_00-00-00", 30.0, split="val")            # tuning run: no row
    _run(tmp_path, "quad_straight", "2026-01-06_00-00-00", 30.0, episodes=5)             # fewer test scenes
    _run(tmp_path, "quad_expert", "2026-01-01_00-00-00", 40.0, task={**TASK, "scene": {**SCENE, "texture": False}})
    _run(tmp_path, "quad_waypoint", "2026-01-01_00-00-00", 25.0, frames=0)
    _run(tmp_path, "quad_waypoint_rgbd_fs", "2026-01-01_00-00-00", 25.0, task={**TASK, "start_east": 2.0})
    ppo = _run(tmp_path, "quad_ppo_depth", "2026-01-01_00-00-00", 30.0, frames=200_000, wall_s=3000.0,
               task={**TASK, "task": "quad_obstacle", "policy_hz": 12.0})      # another action interface, same episodes
    _run(tmp_path, "quad_ppo_depth", "2026-01-01_00-00-00", 15.0, sub=on_predicted(),
         task={**TASK, "task": "quad_obstacle", "policy_hz": 12.0}, frames=0, wall_s=60.0)
    t = build_table(tmp_path)
    by = {(r["exp"], r["run"] is not None and r["run"].endswith(on_predicted())): r for r in t["rows"]}
    s = by["quad_straight", False]
    assert s["run"] == str(straight) and s["collision_free_distance"] == 10.0 and s["vs_straight"] == 1.0
    assert by["quad_expert", False]["vs_straight"] == pytest.approx(4.0)      # texture changes no geometry
    assert by["quad_waypoint", False]["vs_straight"] == pytest.approx(2.5) and by["quad_waypoint", False]["vs_planner"] is None
    fs = by["quad_waypoint_rgbd_fs", False]
    assert "differs in start_east" in fs["missing"] and "collision_free_distance" not in fs
    # the PPO row from the run, its predicted-depth row from the evaluation inside it (its training budget the run's)
    assert by["quad_ppo_depth", False]["run"] == str(ppo) and by["quad_ppo_depth", False]["vs_straight"] == pytest.approx(3.0)
    pred = by["quad_ppo_depth", True]
    assert pred["collision_free_distance"] == 15.0 and pred["frames"] == 200_000 and pred["wall_s"] == 3000.0
    assert by["quad_depth_planner", False]["missing"].startswith("no run: make train EXP=quad_depth_planner")
    assert by["quad_waypoint_gtdepth", False]["missing"] == \
        "no run: make train EXP=quad_wpnet_rgbd, then make train EXP=quad_waypoint_gtdepth"
    md = to_markdown(t)
    assert "| 25.0 ± 1.5 | 24.5 ± 1.0 | 0.25 | 0.75 | 1.40 | 0.050 ± 0.020 | 0.125 | 12.0 | 2.50 | – | 50 |" in md
    assert "200 k frames, 50.0 min" in md and "cf2x, physics 240 Hz, control 48 Hz" in md
    # a planner row on the same episodes gives the other ratio; one on fewer episodes gives none
    _run(tmp_path, "quad_depth_planner", "2026-01-01_00-00-00", 20.0)
    _run(tmp_path, "quad_wpnet_rgbd", "2026-01-01_00-00-00", 0.0)          # the WPNet checkpoint's run exists now
    _run(tmp_path, "quad_waypoint_depth_only", "2026-01-01_00-00-00", 8.0, episodes=10)
    by = {r["exp"]: r for r in build_table(tmp_path)["rows"]}
    assert by["quad_waypoint"]["vs_planner"] == pytest.approx(1.25)
    assert by["quad_waypoint_depth_only"]["vs_planner"] is None and by["quad_waypoint_depth_only"]["vs_straight"] is None
    assert by["quad_waypoint_gtdepth"]["missing"] == "no run: make train EXP=quad_waypoint_gtdepth"
    assert "10 ‡" in to_markdown(build_table(tmp_path))


def test_make_quad_table_writes_markdown_json_and_plot_with_no_runs_at_all(tmp_path):
    assert main(["--outputs", str(tmp_path), "--out", str(tmp_path / "t")]) == 0
    t = json.loads((tmp_path / "t" / "table.json").read_text())
    assert len(t["rows"]) == 10 and all(r["missing"].startswith("no run: make ") for r in t["rows"])
    assert "make eval RUN=<a finished quad_ppo_depth run" in t["rows"][-1]["missing"]
    assert not (tmp_path / "t" / "distances.png").exists()
    _run(tmp_path, "quad_expert", "2026-01-01_00-00-00", 40.0)
    assert main(["--outputs", str(tmp_path), "--out", str(tmp_path / "t")]) == 0
    assert (tmp_path / "t" / "distances.png").stat().st_size > 0
    assert "| 40.0 ± 1.5 |" in (tmp_path / "t" / "table.md").read_text()


def test_the_wpnet_table_has_seed_003s_three_columns_from_the_newest_training_runs(tmp_path):
    for exp, loss in (("quad_wpnet_depth", 0.03), ("quad_wpnet_rgbd", 0.01)):
        d = tmp_path / exp / "2026-01-01_00-00-00"
        d.mkdir(parents=True)
        (d / "status.json").write_text(json.dumps({"status": "ok"}))
        (d / "metrics.json").write_text(json.dumps({
            "test/loss": loss, "test/mse_xyz": loss - 0.001, "test/mse_quat": 0.001, "test/position_rmse_m": 0.2,
            "test/yaw_error_deg": 3.0, "test/straight_loss": 0.02, "test/loss_over_straight": loss / 0.02,
            "test/images": 4800, "frames": 64000, "wall_s": 1800.0}))
        (d / "history.json").write_text(json.dumps([{"frames": 16, "train/loss": 0.05},
                                                    {"frames": 6400, "val/loss": loss, "val/straight_loss": 0.02}]))
    t = build_table(tmp_path)
    md = to_markdown(t)
    assert "| | depth | RGB-D | RGB-D + frame stack |" in md
    assert "| loss (Eq. 5) | 0.0300 | 0.0100 | – |" in md and "| loss / straight-ahead's | 1.50 | 0.50 | – |" in md
    assert "no run: make train EXP=quad_wpnet_rgbd_fs" in md and "64 k samples, 30.0 min" in md
    assert main(["--outputs", str(tmp_path), "--out", str(tmp_path / "out")]) == 0
    assert (tmp_path / "out" / "wpnet_curves.png").stat().st_size > 1000
