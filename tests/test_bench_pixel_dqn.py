"""make bench's pixel-DQN learner rows (uwrl.bench.pixel_dqn): each variant measures updates/s,
the training path's frames/s at the experiment's updates per frame and the collector alone, and
the work of an update against the machine's matmul throughput."""
import pytest


@pytest.mark.slow
def test_pixel_dqn_rows_measure_updates_and_frames():
    from uwrl.bench.pixel_dqn import VARIANTS, bench_pixel_dqn

    rows = bench_pixel_dqn(min_s=0.01, fill=64, compile_variant=False, threads=1, variants=VARIANTS[:2])
    matmul, learners = rows[0], rows[1:]
    assert matmul["bench"].startswith("fp32 matmul") and matmul["gflops"] > 0
    assert [r["variant"] for r in learners if r["device"] == "cpu"] == ["fp32", "fp32 + channels-last"]
    for r in learners:
        assert r["updates_per_s"] > 0 and r["frames_per_s"] > 0 and r["collect_frames_per_s"] > 0
        assert r["updates_per_frame"] == 0.25 and "batch 32, 84x84x4 uint8, 8 arms" in r["settings"]
        # with 0.25 updates per frame a frame costs at least a quarter of an update
        assert r["frames_per_s"] < 4 * r["updates_per_s"] * 1.5
        assert r["frames_per_s_learner_bound"] == pytest.approx(4 * r["updates_per_s"])
        assert r["fraction_of_matmul"] == pytest.approx(r["gflop_per_update"] * r["updates_per_s"] / matmul["gflops"])
    assert learners[0]["ratio_to_fp32"] == 1.0


def test_an_update_of_the_nature_cnn_counts_its_layers_multiply_adds():
    # the Nature DQN torso at 84x84x4 (conv 8x8/4 x32, 4x4/2 x64, 3x3/1 x64) with a dueling head of
    # two 512-wide streams, batch 32: forward F per frame from the layer shapes; the backward pass
    # costs the weight gradients (F) and the input gradients (F less the first conv's, which has
    # no input to pass to); double DQN adds the online and target forwards of the next frames
    from uwrl.bench.pixel_dqn import _learner, update_gflop

    macs = [20 * 20 * 32 * 8 * 8 * 4, 9 * 9 * 64 * 4 * 4 * 32, 7 * 7 * 64 * 3 * 3 * 64,
            2 * 3136 * 512, 512 * 1 + 512 * 9]
    forward = 2 * sum(macs) * 32 / 1e9
    first_conv = 2 * macs[0] * 32 / 1e9
    cfg, env, algo = _learner(False, False, "cpu", 16, 1)
    try:
        assert cfg.algo.network == "nature_cnn" and cfg.algo.double and cfg.algo.dueling
        got = update_gflop(algo, (4, 84, 84), 32, double=True)
        assert got == pytest.approx(5 * forward - first_conv, rel=0.01)
        assert update_gflop(algo, (4, 84, 84), 32, double=False) == pytest.approx(4 * forward - first_conv, rel=0.01)
        assert all(p.grad is None for p in algo.qnet.parameters())
    finally:
        env.close()
