"""make bench ARGS=--quad-only (uwrl.bench.quad): only the quadrotor rows, each camera row beside the
bare render of its size, the batched model at 1/16/256/1024 drones, one closed-loop row per pipeline
with the networks it ran named. No timed assertion: the rates depend on the machine."""
import json

import pytest


@pytest.mark.slow
def test_quad_only_bench_writes_the_quad_rows(tmp_path, monkeypatch):
    import uwrl.bench.quad as quad
    from uwrl.cli.bench import main

    full = quad.bench_quad
    monkeypatch.setattr(quad, "bench_quad", lambda: full(min_s=0.05))
    assert main(["--quad-only", "--out", str(tmp_path / "bench.json")]) == 0
    out = json.loads((tmp_path / "bench.json").read_text())
    names = [r["bench"] for r in out["rows"]]
    assert names[:7] == ["quad env, no camera",
                         "bare getCameraImage 128x96", "quad_waypoint env, 128x96 RGB + depth",
                         "bare getCameraImage 128x96", "quad_waypoint env, 128x96 RGB + depth, policy 48 Hz",
                         "bare getCameraImage 128x96", "quad_obstacle env, 64x48 depth (128x96 min-pooled)"]
    rows = out["rows"]
    for bare, env in ((rows[1], rows[2]), (rows[3], rows[4]), (rows[5], rows[6])):
        assert env["ratio_to_bare_render"] == pytest.approx(env["steps_per_s"] / bare["steps_per_s"])
    assert "12 control steps a step" in rows[2]["settings"] and "1 control steps a step" in rows[4]["settings"]
    assert "policy 12 Hz" in rows[6]["settings"] and "textured forest" in rows[6]["settings"]
    model = [r for r in rows if r["bench"] == "quad model + controller, batched"]
    assert [r["arms"] for r in model] == [1, 16, 256, 1024] and model[0]["ratio_to_one_by_one"] == 1.0
    loops = {r["bench"]: r for r in rows if r["bench"].startswith("closed loop ")}
    assert list(loops) == [f"closed loop {e}" for e, *_ in quad.CLOSED_LOOP]
    assert loops["closed loop quad_straight"]["networks"] == "none"
    assert [n.split()[0] for n in loops["closed loop quad_waypoint"]["networks"].split("; ")] == ["depth", "waypoints"]
    assert [n.split()[0] for n in loops["closed loop quad_waypoint_gtdepth"]["networks"].split("; ")] == ["waypoints"]
    assert [n for n in names if "inference" in n] == ["RGB -> depth net -> WPNet inference (fp32)",
                                                       "RGB -> depth net -> WPNet inference (bf16 autocast)"]
    assert not any(n.startswith(("arm env", "obstacle env", "AUV", "DQN", "raycast")) for n in names)
    assert out["machine"]["load_avg_at_start"]
