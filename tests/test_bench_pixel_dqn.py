"""make bench's pixel-DQN learner rows (uwrl.bench.pixel_dqn): each variant measures updates/s,
the training path's frames/s at the experiment's updates per frame and the collector alone."""
import pytest


@pytest.mark.slow
def test_pixel_dqn_rows_measure_updates_and_frames():
    from uwrl.bench.pixel_dqn import VARIANTS, bench_pixel_dqn

    rows = bench_pixel_dqn(min_s=0.01, fill=64, compile_variant=False, threads=1, variants=VARIANTS[:2])
    assert [r["variant"] for r in rows if r["device"] == "cpu"] == ["fp32", "fp32 + channels-last"]
    for r in rows:
        assert r["updates_per_s"] > 0 and r["frames_per_s"] > 0 and r["collect_frames_per_s"] > 0
        assert r["updates_per_frame"] == 0.25 and "batch 32, 84x84x4 uint8, 8 arms" in r["settings"]
        # with 0.25 updates per frame a frame costs at least a quarter of an update
        assert r["frames_per_s"] < 4 * r["updates_per_s"] * 1.5
    assert rows[0]["ratio_to_fp32"] == 1.0
