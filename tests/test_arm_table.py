"""make arm-table on fabricated run directories (the files a finished run writes): the newest
finished test run of each experiment, a missing one named with its command, a run of other
episodes listed without numbers, and the markdown, JSON and curves written."""
import json
import math

from uwrl.cli.arm_table import main
from uwrl.reports.arm_table import build_table, to_markdown

# agent A's task as metrics.json records it (core.describe() of conf/exp/arm_dqn_a.yaml)
TASK_A = {"dtheta": 0.1, "success_radius": 0.15, "noise_std": 0.0, "target_speed": 0.0, "max_steps": 100,
          "frame_stack": 4, "image_size": 84, "min_start_distance": 0.5, "reward": "sign", "reward_scale": 0.1,
          "success_bonus": 0.0, "step_cost": 0.0, "observation": "pixels"}


def _run(root, exp, stamp, success, episodes=100, frames=0, task=None, split="test", status="ok", config="", curve=True,
         extra=None):
    d = root / exp / stamp
    d.mkdir(parents=True)
    (d / "config.yaml").write_text(config or "algo:\n  name: dqn\n")
    (d / "status.json").write_text(json.dumps({"status": status}))
    if status != "unfinished":
        (d / "metrics.json").write_text(json.dumps({
            "eval/success_rate": success, "eval/mean_return": 1.0, "eval/mean_length": 42.5, "eval/split": split,
            "eval/episodes": episodes, "frames": frames, "wall_s": 600.0, "task": task or TASK_A, **(extra or {})}))
    if frames and curve:
        (d / "history.json").write_text(json.dumps([
            {"frames": frames // 2, "wall_s": 300.0, "eval/success_rate": success / 2},
            {"frames": frames, "wall_s": 590.0, "eval/success_rate": success}]))
    return d


def test_the_arm_table_takes_each_experiments_newest_finished_test_run(tmp_path):
    _run(tmp_path, "arm_dqn_a", "2026-01-01_00-00-00", 0.10, frames=140_000)
    newest = _run(tmp_path, "arm_dqn_a", "2026-01-02_00-00-00", 0.16, frames=140_000)
    _run(tmp_path, "arm_dqn_a", "2026-01-03_00-00-00", 0.90, frames=140_000, status="failed")
    _run(tmp_path, "arm_dqn_a", "2026-01-04_00-00-00", 0.90, status="unfinished")
    _run(tmp_path, "arm_constant", "2026-01-01_00-00-00", 0.121, episodes=1000, config="algo:\n  action: [3]\n",
         extra={"eval/loop_rate": 0.875})
    _run(tmp_path, "arm_constant", "2026-01-02_00-00-00", 0.5, split="val", config="algo:\n  action: [4]\n")
    _run(tmp_path, "arm_distill_b", "2026-01-01_00-00-00", 0.3, frames=40_000, task={**TASK_A, "noise_std": 0.0})
    ft = _run(tmp_path, "arm_dqn_plus_a", "2026-01-01_00-00-00", 0.4, frames=20_000, task={**TASK_A, "reward": "potential"})
    (ft / "init_from.json").write_text(json.dumps({"run": str(tmp_path / "arm_distill_a" / "x"), "frames": 40_000}))
    t = build_table(tmp_path)
    a = {r["exp"]: r for r in t["agents"]["a"]["rows"]}
    assert a["arm_dqn_a"]["run"] == str(newest) and a["arm_dqn_a"]["success_rate"] == 0.16
    assmath = math.sqrt(0.16 * 0.84 / 100)
    assert abs(a["arm_dqn_a"]["success_se"] - assmath) < 1e-12
    assert a["arm_constant"]["success_rate"] == 0.121 and "action 3" in a["arm_constant"]["label"]
    assert a["arm_expert_a"]["missing"] == "no run: make train EXP=arm_expert_a"
    assert a["arm_dqn_plus_a"]["reward"] == {"reward": "potential"}
    b = {r["exp"]: r for r in t["agents"]["b"]["rows"]}
    assert "arm_random" not in b                               # the blind baselines run A's task only
    assert "noise_std=0.0 for 20.0" in b["arm_distill_b"]["missing"] and "success_rate" not in b["arm_distill_b"]
    md = to_markdown(t)
    assert "| 0.160 ± 0.037 | – | 42.5 | 100 | 140 k | 10.0 min |" in md      # scored before loops were counted
    assert "| 0.121 ± 0.010 | 0.88 | 42.5 | 1000 ‡ |" in md
    assert "1000 ‡" in md and "(from arm_distill_a, 40 k frames)" in md and "reward reward=potential" in md


def test_make_arm_table_writes_markdown_json_and_curves_with_no_runs_at_all(tmp_path):
    assert main(["--outputs", str(tmp_path), "--out", str(tmp_path / "t")]) == 0
    t = json.loads((tmp_path / "t" / "table.json").read_text())
    rows = [r for a in t["agents"].values() for r in a["rows"]]
    assert len(rows) == 7 + 4 + 4 and all(r["missing"].startswith("no run: make train EXP=arm_") for r in rows)
    assert not (tmp_path / "t" / "curves.png").exists()
    _run(tmp_path, "arm_distill_c", "2026-01-01_00-00-00", 0.2, frames=40_000,
         task={**TASK_A, "noise_std": 20.0, "target_speed": 0.01})
    assert main(["--outputs", str(tmp_path), "--out", str(tmp_path / "t")]) == 0
    assert (tmp_path / "t" / "curves.png").stat().st_size > 0
    assert "| 0.200 ± 0.040 |" in (tmp_path / "t" / "table.md").read_text()
